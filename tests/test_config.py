from dataclasses import asdict

from omegaconf import OmegaConf

from cli import CONF_DIR, compose
from sim.config import WorldConfig, world_config_from


def test_world_yaml_mirrors_the_dataclass_defaults():
    yaml = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "world" / "default.yaml"))
    assert yaml == asdict(WorldConfig())


def test_overrides_reach_the_world_config():
    cfg = compose("show", ["world.camera.resolution=64", "world.actions.push_mode=force"])
    world = world_config_from(cfg.world)
    assert world.camera.resolution == 64 and world.actions.push_mode == "force"

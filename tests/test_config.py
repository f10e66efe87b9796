"""Every setting has exactly one default, in a dataclass; the YAML files only compose and override."""

import dataclasses
from pathlib import Path

import pytest
from conftest import raw_yaml, setting_defaults, yaml_leaves
from omegaconf import OmegaConf

from cli import CONF_DIR, compose
from collect.config import CollectConfig
from rl.config import EpisodesConfig, EvalConfig, SuiteConfig, TrainConfig
from sim.config import ShowConfig, WorldConfig, world_config_from
from train_nie.config import DynamicsBenchmarkConfig, EvalNIEConfig, TrainNIEConfig
from train_seg.config import TrainSegConfig

# The schema each YAML file composes (its defaults list names it).
SCHEMAS = {
    "collect.yaml": CollectConfig,
    "train_nie.yaml": TrainNIEConfig,
    "eval_nie.yaml": EvalNIEConfig,
    "rl_train.yaml": TrainConfig,
    "rl_eval.yaml": EvalConfig,
    "episodes.yaml": EpisodesConfig,
    "rl_suite.yaml": SuiteConfig,
    "train_seg.yaml": TrainSegConfig,
    "dynamics_benchmark.yaml": DynamicsBenchmarkConfig,
    "show.yaml": ShowConfig,
}


@pytest.mark.parametrize("name", sorted(SCHEMAS))
def test_yaml_sets_no_second_default(name):
    raw = raw_yaml(CONF_DIR / name)
    settings = setting_defaults(SCHEMAS[name])
    doubled = [(p, v) for p, v in yaml_leaves(raw) if any(p == s or p.startswith(s + ".") for s in settings)]
    assert not doubled, f"conf/{name} repeats defaults of {SCHEMAS[name].__name__}: {doubled}"
    assert raw["defaults"][0] == f"{Path(name).stem}_schema", "the schema comes first in the defaults list"


def test_every_primary_yaml_is_checked():
    assert {p.name for p in CONF_DIR.glob("*.yaml")} == set(SCHEMAS)


def test_the_check_sees_a_repeated_default():
    raw = {"defaults": ["collect_schema"], "workers": 2, "world": {"camera": {"resolution": "${resolution}"}}}
    settings = setting_defaults(CollectConfig)
    assert "world.camera.resolution" in settings and "episode.policy.weights" in settings
    assert [p for p, _ in yaml_leaves(raw) if p in settings] == ["workers"]


def test_composed_configs_equal_their_schemas_defaults():
    collect = OmegaConf.to_container(compose("collect"), resolve=True)
    expected = dataclasses.asdict(CollectConfig())
    expected["world"]["camera"]["resolution"] = expected["resolution"]  # the one override collect.yaml makes
    expected["out"] = "datasets/kitchens"
    assert collect == expected
    assert OmegaConf.to_container(compose("train_nie"), resolve=True)["nie"] == dataclasses.asdict(TrainNIEConfig().nie)


def test_overrides_reach_the_world_config():
    cfg = compose("show", ["world.camera.resolution=64", "world.actions.push_mode=force"])
    world = world_config_from(cfg.world)
    assert world.camera.resolution == 64 and world.actions.push_mode == "force"
    assert dataclasses.asdict(world_config_from(compose("show").world)) == dataclasses.asdict(WorldConfig())

"""Every setting has exactly one default, in a dataclass; the YAML files only compose and override."""

import dataclasses
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from cli import CONF_DIR, compose
from collect.config import CollectConfig
from sim.config import WorldConfig, world_config_from
from train_nie.config import EvalNIEConfig, TrainNIEConfig

# The schema each YAML file composes (its defaults list names it).
SCHEMAS = {"collect.yaml": CollectConfig, "train_nie.yaml": TrainNIEConfig, "eval_nie.yaml": EvalNIEConfig}


def schema_paths(schema, prefix="") -> set[str]:
    """Dotted paths of every setting of a dataclass tree (a dict-valued field is one setting)."""
    paths = set()
    for f in dataclasses.fields(schema):
        kind = f.type if isinstance(f.type, type) else None
        default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        if dataclasses.is_dataclass(kind) or dataclasses.is_dataclass(default):
            paths |= schema_paths(type(default), f"{prefix}{f.name}.")
        else:
            paths.add(f"{prefix}{f.name}")
    return paths


def literal_leaves(node, prefix=""):
    """(path, value) of the values a YAML file sets itself (not interpolations, not Hydra's own keys)."""
    for key, value in node.items():
        if not prefix and key in ("defaults", "hydra"):
            continue
        path = f"{prefix}{key}"
        if isinstance(value, dict):
            yield from literal_leaves(value, f"{path}.")
        elif not (isinstance(value, str) and value.startswith("${")):
            yield path, value


@pytest.mark.parametrize("name", sorted(SCHEMAS))
def test_yaml_sets_no_second_default(name):
    raw = OmegaConf.to_container(OmegaConf.load(CONF_DIR / name))
    settings = schema_paths(SCHEMAS[name])
    doubled = [(p, v) for p, v in literal_leaves(raw) if any(p == s or p.startswith(s + ".") for s in settings)]
    assert not doubled, f"conf/{name} repeats defaults of {SCHEMAS[name].__name__}: {doubled}"
    assert raw["defaults"][0] in (f"{Path(name).stem}_schema",), "the schema comes first in the defaults list"


def test_the_check_sees_a_repeated_default():
    raw = {"defaults": ["collect_schema"], "workers": 2, "world": {"camera": {"resolution": "${resolution}"}}}
    settings = schema_paths(CollectConfig)
    assert "world.camera.resolution" in settings and "episode.policy.weights" in settings
    assert [p for p, _ in literal_leaves(raw) if p in settings] == ["workers"]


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

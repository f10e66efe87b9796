import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sim.config import WorldConfig
from sim.scenes import FurnitureItem, SceneSpec
from sim.shapes import BOX, BodyDesign, Part
from sim.world import World

ROOT = Path(__file__).resolve().parents[1]


def block(x0, y0, x1, y1, height=1.0) -> FurnitureItem:
    """A static box standing on the floor over a plan rectangle."""
    design = BodyDesign(parts=(Part(BOX, (x1 - x0, y1 - y0, height), (0.0, 0.0, height / 2), (0.5, 0.5, 0.5, 1.0)),))
    return FurnitureItem("block", (x0 + x1) / 2, (y0 + y1) / 2, 0.0, (x0, y0, x1, y1), design)


def room(name="test_room", width=4.0, depth=3.0, furniture=(), notch=None) -> SceneSpec:
    """A hand-made room for tests with known geometry."""
    grey = (0.8, 0.8, 0.8, 1.0)
    return SceneSpec(name, "kitchen", "train", width, depth, notch, grey, grey, tuple(furniture))


@pytest.fixture(autouse=True, scope="session")
def absl_handler_leaves_pytests_capture_open():
    """rliable imports absl, whose log handler keeps the sys.stderr of that moment and closes it
    when logging is configured again (each in-process Hydra command does) unless it is the
    sys.stderr of then. Under capsys that stream is pytest's own capture file: closing it killed
    the session ("lost sys.stderr"). Pointed at the real stderr, the handler never closes it."""
    from absl import logging as absl_logging

    absl_logging.get_absl_handler().python_handler.stream = sys.__stderr__


@pytest.fixture
def small_config() -> WorldConfig:
    cfg = WorldConfig()
    cfg.camera.resolution = 96
    return cfg


@pytest.fixture
def world(small_config):
    w = World(small_config)
    yield w
    w.close()


@pytest.fixture
def rng():
    return np.random.default_rng(0)


# ------------------------------------------------------------- configs ----


def setting_defaults(schema, prefix="") -> dict:
    """{dotted path: default} of every setting of a dataclass tree (MISSING where it has none)."""
    import dataclasses

    out = {}
    for f in dataclasses.fields(schema):
        value = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        if dataclasses.is_dataclass(value):
            out |= setting_defaults(type(value), f"{prefix}{f.name}.")
        else:
            out[f"{prefix}{f.name}"] = value
    return out


def yaml_leaves(node, prefix=""):
    """(path, value) of what a YAML file sets itself: no interpolations, no Hydra keys."""
    for key, value in node.items():
        if not prefix and key in ("defaults", "hydra"):
            continue
        if isinstance(value, dict):
            yield from yaml_leaves(value, f"{prefix}{key}.")
        elif not (isinstance(value, str) and value.startswith("${")):
            yield f"{prefix}{key}", value


def raw_yaml(path) -> dict:
    from omegaconf import OmegaConf

    return OmegaConf.to_container(OmegaConf.load(path))


# ----------------------------------------------------------------- RL ----

RL_RES = 40  # the smallest images the policies' CNNs take


def make_episodes(task: str, scene: str, first_seed: int, count: int) -> list:
    """The episodes that seeds first_seed .. first_seed + count - 1 give in ``scene`` at 40 px (None skipped)."""
    from rl.tasks import GENERATORS, GenerationConfig

    cfg = WorldConfig()
    cfg.camera.resolution = RL_RES
    with World(cfg) as w:
        made = (GENERATORS[task](w, scene, first_seed + i, i, GenerationConfig()) for i in range(count))
        return [e for e in made if e]


def run_module(module: str, *args, timeout: float = 300, **kw) -> subprocess.CompletedProcess:
    """``python -m module args`` from the repository root, its output captured as text."""
    return subprocess.run(
        [sys.executable, "-m", module, *map(str, args)], cwd=ROOT, capture_output=True, text=True, timeout=timeout, **kw
    )


@pytest.fixture(scope="module")
def episodes_file(tmp_path_factory):
    """Two ObjPlace episodes of kitchen_03 at 40 px, as an episodes file (a train and a test split)."""
    from rl.episode_file import write

    eps = make_episodes("objplace", "kitchen_03", 2000, 4)[:2]  # (seed 2001 gives none)
    folder = tmp_path_factory.mktemp("eps")
    write(folder, "test", eps, {"split": "test"})  # train scenes standing in for test ones
    return write(folder, "train", eps, {})


def constant_segmenter(path, category: int | None, resolution: int = 40) -> str:
    """A segmenter that sees ``category`` (or background, with None) at every pixel."""
    import torch

    from nie_models.segmenter import Segmenter, SegmenterConfig, save_segmenter

    model = Segmenter(SegmenterConfig(width=4, levels=1))
    with torch.no_grad():
        model.head.weight.zero_()
        model.head.bias.fill_(-10.0)
        model.head.bias[0 if category is None else category + 1] = 10.0
    save_segmenter(model, path, resolution=resolution)
    return str(path)


TINY_RES = 40  # the smallest the CNN takes, to keep the tests fast


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory):
    """A small real dataset (4 kitchens of every split, 3 episodes of 30 steps each) for the NIE's tests."""
    from collect.config import collect_config
    from collect.run import collect

    out = tmp_path_factory.mktemp("nie") / "ds"
    cfg = collect_config(
        ["scenes='kitchen_02,kitchen_03,kitchen_22,kitchen_27'", "episodes_per_scene=3", "steps_per_episode=30"]
        + [f"resolution={TINY_RES}", "format=parquet", "progress=false", f"out={out}"]
    )
    return collect(cfg)

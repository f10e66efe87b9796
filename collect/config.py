"""The collect config: its schema (every setting's one default), validation, and composing it outside the CLI."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from cli import UsageError, compose
from collect.episode import EpisodeConfig, PolicyConfig
from data.formats import FORMATS
from sim.config import MAX_RESOLUTION, MIN_RESOLUTION, WorldConfig, world_config_from


@dataclass
class CollectConfig:
    """Every setting of ``python -m collect`` and its one default (conf/collect.yaml only composes)."""

    scenes: Any = "kitchens"  # names and groups, comma-separated: kitchens, living_rooms, bedrooms, bathrooms, all, ...
    split: str | None = None  # None keeps every scene (each has its own split); train | val | test keeps that one
    episodes_per_scene: int = 8
    steps_per_episode: int = 50
    resolution: int = 64  # square images; the paper uses 224 (world.camera.resolution follows it)
    episodes_per_shard: int = 8  # the unit of work and of resume
    format: str = "both"  # parquet | mcap | both
    workers: int = 1  # simulator processes on this machine
    shards: str | None = None  # "A:B" collects only shards A..B-1 (for launchers: -m shards=0:10,10:20)
    seed: int = 0
    out: str = "datasets/${slug:${scenes}}${split_suffix:${split}}"
    progress: bool = True
    # a finished dataset whose stored states are rendered again instead of simulated
    # (python -m collect.rerender sets it, with the source's other settings)
    rerender_from: str | None = None
    episode: EpisodeConfig = field(default_factory=EpisodeConfig)
    world: WorldConfig = field(default_factory=WorldConfig)


ConfigStore.instance().store(name="collect_schema", node=CollectConfig)
KEYS = tuple(f.name for f in fields(CollectConfig))
EPISODE_KEYS = tuple(f.name for f in fields(EpisodeConfig))
POLICY_KEYS = tuple(f.name for f in fields(PolicyConfig))


def resolved(cfg) -> dict:
    """A plain, resolved dict of a collect config, validated (see :func:`validate`)."""
    try:
        config = OmegaConf.to_container(cfg, resolve=True)
    except OmegaConfBaseException as err:  # e.g. an interpolation that does not resolve
        raise UsageError(_first_line(err)) from None
    return validate(config)


def collect_config(overrides: list[str] = ()) -> dict:
    """conf/collect.yaml with Hydra overrides, resolved and validated (for scripts and tests)."""
    return resolved(compose("collect", overrides))


def validate(config: dict) -> dict:
    """Check every setting of a resolved collect config; returns it unchanged.

    Runs before anything is written, so a typo never leaves a directory behind
    that a corrected rerun would refuse. Raises ValueError with one line naming
    the setting, its value and what is valid.
    """
    from sim.scenes import resolve_scenes

    _known_keys(config, KEYS, "")
    for key in ("episodes_per_scene", "steps_per_episode", "episodes_per_shard", "workers"):
        _whole(config, key, 1)
    _whole(config, "resolution", MIN_RESOLUTION)
    if config["resolution"] > MAX_RESOLUTION:
        raise UsageError(
            f"resolution={config['resolution']} is too large; use {MAX_RESOLUTION} or less (a frame buffer and a "
            "shard's rows beyond that outgrow this machine's memory)"
        )
    _whole(config, "seed", 0)
    if config["seed"] >= 2**31:
        raise UsageError(f"seed={config['seed']} is too large; use 0 to {2**31 - 1}")
    _choice(config, "format", (*FORMATS, "both"))
    if not isinstance(config["progress"], bool):
        raise UsageError(f"progress={config['progress']!r}; valid: true, false")
    split = config["split"]
    if split is not None and not isinstance(split, str):
        raise UsageError(f"split={split!r}; valid: train, val, test, or null for every split")
    if not isinstance(config["scenes"], (str, list)):
        raise UsageError(f"scenes={config['scenes']!r}; give scene names and groups, e.g. scenes=kitchens")
    names = resolve_scenes(config["scenes"], split)
    _check_shards(config, math.ceil(len(names) * config["episodes_per_scene"] / config["episodes_per_shard"]))
    _check_episode(config["episode"])
    _check_world(config["world"])
    _check_out(config["out"])
    if config["rerender_from"] is not None:
        from data.readers import load_manifest

        load_manifest(config["rerender_from"])  # a finished dataset, or one line saying what it is not
    return config


def _known_keys(node, valid: tuple[str, ...], prefix: str) -> None:
    if not isinstance(node, dict):
        raise UsageError(f"{prefix.rstrip('.')}={node!r} must be a group of settings: {', '.join(valid)}")
    unknown = [k for k in node if k not in valid]
    if unknown:
        raise UsageError(f"unknown setting {prefix}{unknown[0]}; valid settings here: {', '.join(valid)}")
    missing = [k for k in valid if k not in node]
    if missing:
        raise UsageError(f"setting {prefix}{missing[0]} is missing; conf/collect.yaml has a default for it")


def _whole(node: dict, key: str, low: int | None, prefix: str = "") -> None:
    value = node[key]
    if isinstance(value, bool) or not isinstance(value, int):
        bound = f" >= {low}" if low is not None else ""
        raise UsageError(f"{prefix}{key}={value!r} is not a whole number; use an integer{bound}")
    if low is not None and value < low:
        raise UsageError(f"{prefix}{key}={value} is too small; use {low} or more")


def _number(node: dict, key: str, prefix: str) -> float:
    value = node[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise UsageError(f"{prefix}{key}={value!r} is not a number")
    return value


def _choice(node: dict, key: str, choices) -> None:
    if node[key] not in choices:
        raise UsageError(f"{key}={node[key]!r}; valid: {', '.join(choices)}")


def _check_shards(config: dict, n_shards: int) -> None:
    from collect.plan import select_shards

    if config["shards"] is not None:
        select_shards(list(range(n_shards)), config["shards"])


def _check_episode(episode) -> None:
    from sim.actions import Action

    _known_keys(episode, EPISODE_KEYS, "episode.")
    _whole(episode, "objects_min", 0, "episode.")
    _whole(episode, "objects_max", 0, "episode.")
    if episode["objects_min"] > episode["objects_max"]:
        raise UsageError(
            f"episode.objects_min={episode['objects_min']} is more than episode.objects_max={episode['objects_max']}; "
            "objects_min must be <= objects_max"
        )
    if _number(episode, "spawn_radius_m", "episode.") <= 0:
        raise UsageError(f"episode.spawn_radius_m={episode['spawn_radius_m']} must be more than 0")
    policy = episode["policy"]
    _known_keys(policy, POLICY_KEYS, "episode.policy.")
    if not 0 <= _number(policy, "push_when_visible", "episode.policy.") <= 1:
        raise UsageError(f"episode.policy.push_when_visible={policy['push_when_visible']} must be within [0, 1]")
    weights = policy["weights"]
    if not isinstance(weights, dict):
        raise UsageError(f"episode.policy.weights={weights!r} must give each action a weight, e.g. MoveAhead: 4.0")
    actions = tuple(Action.__members__)
    unknown = [k for k in weights if k not in actions]
    if unknown:
        raise UsageError(f"unknown action episode.policy.weights.{unknown[0]}; valid actions: {', '.join(actions)}")
    for name in weights:
        if _number(weights, name, "episode.policy.weights.") < 0:
            raise UsageError(f"episode.policy.weights.{name}={weights[name]} is negative; weights must be >= 0")
    if sum(weights.values()) <= 0:
        raise UsageError("episode.policy.weights are all 0; give at least one action a positive weight")


def _check_world(world) -> None:
    try:
        world_config_from(world)
    except OmegaConfBaseException as err:  # a value of the wrong type: the message is several lines
        key = f"world.{err.full_key}" if getattr(err, "full_key", None) else "world"
        raise UsageError(f"{key}: {_first_line(err)}") from None
    except ValueError as err:  # its messages name keys within world
        message = str(err)
        raise UsageError(message if message.startswith("unknown world") else f"world.{message}") from None


def _check_out(out) -> None:
    if not isinstance(out, str) or not out:
        raise UsageError(f"out={out!r}; give a directory, e.g. out=datasets/kitchens")
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise UsageError(f"out={out} is a file, not a directory; give a directory, e.g. out=datasets/kitchens")
    parent = next(p for p in (path, *path.parents) if p.exists())  # the folder out will be made in
    if not parent.is_dir():
        raise UsageError(f"out={out}: {parent} is a file, not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f"out={out}: no permission to write in {parent}")


def _first_line(err: Exception) -> str:
    return str(err).strip().splitlines()[0]

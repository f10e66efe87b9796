"""The collect config: its schema (every setting's one default), validation, and composing it outside the CLI."""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from cli import UsageError, checks, compose
from collect.episode import EpisodeConfig, PolicyConfig
from data.formats import FORMATS
from sim.actions import Action
from sim.config import MAX_RESOLUTION, MIN_RESOLUTION, WorldConfig


@dataclass
class CollectConfig:
    """Every setting of ``python -m collect`` and its one default (conf/collect.yaml only composes).
    Checked whole when made (``__post_init__``: :func:`check`), before anything is written."""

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

    def __post_init__(self):
        if isinstance(self.episode, dict) or isinstance(self.world, dict):  # made from a plain dict: typed first
            raise UsageError("a collect config is made with collect.config.validate(dict), not CollectConfig(**dict)")
        check(self)

    def as_dict(self) -> dict:
        """The resolved config as the manifest and the plan's fingerprint hold it."""
        return asdict(self)


ConfigStore.instance().store(name="collect_schema", node=CollectConfig)
KEYS = tuple(f.name for f in fields(CollectConfig))
EPISODE_KEYS = tuple(f.name for f in fields(EpisodeConfig))
POLICY_KEYS = tuple(f.name for f in fields(PolicyConfig))


def resolved(cfg) -> CollectConfig:
    """A Hydra collect config as its dataclass, checked (see :func:`check`)."""
    return validate(cfg)


def collect_config(overrides: list[str] = ()) -> CollectConfig:
    """conf/collect.yaml with Hydra overrides, checked (for scripts and tests)."""
    return resolved(compose("collect", overrides))


def validate(config) -> CollectConfig:
    """A collect config (its dataclass, Hydra's node or a plain dict: a test's, a manifest's) as the
    dataclass, every setting checked: an unknown key or a wrong type, then :func:`check`'s ranges."""
    if isinstance(config, CollectConfig):
        return check(config)
    try:
        node = config if OmegaConf.is_config(config) else OmegaConf.create(config)
        _known_keys(OmegaConf.to_container(node), KEYS, "")
        return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(CollectConfig), node))
    except OmegaConfBaseException as err:  # a wrong type, an interpolation that does not resolve
        key = f"{err.full_key}: " if getattr(err, "full_key", None) else ""
        raise UsageError(f"{key}{_first_line(err)}") from None


def check(config: CollectConfig) -> CollectConfig:
    """Check every setting of a collect config; returns it unchanged.

    Runs before anything is written, so a typo never leaves a directory behind
    that a corrected rerun would refuse. Raises a UsageError with one line naming
    the setting, its value and what is valid.
    """
    from sim.scenes import resolve_scenes

    for key in ("episodes_per_scene", "steps_per_episode", "episodes_per_shard", "workers"):
        _whole(key, getattr(config, key), 1)
    _whole("resolution", config.resolution, MIN_RESOLUTION)
    checks.note("resolution", f"an integer from {MIN_RESOLUTION} to {MAX_RESOLUTION}")
    checks.note("seed", f"an integer from 0 to {2**31 - 1}")
    checks.note("format", " \\| ".join((*FORMATS, "both")))
    if config.resolution > MAX_RESOLUTION:
        raise UsageError(
            f"resolution={config.resolution} is too large; use {MAX_RESOLUTION} or less (a frame buffer and a "
            "shard's rows beyond that outgrow this machine's memory)"
        )
    _whole("seed", config.seed, 0)
    if config.seed >= 2**31:
        raise UsageError(f"seed={config.seed} is too large; use 0 to {2**31 - 1}")
    if config.format not in (choices := (*FORMATS, "both")):
        raise UsageError(f"format={config.format!r}; valid: {', '.join(choices)}")
    if not isinstance(config.progress, bool):
        raise UsageError(f"progress={config.progress!r}; valid: true, false")
    split = config.split
    if split is not None and not isinstance(split, str):
        raise UsageError(f"split={split!r}; valid: train, val, test, or null for every split")
    if not isinstance(config.scenes, (str, list)):
        raise UsageError(f"scenes={config.scenes!r}; give scene names and groups, e.g. scenes=kitchens")
    names = resolve_scenes(config.scenes, split)
    if config.shards is not None:
        from collect.plan import select_shards

        select_shards(
            list(range(math.ceil(len(names) * config.episodes_per_scene / config.episodes_per_shard))), config.shards
        )
    _check_episode(config.episode)
    config.world.validate()  # the ranges (WorldConfig's own), the camera's resolution too
    _check_out(config.out)
    if config.rerender_from is not None:
        from data.readers import load_manifest

        load_manifest(config.rerender_from)  # a finished dataset, or one line saying what it is not
    return config


def _known_keys(node, valid: tuple[str, ...], prefix: str) -> None:
    if not isinstance(node, dict):
        raise UsageError(f"{prefix.rstrip('.')}={node!r} must be a group of settings: {', '.join(valid)}")
    unknown = [k for k in node if k not in valid]
    if unknown:
        raise UsageError(f"unknown setting {prefix}{unknown[0]}; valid settings here: {', '.join(valid)}")
    if isinstance(node.get("episode"), dict):
        _known_keys(node["episode"], EPISODE_KEYS, "episode.")
        if isinstance(node["episode"].get("policy"), dict):
            _known_keys(node["episode"]["policy"], POLICY_KEYS, "episode.policy.")
            weights = node["episode"]["policy"].get("weights")
            actions = tuple(Action.__members__)
            if isinstance(weights, dict) and (unknown := [k for k in weights if k not in actions]):
                raise UsageError(
                    f"unknown setting episode.policy.weights.{unknown[0]}; valid settings here: {', '.join(actions)}"
                )


def _whole(key: str, value, low: int | None) -> None:
    checks.note(key, f"an integer >= {low}" if low is not None else "an integer")
    if isinstance(value, bool) or not isinstance(value, int):
        bound = f" >= {low}" if low is not None else ""
        raise UsageError(f"{key}={value!r} is not a whole number; use an integer{bound}")
    if low is not None and value < low:
        raise UsageError(f"{key}={value} is too small; use {low} or more")


def _number(key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise UsageError(f"{key}={value!r} is not a number")
    return value


def _check_episode(episode: EpisodeConfig) -> None:
    _whole("episode.objects_min", episode.objects_min, 0)
    _whole("episode.objects_max", episode.objects_max, 0)
    if episode.objects_min > episode.objects_max:
        raise UsageError(
            f"episode.objects_min={episode.objects_min} is more than episode.objects_max={episode.objects_max}; "
            "objects_min must be <= objects_max"
        )
    if _number("episode.spawn_radius_m", episode.spawn_radius_m) <= 0:
        raise UsageError(f"episode.spawn_radius_m={episode.spawn_radius_m} must be more than 0")
    policy = episode.policy
    if not 0 <= _number("episode.policy.push_when_visible", policy.push_when_visible) <= 1:
        raise UsageError(f"episode.policy.push_when_visible={policy.push_when_visible} must be within [0, 1]")
    weights = policy.weights
    if not isinstance(weights, dict):
        raise UsageError(f"episode.policy.weights={weights!r} must give each action a weight, e.g. MoveAhead: 4.0")
    actions = tuple(Action.__members__)
    if unknown := [k for k in weights if k not in actions]:
        raise UsageError(f"unknown action episode.policy.weights.{unknown[0]}; valid actions: {', '.join(actions)}")
    for name, weight in weights.items():
        if _number(f"episode.policy.weights.{name}", weight) < 0:
            raise UsageError(f"episode.policy.weights.{name}={weight} is negative; weights must be >= 0")
    if sum(weights.values()) <= 0:
        raise UsageError("episode.policy.weights are all 0; give at least one action a positive weight")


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

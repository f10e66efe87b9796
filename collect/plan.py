"""The collection plan: which episodes exist and which shard holds each.

The plan is a pure function of the config, so every worker, every rerun and
every Hydra launcher job agrees on it: shard k always holds the same episodes
with the same seeds. Episodes are listed scene by scene, ``episodes_per_scene``
each, and cut into shards of ``episodes_per_shard``.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass

from cli import UsageError
from collect.episode import episode_seed
from sim.scenes import resolve_scenes

# Settings that change how the work is done but not what data comes out.
RUNTIME_KEYS = ("workers", "shards", "progress", "out")


@dataclass(frozen=True)
class EpisodeJob:
    scene: str
    episode: int
    seed: int

    @property
    def episode_id(self) -> str:
        return f"{self.scene}-{self.episode:05d}"


@dataclass(frozen=True)
class ShardJob:
    index: int
    episodes: tuple[EpisodeJob, ...]

    @property
    def name(self) -> str:
        return f"shard-{self.index:05d}"


def make_plan(scenes: str, split: str | None, episodes_per_scene: int, episodes_per_shard: int, seed: int):
    if episodes_per_scene < 1 or episodes_per_shard < 1:
        raise UsageError("episodes_per_scene and episodes_per_shard must be at least 1")
    names = resolve_scenes(scenes, split)
    episodes = [EpisodeJob(s, e, episode_seed(seed, s, e)) for s in names for e in range(episodes_per_scene)]
    chunks = [episodes[i : i + episodes_per_shard] for i in range(0, len(episodes), episodes_per_shard)]
    return [ShardJob(k, tuple(c)) for k, c in enumerate(chunks)]


def select_shards(plan: list[ShardJob], selection: str | None) -> list[ShardJob]:
    """``None`` -> all; ``"A:B"`` -> shards A..B-1 (either side may be empty)."""
    if selection is None:
        return plan
    text = str(selection)
    start, sep, stop = text.partition(":")
    try:
        a = int(start) if start else 0
        b = int(stop) if stop else len(plan)
        if not sep:
            a, b = int(text), int(text) + 1
    except ValueError:
        raise UsageError(f"shards={selection!r}: use A:B, e.g. shards=0:10 (the plan has {len(plan)} shards)") from None
    if not 0 <= a < b <= len(plan):
        raise UsageError(f"shards={selection!r} is outside the plan's {len(plan)} shards (0:{len(plan)})")
    return plan[a:b]


def data_config(config: dict) -> dict:
    """The part of the resolved config that determines the data.

    ``rerender_from`` counts only when set, so datasets collected before it existed keep their fingerprint.
    """
    return {k: v for k, v in config.items() if k not in RUNTIME_KEYS and not (k == "rerender_from" and v is None)}


def fingerprint(config: dict) -> str:
    text = json.dumps(data_config(config), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]

"""Collect one shard: run its episodes, write its files, then its sidecar.

Files of a shard (``parquet/shard-00003.parquet``, ``mcap/shard-00003.mcap``)
are written under temporary names and renamed when closed; the sidecar
``shards/shard-00003.json`` (rows, bytes, sha256, statistics) is written last
and is what marks the shard as finished. While a process collects a shard it
holds the lock ``shards/.shard-00003.lock``, so collectors sharing a directory
never collect the same shard at once.
"""

from __future__ import annotations

import contextlib
import copy
import json
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

from cli import UsageError
from collect.episode import EpisodeConfig, run_episode
from collect.plan import ShardJob
from collect.replay import rerender_shard
from collect.stats import ShardStats
from data.atomic import atomic_path, sha256_of, write_json_atomic
from data.formats import FORMATS
from data.mcap_io import McapShardWriter
from data.parquet_io import ParquetShardWriter
from sim.world import World

_WORLDS: dict[str, World] = {}  # one simulator per process, reused across shards


def formats_of(fmt: str) -> list[str]:
    if fmt == "both":
        return ["parquet", "mcap"]
    if fmt in FORMATS:
        return [fmt]
    raise UsageError(f"format={fmt!r}; valid: parquet, mcap, both")


def shard_paths(out: Path, job: ShardJob, fmt: str) -> dict[str, Path]:
    return {f: out / FORMATS[f][0] / f"{job.name}{FORMATS[f][1]}" for f in formats_of(fmt)}


def sidecar_path(out: Path, job: ShardJob) -> Path:
    return out / "shards" / f"{job.name}.json"


def lock_path(out: Path, job: ShardJob) -> Path:
    """The lock file held by the process collecting the shard (see data.atomic.try_lock)."""
    return out / "shards" / f".{job.name}.lock"


def episode_config(config) -> EpisodeConfig:
    return config.episode


def _world(config) -> World:
    key = repr(asdict(config.world))
    if key not in _WORLDS:
        _WORLDS[key] = World(copy.deepcopy(config.world))
    return _WORLDS[key]


def collect_shard(job: ShardJob, config, out: Path, fingerprint: str, on_step: Callable[[], None] = lambda: None):
    """Run the shard's episodes and write its files; returns its sidecar dict."""
    world = _world(config)
    ep_config = episode_config(config)
    paths = shard_paths(out, job, config.format)
    meta = {"shard": job.index, "fingerprint": fingerprint}
    stats = ShardStats()
    with contextlib.ExitStack() as stack:
        tmp = {f: stack.enter_context(atomic_path(p)) for f, p in paths.items()}
        writers = {}
        if "parquet" in tmp:
            writers["parquet"] = ParquetShardWriter(tmp["parquet"], meta)
        if "mcap" in tmp:
            writers["mcap"] = McapShardWriter(tmp["mcap"], meta)
        try:
            for record in _records(world, job, config, ep_config):
                for w in writers.values():
                    w.write(record)
                stats.add(record)
                on_step()
        except BaseException:
            for w in writers.values():
                with contextlib.suppress(Exception):
                    w.abort() if hasattr(w, "abort") else w.close()
            raise
        for w in writers.values():
            w.close()
    files = {
        f: {"path": str(p.relative_to(out)), "bytes": p.stat().st_size, "sha256": sha256_of(p)}
        for f, p in paths.items()
    }
    sidecar = {
        "index": job.index,
        "fingerprint": fingerprint,
        "rows": stats.rows,
        "episodes": [{"episode_id": e.episode_id, "scene": e.scene, "seed": e.seed} for e in job.episodes],
        "files": files,
        "stats": stats.to_dict(),
    }
    write_json_atomic(sidecar_path(out, job), sidecar)
    return sidecar


def _records(world: World, job: ShardJob, config, ep_config: EpisodeConfig):
    """The shard's transition records: simulated, or re-rendered from a source dataset's rows."""
    if config.rerender_from:
        yield from rerender_shard(world, Path(config.rerender_from), job.name)
        return
    for ep in job.episodes:
        yield from run_episode(world, ep.scene, ep.episode, ep.seed, ep_config, config.steps_per_episode)


def shard_is_complete(out: Path, job: ShardJob, fmt: str, fingerprint: str, check_hash: bool = True) -> bool:
    """A shard counts as finished when its sidecar exists and its files match it."""
    side = sidecar_path(out, job)
    if not side.exists():
        return False
    try:
        info = json.loads(side.read_text())
    except (OSError, ValueError):
        return False
    # a superset is fine: data.convert may have added a format since
    if info.get("fingerprint") != fingerprint or not set(formats_of(fmt)) <= set(info.get("files", {})):
        return False
    for f in info["files"].values():
        p = out / f["path"]
        if not p.exists() or p.stat().st_size != f["bytes"] or (check_hash and sha256_of(p) != f["sha256"]):
            return False
    return True

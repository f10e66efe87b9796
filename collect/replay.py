"""A collected shard's stored states rendered again, without physics: the record source of
``collect.rerender`` (a shard of a dataset with ``rerender_from`` reads its rows from here)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from cli import MissingInput
from data.readers import iter_shard, shard_files
from sim.catalog import CATEGORIES
from sim.world import World


def _source_rows(source: Path, shard_name: str) -> Iterator[dict]:
    fmt = "parquet" if shard_files(source, "parquet") else "mcap"
    path = source / fmt / f"{shard_name}.{fmt}"
    if not path.exists():
        raise MissingInput(f"{path}: the source shard is missing; the source dataset is incomplete")
    return iter_shard(path)


def _episodes(rows: Iterator[dict]) -> Iterator[list[dict]]:
    episode: list[dict] = []
    for row in rows:
        if episode and row["episode_id"] != episode[0]["episode_id"]:
            yield episode
            episode = []
        episode.append(row)
    if episode:
        yield episode


def rerender_shard(world: World, source: Path, shard_name: str) -> Iterator[dict]:
    """The source shard's records, rendered again by ``world``, in order."""
    for episode in _episodes(_source_rows(source, shard_name)):
        first = episode[0]
        world.load_scene(first["scene"])
        objects = [(CATEGORIES[int(c)], int(v)) for c, v in zip(first["object_category"], first["object_variant"])]
        # state t is before step t; the state after the last step closes the episode
        states = [(row["pose_before"], row["agent_before"]) for row in episode]
        states.append((episode[-1]["pose_after"], episode[-1]["agent_after"]))
        views = []
        for poses, agent in states:
            world.set_state(objects, poses, agent)
            obs = world.observe()
            views.append((obs, world.visible_objects(obs)))
        intrinsics = world.intrinsics.as_array()
        for t, row in enumerate(episode):
            (obs, visible), (_, visible_after) = views[t], views[t + 1]
            yield row | {
                "rgb": obs.rgb,
                "depth": obs.depth,
                "segmentation": obs.segmentation.astype(np.uint16),
                "intrinsics": intrinsics,
                "visible_before": visible,
                "visible_after": visible_after,
            }

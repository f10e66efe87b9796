"""The episode file format: ``<split>.jsonl`` (one EpisodeSpec per line) beside ``<split>.json``.

``rl.episodes`` writes these files; the env, ``rl.train`` and ``rl.eval`` read them here, without
importing the generators (or torch). A file is checked whole when it is read: its version, every
field of every line, and that the scenes, categories, variants and target objects exist, so a
hand-edited or foreign file is refused with its file:line, not at the first reset of a worker.
"""

from __future__ import annotations

import json
from dataclasses import MISSING, fields
from pathlib import Path

from cli import MissingInput, UsageError
from data.atomic import write_json_atomic, write_text_atomic
from rl.tasks import EPISODES_VERSION, TASKS, EpisodeSpec
from sim.scenes import all_scene_names
from sim.vocab import CATEGORIES, VARIANTS


def write(out: Path, split: str, episodes: list[EpisodeSpec], meta: dict) -> Path:
    path = out / f"{split}.jsonl"
    write_text_atomic(path, "".join(json.dumps(e.to_json()) + "\n" for e in episodes))
    write_json_atomic(out / f"{split}.json", {"version": EPISODES_VERSION, "count": len(episodes), **meta})
    return path


def load_episodes(path: str | Path, task: str | None = None, check_targets: bool = True) -> list[EpisodeSpec]:
    """Episodes from a ``<split>.jsonl``, checking the version in its ``.json``, every line, that ids are
    unique and (``check_targets``) that every target can be reached on its scene's static grid."""
    path = Path(path)
    meta_path = path.with_suffix(".json")
    if not path.exists() or not meta_path.exists():
        raise MissingInput(
            f"{path}: no episode dataset; make one with `python -m rl.episodes task={task or 'obsnav'} "
            f"split={path.stem} count=N`"
        )
    try:
        meta = json.loads(meta_path.read_text())
    except json.JSONDecodeError as err:
        raise UsageError(f"{meta_path}: not JSON ({err})") from None
    if meta.get("version") != EPISODES_VERSION:
        raise UsageError(
            f"{path}: episode version {meta.get('version')}, this code reads {EPISODES_VERSION}; regenerate"
        )
    episodes = []
    for number, line in enumerate(path.read_text().splitlines(), 1):
        if line.strip():
            episodes.append(parse_episode(line, f"{path}:{number}"))
            if task and episodes[-1].task != task:
                raise UsageError(f"{path}:{number}: an episode of task {episodes[-1].task}, not {task}")
    if not episodes:
        raise UsageError(f"{path}: holds no episodes; make them with `python -m rl.episodes`")
    seen: dict[str, int] = {}
    for number, episode in enumerate(episodes, 1):
        if episode.episode_id in seen:
            raise UsageError(
                f"{path}:{number}: episode id {episode.episode_id!r} again (first on line {seen[episode.episode_id]}): "
                "ids name the videos and the records' episodes, so each must be one episode's; regenerate the file"
            )
        seen[episode.episode_id] = number
    if check_targets:
        unreachable_targets(episodes, path)
    return episodes


def split_of(path: str | Path, episodes: list[EpisodeSpec]) -> str:
    """The split an episode file holds: its ``.json``'s, else its episodes' own (``mixed`` if they differ)."""
    meta_path = Path(path).with_suffix(".json")
    meta = json.loads(meta_path.read_text()) if meta_path.exists() else {}
    if meta.get("split"):
        return meta["split"]
    splits = {e.split for e in episodes}
    return splits.pop() if len(splits) == 1 else "mixed"


def unreachable_targets(episodes: list[EpisodeSpec], path, world: dict | None = None) -> None:
    """Refuse a file with an episode whose target no path reaches on the scene's static grid (inside a
    wall or furniture, or outside the room): every metric of it would be infinite. ``world``: the world
    settings the grid depends on (the agent's size, the cell), the defaults if None."""
    import math

    from sim.config import world_config_from
    from sim.navgrid import NavGrid
    from sim.scenes import scene_spec
    from sim.world import _static_free

    config = world_config_from(world or {})
    grids: dict[str, NavGrid] = {}
    for number, e in enumerate(episodes, 1):
        if e.scene not in grids:
            grids[e.scene] = NavGrid(_static_free(scene_spec(e.scene), config), config.grid_m)
        grid = grids[e.scene]
        if e.task == "obsnav":
            start = (e.agent[0], e.agent[1])
        else:
            _, _, x, y, _ = e.objects[e.target_object]
            cell = grid.nearest_free_cell(x, y)
            start = grid.center(*cell) if cell is not None else (x, y)
        if not math.isfinite(grid.geodesic(start, tuple(e.target))):
            what = "the agent's start" if e.task == "obsnav" else "the object"
            raise UsageError(
                f"{path}:{number}: episode {e.episode_id}'s target {tuple(e.target)} cannot be reached from "
                f"{what} in {e.scene} (inside a wall or furniture, or outside the room): its distances would be "
                "infinite; regenerate the file or drop that episode"
            )


FIELDS = [f.name for f in fields(EpisodeSpec)]
REQUIRED = [f.name for f in fields(EpisodeSpec) if f.default is MISSING]
LENGTHS = {"agent": 3, "target": 2}  # x, y, yaw / x, y


def parse_episode(line: str, where: str) -> EpisodeSpec:
    """One line of an episodes file; what is wrong with a broken one is said with ``where`` (file:line)."""
    try:
        d = json.loads(line)
    except json.JSONDecodeError as err:
        raise UsageError(f"{where}: not JSON ({err.msg} at column {err.colno})") from None
    if not isinstance(d, dict):
        raise UsageError(f"{where}: an episode is a JSON object, not {type(d).__name__}")
    if missing := [k for k in REQUIRED if k not in d]:
        raise UsageError(f"{where}: missing {', '.join(missing)} (an episode has {', '.join(FIELDS)})")
    if unknown := [k for k in d if k not in FIELDS]:
        raise UsageError(f"{where}: unknown {', '.join(unknown)} (an episode has {', '.join(FIELDS)})")
    if d["task"] not in TASKS:
        raise UsageError(f"{where}: task {d['task']!r}; valid: {', '.join(TASKS)}")
    for key, n in LENGTHS.items():
        if not (isinstance(d[key], list) and len(d[key]) == n and all(_number(v) for v in d[key])):
            raise UsageError(f"{where}: {key} must be {n} numbers, not {d[key]!r}")
    objects = d["objects"]
    if not isinstance(objects, list):
        raise UsageError(f"{where}: objects must be a list of [category, variant, x, y, yaw], not {objects!r}")
    for k, o in enumerate(objects):
        if not (isinstance(o, list) and len(o) == 5 and isinstance(o[0], str) and all(map(_number, o[1:]))):
            raise UsageError(f"{where}: objects[{k}] must be [category, variant, x, y, yaw], not {o!r}")
    check_catalog(d, where)
    return EpisodeSpec.from_json(d)


def check_catalog(d: dict, where: str) -> None:
    """The scene, the object categories and variants, and the target object exist: a file naming others
    (hand-edited, or from another catalog) is refused when loaded, not at the first reset of a worker."""
    if d["scene"] not in (scenes := all_scene_names()):
        raise UsageError(f"{where}: unknown scene {d['scene']!r}; the world has {scenes[0]} ... {scenes[-1]}")
    for k, (category, variant, *_) in enumerate(d["objects"]):
        if category not in CATEGORIES:
            raise UsageError(f"{where}: objects[{k}]: unknown category {category!r}; valid: {', '.join(CATEGORIES)}")
        if variant not in VARIANTS:
            raise UsageError(f"{where}: objects[{k}]: variant {variant!r}; valid: {', '.join(map(str, VARIANTS))}")
    target = d.get("target_object", -1)
    if d["task"] == "objplace" and not (isinstance(target, int) and 0 <= target < len(d["objects"])):
        raise UsageError(f"{where}: target_object {target!r} is not an index into its {len(d['objects'])} objects")


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)

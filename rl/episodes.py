"""``python -m rl.episodes task=obsnav split=train count=200``: episode datasets.

Writes ``episodes/<task>/<split>.jsonl`` (one EpisodeSpec per line) and
``episodes/<task>/<split>.json`` (version, config, counts, the code version and platform that made
it), both atomically.
Episodes cycle over the split's scenes; episode k of scene s draws from a
seed derived from (seed, task, scene, k). Seeds that give no valid episode
(ObsNav: not blockable, or not solvable by pushes within the search depth)
are skipped and counted.

``workers=N`` evaluates candidate seeds in N processes (one World each) while
the parent takes their results in seed order and numbers the episodes, so the
output is the same for every N. Up to 8N candidates are in flight (a few seeds
cost far more than the rest); those not needed are dropped at the end.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import signal
from collections import deque
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, replace
from pathlib import Path

from tqdm import tqdm

from cli import UsageError, code_version, hydra_command
from cli.platform_info import platform_info
from data.atomic import own_folder, write_text_atomic
from rl.config import EpisodesConfig, check_seed  # (importing it registers the schema conf/episodes.yaml composes)
from rl.episode_file import write
from rl.tasks import IN_WAY_CLEARANCE_M, TASKS, EpisodeSpec, GenerationConfig, episode_id, generate_episode
from sim.config import WorldConfig
from sim.scenes import resolve_scenes
from sim.seeding import stable_rng
from sim.world import World

PAPER_COUNTS = {"train": 10000, "val": 2500, "test": 2500}  # count=null means these


def generate(
    task: str,
    split: str,
    scenes: str,
    count: int,
    seed: int,
    gen: GenerationConfig,
    resolution: int = 64,
    progress: bool = True,
    workers: int = 1,
    progress_file: Path | None = None,
) -> tuple[list[EpisodeSpec], int]:
    """``count`` episodes of a task and split, and how many seeds were skipped.

    The result does not depend on ``workers`` (processes evaluating candidate seeds). With
    ``progress_file``, each candidate's outcome is appended to it as it comes, and a rerun with the
    same settings goes on from the candidates it holds (a killed generation keeps what it made).
    """
    if task not in TASKS:
        raise UsageError(f"task={task!r}; valid tasks: {', '.join(TASKS)}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise UsageError(f"workers={workers!r}; must be an integer >= 1")
    names = resolve_scenes(scenes, split)

    def candidate(k: int) -> tuple[str, str, int, GenerationConfig]:
        scene = names[k % len(names)]
        index = k // len(names)
        ep_seed = int(stable_rng("rl-episode", seed, task, scene, index).integers(2**63 - 1))
        return task, scene, ep_seed, gen

    settings = {"task": task, "split": split, "scenes": scenes, "seed": seed, "generation": asdict(gen)}
    episodes, skipped, k = _read_progress(progress_file, settings | {"resolution": resolution}, count)
    log = _open_progress(progress_file, settings | {"resolution": resolution}) if progress_file else None
    bar = tqdm(total=count, initial=min(len(episodes), count), desc=f"{task} {split}", unit="ep", disable=not progress)
    try:
        if workers == 1:
            results = _serial(candidate, resolution, k, len(episodes))
        else:
            results = _parallel(candidate, resolution, workers, k)
        try:
            while len(episodes) < count:
                spec = next(results)
                if workers > 1 and spec is not None:  # generated with running number 0; give it its own
                    placeholder = episode_id(spec.task, spec.scene, 0)
                    if spec.episode_id != placeholder:
                        raise RuntimeError(f"episode id {spec.episode_id!r}, expected {placeholder!r}")
                    spec = replace(spec, episode_id=episode_id(spec.task, spec.scene, len(episodes)))
                if log is not None:
                    log.write(json.dumps({"k": k, "episode": None if spec is None else spec.to_json()}) + "\n")
                    log.flush()
                k += 1
                if spec is None:
                    skipped += 1
                    if skipped > 20 * count + 100:
                        raise UsageError(
                            f"{task}/{split}: {skipped} seeds gave no episode; relax the generation settings"
                            + _why_none(task, gen)
                        )
                    continue
                episodes.append(spec)
                bar.update(1)
        finally:
            results.close()  # closes the World or terminates the pool
    finally:
        bar.close()
        if log is not None:
            log.close()
    return episodes, skipped


def progress_path(out: Path, split: str) -> Path:
    """Where rl.episodes keeps each candidate's outcome while it generates (hidden: never looks whole)."""
    return out / f".{split}.progress.jsonl"


def _read_progress(path: Path | None, settings: dict, count: int) -> tuple[list[EpisodeSpec], int, int]:
    """(episodes, skipped, next candidate) that an interrupted generation with these settings left,
    up to its ``count``-th episode."""
    if path is None or not path.exists():
        return [], 0, 0
    lines = path.read_text().splitlines()
    try:
        header = json.loads(lines[0]) if lines else None
    except json.JSONDecodeError:
        header = None
    if header != {"settings": settings}:
        path.unlink()  # another generation's: start over
        return [], 0, 0
    episodes, skipped, k = [], 0, 0
    for line in lines[1:]:
        if len(episodes) >= count:
            break
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            break  # the line a kill cut
        if row.get("k") != k:
            break
        if row["episode"] is None:
            skipped += 1
        else:
            episodes.append(EpisodeSpec.from_json(row["episode"]))
        k += 1
    print(f"{path}: going on from candidate {k} ({len(episodes)} episodes made before)")
    _rewrite_progress(path, settings, lines[1 : k + 1])
    return episodes, skipped, k


def _rewrite_progress(path: Path, settings: dict, rows: list[str]) -> None:
    write_text_atomic(path, "".join(line + "\n" for line in [json.dumps({"settings": settings}), *rows]))


def _open_progress(path: Path, settings: dict):
    if not path.exists():
        _rewrite_progress(path, settings, [])
    return open(path, "a")


def _make_world(resolution: int) -> World:
    cfg = WorldConfig()
    cfg.camera.resolution = resolution
    return World(cfg)


def _serial(candidate, resolution: int, k: int = 0, made: int = 0):
    """Candidates k, k + 1, ... evaluated in this process; the running number is the real one."""
    world = _make_world(resolution)
    try:
        while True:
            task, scene, ep_seed, gen = candidate(k)
            spec = generate_episode(task, world, scene, ep_seed, made, gen)
            made += spec is not None
            k += 1
            yield spec
    finally:
        world.close()


_world: World | None = None
LOOKAHEAD = 8  # candidates in flight per worker


def _init_worker(resolution: int) -> None:
    global _world
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle; it terminates the pool
    _world = _make_world(resolution)


def _work(args) -> EpisodeSpec | None:
    task, scene, ep_seed, gen = args
    return generate_episode(task, _world, scene, ep_seed, 0, gen)


def _parallel(candidate, resolution: int, workers: int, k: int = 0):
    """Candidates evaluated by a pool, yielded in k order.

    At most ``LOOKAHEAD * workers`` are in flight, so that the other workers go on
    while one is on a slow seed. A worker that dies (killed, out of memory)
    breaks the pool, and the parent says so instead of waiting for it forever.
    """
    pool = ProcessPoolExecutor(
        workers, mp_context=mp.get_context("fork"), initializer=_init_worker, initargs=(resolution,)
    )
    try:
        pending = deque()
        while True:
            while len(pending) < LOOKAHEAD * workers:
                pending.append(pool.submit(_work, candidate(k)))
                k += 1
            try:
                result = pending.popleft().result()
            except BrokenProcessPool:
                raise UsageError(
                    "an episode-generation worker died (killed or out of memory); rerun the command: "
                    "the file comes out the same for any number of workers"
                ) from None
            yield result
    finally:
        # drop the look-ahead, also on errors and Ctrl-C: the pool has no terminate of its own,
        # so its workers (slow seeds can take a minute) are ended by hand. shutdown(wait=False)
        # forgets the pool's manager thread, which also reaps the workers: it is joined here, else
        # a worker can outlive this call in multiprocessing's books.
        processes = list((pool._processes or {}).values())
        manager = pool._executor_manager_thread
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.terminate()
        if manager is not None:
            manager.join()
        for process in processes:
            process.join()


def _why_none(task: str, gen: GenerationConfig) -> str:
    """The likely reason no seed gives an episode, where the settings make one plain."""
    if task == "objplace" and gen.distractors_in_way > 0 and gen.max_distance_m < 2 * IN_WAY_CLEARANCE_M:
        return (
            f" (a distractor in the way stands >= {IN_WAY_CLEARANCE_M} m from the object and the target, so a "
            f"target at most {gen.max_distance_m} m away has room for one only off the straight line: set "
            f"generation.distractors_in_way=0 or generation.max_distance_m >= {2 * IN_WAY_CLEARANCE_M})"
        )
    return ""


def _episodes_job(c: EpisodesConfig) -> None:
    task, split = c.task.name, c.split
    count = PAPER_COUNTS.get(split, 100) if c.count is None else c.count
    check_seed(c.seed)
    out = Path(c.out)
    check_writable(out)  # before any work: generating for an hour and then failing to write loses it
    settings = {"task": task, "split": split, "scenes": c.scenes, "seed": c.seed, "count": count}
    check_replaceable(out, split, settings | {"generation": asdict(c.generation)}, c.force)
    with own_folder(out):
        episodes, skipped = generate(
            task,
            split,
            c.scenes,
            count,
            c.seed,
            c.generation,
            c.resolution,
            c.progress,
            c.workers,
            progress_path(out, split),
        )
        meta = {"task": task, "split": split, "scenes": c.scenes, "seed": c.seed, "skipped_seeds": skipped}
        # what made the bytes: a file regenerated elsewhere can differ (a record's digest then no longer matches)
        made_by = {"code_version": code_version(), "platform": platform_info()}
        path = write(out, split, episodes, meta | {"generation": asdict(c.generation)} | made_by)
        progress_path(out, split).unlink(missing_ok=True)
    print(f"wrote {len(episodes)} {task} {split} episodes to {path} ({skipped} seeds gave none)")


def check_replaceable(out: Path, split: str, settings: dict, force: bool) -> None:
    """Refuse to replace ``<split>.jsonl`` made with other settings (another count, seed, scenes or
    generation) unless ``force``: the same settings make the same file again."""
    meta_path = out / f"{split}.json"
    if force or not meta_path.exists():
        return
    try:
        held = json.loads(meta_path.read_text())
    except (OSError, ValueError):
        return  # not one rl.episodes wrote whole: replaced
    if "generation" not in held:  # hand-made, or another tool's: not this command's to replace
        raise UsageError(
            f"{out / (split + '.jsonl')} holds episodes that rl.episodes did not make (its {meta_path.name} says "
            "nothing of how): give another out=, or force=true to replace them"
        )
    differ = [f"{k}={held[k]!r} there, {v!r} here" for k, v in settings.items() if k in held and held[k] != v]
    if differ:
        raise UsageError(
            f"{out / (split + '.jsonl')} holds episodes made with other settings ({'; '.join(differ[:3])}): give "
            "another out=, the settings it was made with, or force=true to replace it"
        )


def check_writable(out: Path) -> None:
    """``out`` is a folder this process can write in, or can be made; one line saying why not."""
    existing = next((p for p in [out, *out.parents] if p.exists()), Path("."))
    if not existing.is_dir():
        raise UsageError(f"out={out}: {existing} is a file, not a folder; name a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise UsageError(f"out={out}: cannot write in {existing}; name a folder you can write in")


main = hydra_command("episodes", _episodes_job, typed=True)

if __name__ == "__main__":
    main()

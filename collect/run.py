"""Run a collection: plan, skip finished shards, collect the rest, finalize.

Finished shards (sidecar present, files matching its sizes and sha256) are
skipped, so rerunning the same command after a kill does only the missing
work. Collectors started on the same directory share the work: each shard is
collected under its lock, a shard locked by another collector is left to it
(and waited for), and whichever finishes last writes the manifest,
``stats.json`` and the dataset card from the sidecars.
"""

from __future__ import annotations

import contextlib
import errno
import json
import multiprocessing as mp
import os
import platform
import sys
from datetime import UTC, datetime
from pathlib import Path

from tqdm import tqdm

from cli import UsageError, code_version
from cli.platform_info import platform_info
from collect import stats as stats_lib
from collect.config import CollectConfig, validate
from collect.plan import data_config, fingerprint, make_plan, select_shards
from collect.shard import collect_shard, lock_path, shard_is_complete, shard_paths, sidecar_path
from data.atomic import remove_stale_temporaries, try_lock, write_json_atomic
from data.card import write_card
from data.schema import SCHEMA_VERSION

PLAN_FILE = "plan.json"
MANIFEST_FILE = "manifest.json"


class ConfigMismatch(UsageError):
    pass


class OutputError(UsageError):
    """Writing the dataset failed (a full disk, no permission); nothing partial is left."""


def _check_or_write_plan(out: Path, config: CollectConfig, fp: str) -> None:
    plan_file = out / PLAN_FILE
    if plan_file.exists():
        existing = json.loads(plan_file.read_text())
        if existing["fingerprint"] != fp:
            old, new = existing["config"], data_config(config.as_dict())
            diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
            raise ConfigMismatch(
                f"{out} holds a dataset collected with a different config (differs in: {', '.join(diff)}); "
                f"use another out=DIR, or delete {out} to start over"
            )
        return
    plan = {"fingerprint": fp, "schema_version": SCHEMA_VERSION, "config": data_config(config.as_dict())}
    write_json_atomic(plan_file, plan)


_counter = None


def _init_worker(counter) -> None:
    global _counter
    _counter = counter


def _tick() -> None:
    with _counter.get_lock():
        _counter.value += 1


def _work(args):
    job, config, out, fp, wait = args
    return _claim(job, config, Path(out), fp, wait, on_step=_tick)


def _claim(job, config: CollectConfig, out: Path, fp: str, wait: bool, on_step) -> tuple[int, str, int]:
    """Collect a shard under its lock; returns (index, "collected" | "done" | "busy", rows).

    "busy": another collector holds it (only when not ``wait``); "done": another
    collector finished it since this one looked.
    """
    with try_lock(lock_path(out, job), wait) as held:
        if not held:
            return job.index, "busy", 0
        if shard_is_complete(out, job, config.format, fp):
            return job.index, "done", 0
        return job.index, "collected", collect_shard(job, config, out, fp, on_step=on_step)["rows"]


def collect(config: CollectConfig | dict) -> Path:
    """Collect the dataset a config describes (its dataclass, or a plain dict: a test's); returns its directory.

    Raises a UsageError (one line to show) for a bad config, another config
    in ``out``, or a failure to write (OutputError); nothing partial is left.
    """
    config = validate(config)
    out = Path(config.out)
    plan = make_plan(config.scenes, config.split, config.episodes_per_scene, config.episodes_per_shard, config.seed)
    finished_before = {j.index for j in plan if sidecar_path(out, j).exists()}
    made = [p for p in (out, *out.parents) if not p.exists()]  # the folders this run makes
    try:
        _collect(out, config, plan)
    except BaseException as err:
        with contextlib.suppress(OSError):  # the error to report is the first one
            _remove_partial(out)  # the pool is gone by now, so its workers' temporaries are stale
            if made and not any(sidecar_path(out, j).exists() for j in plan):
                _remove_made(out, made)  # nothing finished: no plan.json or empty folder to refuse a rerun
        if isinstance(err, OSError):
            raise OutputError(_write_error(err, out, config, plan, finished_before)) from None
        raise
    return out


def _collect(out: Path, config: CollectConfig, plan) -> None:
    todo_range = select_shards(plan, config.shards)
    fp = fingerprint(config.as_dict())
    out.mkdir(parents=True, exist_ok=True)
    _check_or_write_plan(out, config, fp)
    removed = _remove_partial(out)
    if removed:
        print(f"removed {len(removed)} partial files from an interrupted run")
    todo = [j for j in todo_range if not shard_is_complete(out, j, config.format, fp)]
    skipped = len(todo_range) - len(todo)
    steps = config.steps_per_episode
    total = sum(len(j.episodes) for j in todo) * steps
    print(
        f"{out}: {len(plan)} shards in the plan, {len(todo_range)} selected, {skipped} already finished, "
        f"{len(todo)} to collect ({total} transitions) with {config.workers} worker(s)"
    )
    interactive = sys.stderr.isatty()  # in logs, a line every 10 s rather than a redraw every 0.1 s
    bar = tqdm(
        total=total,
        unit="tr",
        desc="collect",
        disable=not config.progress or total == 0,
        smoothing=0.1,
        mininterval=0.1 if interactive else 10.0,
    )
    try:
        busy = _run(todo, config, out, fp, bar, wait=False)
        if busy:  # held by another collector: wait for each, and collect it if that one did not finish
            names = ", ".join(j.name for j in busy[:3]) + (", ..." if len(busy) > 3 else "")
            tqdm.write(f"waiting for shards that another process is collecting: {names}")
            _run(busy, config, out, fp, bar, wait=True)
    finally:
        bar.close()
    _remove_partial(out)  # e.g. of a collector killed beside this one
    if all(shard_is_complete(out, j, config.format, fp, check_hash=False) for j in plan):
        finalize(out, config, plan, fp)
        print(f"{out}: complete; see {out / 'README.md'}")
    else:
        missing = [j.index for j in plan if not sidecar_path(out, j).exists()]
        print(f"{out}: {len(missing)} shards still to collect (e.g. {missing[:5]}); rerun to continue")


def _run(todo, config, out, fp, bar, wait: bool) -> list:
    """Claim and collect each shard, logging a line per shard; returns the busy ones."""
    by_index = {j.index: j for j in todo}
    if config.workers <= 1 or len(todo) <= 1:
        results = (_claim(j, config, out, fp, wait, on_step=lambda: bar.update(1)) for j in todo)
    else:
        results = _pool_results(todo, config, out, fp, bar, wait)
    busy = []
    with contextlib.closing(results):  # on an error here too, the pool ends before the caller cleans up
        for index, status, rows in results:
            name = by_index[index].name
            if status == "collected":
                tqdm.write(f"{name}: collected ({rows} transitions)")
            elif status == "done":
                tqdm.write(f"{name}: finished by another process")
            else:
                busy.append(by_index[index])
    return busy


def _pool_results(todo, config, out, fp, bar, wait: bool):
    """Yield _claim's results from a pool of worker processes, as they finish."""
    ctx = mp.get_context("fork")
    counter = ctx.Value("q", 0)
    start = bar.n
    workers = min(config.workers, len(todo))
    # Leaving the block (an error in a worker included) terminates and joins the workers.
    with ctx.Pool(workers, initializer=_init_worker, initargs=(counter,), maxtasksperchild=None) as pool:
        pending = pool.imap_unordered(_work, [(j, config, str(out), fp, wait) for j in todo])
        for _ in todo:
            while True:
                try:
                    result = pending.next(timeout=0.2)
                    break
                except mp.TimeoutError:
                    bar.update(start + counter.value - bar.n)
            bar.update(start + counter.value - bar.n)
            yield result


def _remove_made(out: Path, made: list[Path]) -> None:
    """Remove a dataset folder this run made and finished nothing in: its plan and empty folders."""
    (out / PLAN_FILE).unlink(missing_ok=True)
    for sub in sorted((p for p in out.rglob("*") if p.is_dir()), key=lambda p: len(p.parts), reverse=True):
        if not any(sub.iterdir()):
            sub.rmdir()
    for folder in made:  # out first, then the parents it needed
        if folder.is_dir() and not any(folder.iterdir()):
            folder.rmdir()


def _remove_partial(out: Path) -> list[Path]:
    """Remove temporaries and shard locks left by processes that are no longer running."""
    for lock in (out / "shards").glob(".shard-*.lock"):
        with try_lock(lock):  # removed on release when free; kept when held
            pass
    return remove_stale_temporaries(out)


def _write_error(err: OSError, out: Path, config: CollectConfig, plan, finished_before: set[int]) -> str:
    """One line: what failed, how much got written, what to do."""
    finished = [j for j in plan if sidecar_path(out, j).exists()]
    new = [j for j in finished if j.index not in finished_before]
    size = sum(p.stat().st_size for j in new for p in shard_paths(out, j, config.format).values() if p.exists())
    amount = f"{size / 1e6:.1f} MB" if size >= 1e5 else f"{size / 1e3:.0f} kB"
    written = (
        f"this run wrote {len(new)} shard{'' if len(new) == 1 else 's'} ({amount}); "
        f"{len(finished)} of {len(plan)} shards are finished and kept, partial files removed"
    )
    reason = os.strerror(err.errno) if err.errno else str(err).splitlines()[0]
    if err.errno in (errno.ENOSPC, errno.EDQUOT):
        return f"the disk at {out} is full ({reason}): {written}; free some space and rerun to continue"
    return f"could not write {err.filename or out} ({reason}): {written}; rerun once that is fixed"


def finalize(out: Path, config: CollectConfig, plan, fp: str) -> dict:
    """Write manifest.json, stats.json and README.md from the shards' sidecars."""
    sidecars = [json.loads(sidecar_path(out, j).read_text()) for j in plan]
    stats = stats_lib.merge([s["stats"] for s in sidecars])
    manifest = {
        "schema_version": SCHEMA_VERSION,
        "fingerprint": fp,
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "code_version": code_version(),
        "python": platform.python_version(),
        "platform": platform_info(),  # the shards' bytes depend on the renderer's and physics' platform
        "config": config.as_dict(),
        "seed": config.seed,
        "rows": sum(s["rows"] for s in sidecars),
        "splits": _split_counts(sidecars, config),
        "shards": [{k: s[k] for k in ("index", "rows", "episodes", "files")} for s in sidecars],
    }
    write_json_atomic(out / "stats.json", stats)
    write_json_atomic(out / MANIFEST_FILE, manifest)
    write_card(out, manifest, stats)
    return manifest


def _split_counts(sidecars, config) -> dict:
    from sim.scenes import split_of

    counts: dict[str, dict] = {}
    steps = config.steps_per_episode
    for s in sidecars:
        for e in s["episodes"]:
            c = counts.setdefault(split_of(e["scene"]), {"episodes": 0, "rows": 0, "scenes": set()})
            c["episodes"] += 1
            c["rows"] += steps
            c["scenes"].add(e["scene"])
    return {
        k: {"episodes": v["episodes"], "rows": v["rows"], "scenes": sorted(v["scenes"])}
        for k, v in sorted(counts.items())
    }

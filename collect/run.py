"""Run a collection: plan, skip finished shards, collect the rest, finalize.

Finished shards (sidecar present, files matching its sizes and sha256) are
skipped, so rerunning the same command after a kill does only the missing
work. When every shard of the plan is finished, the manifest, ``stats.json``
and the dataset card are (re)written from the sidecars.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import platform
import subprocess
import sys
from datetime import UTC, datetime
from pathlib import Path

from tqdm import tqdm

from collect import stats as stats_lib
from collect.card import write_card
from collect.plan import data_config, fingerprint, make_plan, select_shards
from collect.shard import collect_shard, formats_of, shard_is_complete, sidecar_path
from data.atomic import remove_stale_temporaries, write_json_atomic
from data.schema import SCHEMA_VERSION

PLAN_FILE = "plan.json"
MANIFEST_FILE = "manifest.json"


class ConfigMismatch(ValueError):
    pass


def code_version() -> str:
    """The git commit of this code, if it is a git checkout, else the package version."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        pkg = version("pushnav")
    except PackageNotFoundError:
        pkg = "unknown"
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=Path(__file__).parent,
            capture_output=True,
            text=True,
            timeout=5,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain"], cwd=Path(__file__).parent, capture_output=True, text=True, timeout=5
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        sha, dirty = "", ""
    return f"pushnav {pkg}" + (f" git {sha}{'+dirty' if dirty else ''}" if sha else "")


def _check_or_write_plan(out: Path, config: dict, fp: str) -> None:
    plan_file = out / PLAN_FILE
    if plan_file.exists():
        existing = json.loads(plan_file.read_text())
        if existing["fingerprint"] != fp:
            old, new = existing["config"], data_config(config)
            diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
            raise ConfigMismatch(
                f"{out} holds a dataset collected with a different config (differs in: {', '.join(diff)}); "
                f"use another out=DIR, or delete {out} to start over"
            )
        return
    write_json_atomic(plan_file, {"fingerprint": fp, "schema_version": SCHEMA_VERSION, "config": data_config(config)})


_counter = None


def _init_worker(counter) -> None:
    global _counter
    _counter = counter


def _tick() -> None:
    with _counter.get_lock():
        _counter.value += 1


def _work(args):
    job, config, out, fp = args
    return collect_shard(job, config, Path(out), fp, on_step=_tick)


def collect(config: dict) -> Path:
    """Collect the dataset described by a resolved config dict; returns its directory."""
    out = Path(config["out"])
    formats_of(config["format"])  # validate early
    plan = make_plan(
        config["scenes"], config["split"], config["episodes_per_scene"], config["episodes_per_shard"], config["seed"]
    )
    todo_range = select_shards(plan, config["shards"])
    fp = fingerprint(config)
    out.mkdir(parents=True, exist_ok=True)
    _check_or_write_plan(out, config, fp)
    removed = remove_stale_temporaries(out)
    if removed:
        print(f"removed {len(removed)} partial files from an interrupted run")
    todo = [j for j in todo_range if not shard_is_complete(out, j, config["format"], fp)]
    skipped = len(todo_range) - len(todo)
    steps = config["steps_per_episode"]
    total = sum(len(j.episodes) for j in todo) * steps
    print(
        f"{out}: {len(plan)} shards in the plan, {len(todo_range)} selected, {skipped} already finished, "
        f"{len(todo)} to collect ({total} transitions) with {config['workers']} worker(s)"
    )
    interactive = sys.stderr.isatty()  # in logs, a line every 10 s rather than a redraw every 0.1 s
    bar = tqdm(
        total=total,
        unit="tr",
        desc="collect",
        disable=not config["progress"] or total == 0,
        smoothing=0.1,
        mininterval=0.1 if interactive else 10.0,
    )
    try:
        if config["workers"] <= 1 or len(todo) <= 1:
            for job in todo:
                collect_shard(job, config, out, fp, on_step=lambda: bar.update(1))
        else:
            _run_pool(todo, config, out, fp, bar)
    finally:
        bar.close()
    if all(shard_is_complete(out, j, config["format"], fp, check_hash=False) for j in plan):
        finalize(out, config, plan, fp)
        print(f"{out}: complete; see {out / 'README.md'}")
    else:
        missing = [j.index for j in plan if not sidecar_path(out, j).exists()]
        print(f"{out}: {len(missing)} shards still to collect (e.g. {missing[:5]}); rerun to continue")
    return out


def _run_pool(todo, config, out, fp, bar) -> None:
    ctx = mp.get_context("fork")
    counter = ctx.Value("q", 0)
    workers = min(config["workers"], len(todo))
    with ctx.Pool(workers, initializer=_init_worker, initargs=(counter,), maxtasksperchild=None) as pool:
        pending = pool.imap_unordered(_work, [(j, config, str(out), fp) for j in todo])
        done = 0
        while done < len(todo):
            try:
                pending.next(timeout=0.2)
                done += 1
            except mp.TimeoutError:
                pass
            bar.update(counter.value - bar.n)
        bar.update(counter.value - bar.n)


def finalize(out: Path, config: dict, plan, fp: str) -> dict:
    """Write manifest.json, stats.json and README.md from the shards' sidecars."""
    sidecars = [json.loads(sidecar_path(out, j).read_text()) for j in plan]
    stats = stats_lib.merge([s["stats"] for s in sidecars])
    manifest = {
        "schema_version": SCHEMA_VERSION,
        "fingerprint": fp,
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "code_version": code_version(),
        "python": platform.python_version(),
        "config": config,
        "seed": config["seed"],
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
    steps = config["steps_per_episode"]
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

"""Rerun one committed suite record and say which reproducibility statement holds for it.

    python bench/rerun_record.py [RECORD] [--work runs/rerun] [--out report.json]

RECORD (default ``results/objplace_ahead_small/rgbd/seed0.json``, a 30k-step run) is retrained
with its own ``config`` (settings the record predates take the defaults its suite's command gives
now) into a fresh folder under ``--work``, on the episode files the record names (made with the
suite's ``prepare:`` commands if missing; their sha256 must be the record's, or it is no rerun).
The new metrics.csv is compared with the record's curve on the columns both have, and the new
policy is evaluated as the suite evaluates it (its ``eval:`` settings, the record's seed). The
report says whether the run came back bit for bit (what the same platform gives) or is another
sample (another platform: read it against the record's 95 % bootstrap interval of its test SR).
A run resumed on another machine than it started on (its record's ``train_platforms`` lists
both) comes back bit for bit on neither: the report counts it as another platform's.
Records made before rl.eval gave each episode its own generator (seeded by (seed, episode))
cannot have their test outcomes reproduced by the current eval on any platform; the report says
so where the record's code version predates that change.
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import numpy as np  # noqa: E402
from omegaconf import OmegaConf  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_RECORD = "results/objplace_ahead_small/rgbd/seed0.json"
RESAMPLES = 10_000
EVAL_CHANGE = "def episode_generator"  # rl.eval's per-episode generators: the commit that added it


def overlay(base: dict, record: dict, path: str = "") -> tuple[dict, list[str], list[str]]:
    """``record``'s values over ``base`` (nested dicts merged): (config, keys only base has, keys only
    the record has)."""
    out, defaulted, extra = copy.deepcopy(base), [], []
    for key in base:
        if key not in record:
            defaulted.append(f"{path}{key}={base[key]!r}")
    for key, value in record.items():
        if key not in base:
            extra.append(f"{path}{key}")
            out[key] = copy.deepcopy(value)
        elif isinstance(value, dict) and isinstance(base[key], dict):
            out[key], d, e = overlay(base[key], value, f"{path}{key}.")
            defaulted, extra = defaulted + d, extra + e
        else:
            out[key] = copy.deepcopy(value)
    return out, defaulted, extra


def relative(a: float | None, b: float | None) -> float | None:
    if a is None or b is None:
        return None
    scale = max(abs(a), abs(b))
    return abs(a - b) / scale if scale else 0.0


def compare_curves(recorded: list[dict], rerun: list[dict]) -> dict:
    """Bit-identical or not on the columns both curves have; else the first update where they differ."""
    from rl.suite import CURVE_COLUMNS

    if not recorded or not rerun:
        return {"identical": False, "columns": [], "why": "a curve is empty"}
    columns = [c for c in CURVE_COLUMNS if c in recorded[0] and c in rerun[0]]
    new = {row["update"]: row for row in rerun}
    missing = [row["update"] for row in recorded if row["update"] not in new]
    first, worst = None, {}
    for row in recorded:
        other = new.get(row["update"])
        if other is None:
            continue
        differ = {c: (row[c], other[c], relative(row[c], other[c])) for c in columns if row[c] != other[c]}
        for c, (_, _, rel) in differ.items():
            worst[c] = max(worst.get(c, 0.0), rel if rel is not None else float("inf"))
        if differ and first is None:
            first = {
                "update": int(row["update"]),
                "global_step": int(row["global_step"]),
                "columns": {c: {"record": a, "rerun": b, "relative": r} for c, (a, b, r) in differ.items()},
            }
    identical = first is None and not missing and len(recorded) == len(rerun)
    return {
        "identical": identical,
        "columns": columns,
        "rows": [len(recorded), len(rerun)],
        "updates_missing_in_rerun": missing,
        "first_difference": first,
        "max_relative_difference": worst,
        "final": {"record": recorded[-1], "rerun": rerun[-1]},
    }


def bootstrap_interval(successes: np.ndarray, seed: int = 0) -> tuple[float, float]:
    rng = np.random.default_rng(seed)
    means = successes[rng.integers(0, len(successes), (RESAMPLES, len(successes)))].mean(1)
    low, high = np.percentile(means, [2.5, 97.5])
    return float(low), float(high)


def compare_eval(recorded: list[dict], rerun: list[dict]) -> dict:
    a = np.array([e["success"] for e in recorded], float)
    b = np.array([e["success"] for e in rerun], float)
    keys = sorted(set(recorded[0]) & set(rerun[0])) if recorded and rerun else []
    same = len(recorded) == len(rerun) and all(
        x.get("episode_id") == y.get("episode_id") for x, y in zip(recorded, rerun)
    )
    outcome_differs = [i for i, (x, y) in enumerate(zip(recorded, rerun)) if any(x[k] != y[k] for k in keys)]
    success_differs = [i for i, (x, y) in enumerate(zip(recorded, rerun)) if x["success"] != y["success"]]
    low, high = bootstrap_interval(a)
    sr = float(b.mean())
    return {
        "episodes": [len(recorded), len(rerun)],
        "same_episode_ids": same,
        "equal_per_episode": same and not outcome_differs,
        "compared_keys": keys,
        "episodes_whose_outcome_differs": len(outcome_differs) if same else None,
        "episodes_whose_success_differs": len(success_differs) if same else None,
        "record_sr": float(a.mean()),
        "record_sr_95": [low, high],
        "bootstrap": {"resamples": RESAMPLES, "seed": 0},
        "rerun_sr": sr,
        "rerun_sr_inside": low <= sr <= high,
    }


def git(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=30)


def predates_eval_change(code_version: str | None) -> bool | None:
    """Whether the record's commit precedes rl.eval's per-episode generators (None: can't tell)."""
    match = re.search(r"git ([0-9a-f]{7,40})", code_version or "")
    try:
        intro = git("log", "--reverse", "--format=%H", "-S", EVAL_CHANGE, "--", "rl/eval.py").stdout.split()
        if not match or not intro:
            return None
        done = git("merge-base", "--is-ancestor", intro[0], match.group(1)).returncode
    except (OSError, subprocess.SubprocessError):
        return None
    return {0: False, 1: True}.get(done)


def describe_platform(p: dict | None) -> str:
    if not p:
        return "not recorded: made before records named their platform"
    threads = f", {p.get('torch_threads')} torch threads" if p.get("torch_threads") else ""
    return (
        f"{p.get('cpu')} ({p.get('machine')}, torch kernels {p.get('torch_cpu_capability')}), torch "
        f"{p.get('torch')}, numpy {p.get('numpy')}, pybullet {p.get('pybullet')}{threads}"
    )


def fmt(x: float | None) -> str:
    return "none" if x is None else f"{x:.6g}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("record", nargs="?", default=DEFAULT_RECORD)
    parser.add_argument("--work", default="runs/rerun", help="the rerun goes into a fresh folder under it")
    parser.add_argument("--out", help="also write the report as JSON here")
    args = parser.parse_args()
    record_file = Path(args.record).resolve()
    work = Path(args.work).resolve()
    out_json = Path(args.out).resolve() if args.out else None
    os.chdir(ROOT)  # the suite's paths (episodes/, checkpoints/) are the repository's

    from cli import UsageError, code_version, compose
    from cli.platform_info import platform_info, same_platform
    from data.atomic import write_json_atomic
    from rl.config import RANDOM
    from rl.eval import run_eval
    from rl.suite import prepare, read_curve
    from rl.train import train

    record = json.loads(record_file.read_text())
    name, method, seed = record["suite"], record["method"], int(record["seed"])
    report = {
        "record": str(record_file.relative_to(ROOT) if record_file.is_relative_to(ROOT) else record_file),
        "suite": name,
        "method": method,
        "seed": seed,
        "record_code_version": record.get("code_version"),
        "code_version": code_version(),
        "record_platform": record.get("platform"),
        "platform": platform_info(),
    }
    # a run resumed on another machine trained on each: no single platform gives it back bit for bit
    trained_on = record.get("train_platforms") or [report["record_platform"]]
    report["record_train_platforms"] = trained_on
    report["same_platform"] = all(same_platform(p, report["platform"]) for p in trained_on)
    elsewhere = [p for p in trained_on if not same_platform(p, report["record_platform"])]
    lines = [
        f"record: {report['record']} ({name}, {method}, seed {seed}; code {report['record_code_version']})",
        f"  its platform: {describe_platform(report['record_platform'])}",
        *[f"  also trained on: {describe_platform(p)}" for p in elsewhere],
        f"  this machine: {describe_platform(report['platform'])} (code {report['code_version']})",
        f"  same platform: {'yes' if report['same_platform'] else 'no'}",
    ]

    def finish(closing: str, code: int = 0) -> None:
        report["verdict"] = closing
        lines.append(closing)
        print("\n".join(lines), flush=True)
        if out_json is not None:
            write_json_atomic(out_json, report)
        sys.exit(code)

    if method == RANDOM:
        finish(f"no rerun: {method} records train nothing (rl.eval run=random alone reproduces them)", 2)
    suite = OmegaConf.to_container(compose("rl_suite", [f"suite={name}"]), resolve=True)["suite"]

    # 1. the episodes the record was made on
    print(f"{name}: the episode files of {method}/{seed} (made if missing) ...", flush=True)
    try:
        prepare(suite, False, [(method, seed)])
    except UsageError as err:
        finish(f"no rerun: the suite's inputs could not be made as its prepare: says ({err})", 2)
    made_on = record.get("episodes_sha256")
    if made_on:
        now = {p: hashlib.sha256(Path(p).read_bytes()).hexdigest() for p in made_on if Path(p).exists()}
        changed = [p for p, sha in made_on.items() if now.get(p) != sha]
        report["episodes_sha256"] = {p: {"record": sha, "now": now.get(p)} for p, sha in made_on.items()}
        lines.append(
            f"episodes: {', '.join(made_on)}: " + (f"{', '.join(changed)} differ" if changed else "sha256 equal")
        )
        if changed:
            finish(
                f"no rerun: {', '.join(changed)} hold other episodes than the record was made on (sha256 differs): "
                "another episode file is another experiment",
                1,
            )
    else:
        report["episodes_sha256"] = None
        lines.append("episodes: the record predates episode fingerprints: not checked")

    # 2. retrain with the record's own config
    stamp = time.strftime("%Y%m%d-%H%M%S")
    out = work / name / method / f"seed{seed}-{stamp}"
    while out.exists():  # fresh: an existing folder would be resumed, not rerun
        out = out.with_name(out.name + "x")
    command = [f"task={suite['task']}", *suite["train"], *suite["methods"][method], f"seed={seed}", f"out={out}"]
    current = OmegaConf.to_container(compose("rl_train", command), resolve=True)
    cfg, defaulted, extra = overlay(current, {**record["config"], "out": str(out), "progress": False})
    report["run"] = str(out)
    report["config_defaulted"] = defaulted
    report["config_record_only"] = extra
    print(f"training {out} ({cfg['total_steps']} env steps) ...", flush=True)
    started = time.time()
    train(cfg)
    report["train_seconds"] = round(time.time() - started, 1)
    lines.append(
        f"retrained in {report['train_seconds']:.0f} s (the record's run took {record.get('seconds')} s with its eval)"
        f" into {out}"
    )
    if defaulted:
        lines.append(f"  settings the record predates, at today's defaults: {', '.join(defaulted)}")
    if extra:
        lines.append(f"  settings of the record today's code does not know: {', '.join(extra)}")

    # 3. the training curves
    curve = compare_curves(record["curve"], read_curve(out / "metrics.csv"))
    report["curve"] = curve
    if curve["identical"]:
        lines.append(f"curve: bit-identical ({len(record['curve'])} rows; {', '.join(curve['columns'])})")
    else:
        first = curve["first_difference"]
        lines.append(f"curve: differs (rows {curve['rows'][0]} recorded, {curve['rows'][1]} rerun)")
        if first:
            diffs = "; ".join(
                f"{c} {d['record']!r} -> {d['rerun']!r} (relative {fmt(d['relative'])})"
                for c, d in first["columns"].items()
            )
            lines.append(f"  first at update {first['update']} (step {first['global_step']}): {diffs}")
        if "final" in curve:
            last, again = curve["final"]["record"], curve["final"]["rerun"]
            shown = [c for c in ("success", "spl", "entropy") if c in curve["columns"]]
            lines.append("  last row: " + "; ".join(f"{c} {fmt(last[c])} vs {fmt(again[c])}" for c in shown))

    # 4. the test episodes, as the suite evaluates
    eval_cfg = compose("rl_eval", [f"run={out}", *suite["eval"], f"seed={seed}"])
    started = time.time()
    result, _ = run_eval(OmegaConf.to_container(eval_cfg, resolve=True))
    report["eval_seconds"] = round(time.time() - started, 1)
    test = compare_eval(record["episodes"], result["episodes"])
    test["record_predates_per_episode_generators"] = old_eval = predates_eval_change(record.get("code_version"))
    report["eval"] = test
    low, high = test["record_sr_95"]
    interval = f"[{100 * low:.1f}, {100 * high:.1f}]"
    if test["equal_per_episode"]:
        lines.append(f"eval: equal per episode ({test['episodes'][0]} episodes), SR {100 * test['rerun_sr']:.1f} %")
    else:
        n = test["episodes_whose_outcome_differs"]
        lines.append(
            f"eval: differs ({n} of {test['episodes'][0]} episodes' outcomes, "
            f"{test['episodes_whose_success_differs']} in success); SR {100 * test['rerun_sr']:.1f} % rerun, "
            f"{100 * test['record_sr']:.1f} % recorded, 95 % interval {interval}"
        )
        if old_eval:
            lines.append(
                "  the record predates rl.eval's per-episode generators: its test outcomes cannot come back "
                "bit for bit from today's eval on any platform"
            )
    lines.append(f"  evaluated in {report['eval_seconds']:.0f} s")

    # 5. the statement that holds
    inside = "inside" if test["rerun_sr_inside"] else "outside"
    sr = f"the rerun's test SR {100 * test['rerun_sr']:.1f} % lies {inside} the record's 95 % interval {interval}"
    if curve["identical"] and test["equal_per_episode"]:
        finish("bit for bit: the same platform gives the same run")
    if curve["identical"]:
        finish(f"bit for bit in training (the same platform gives the same run); test outcomes differ, and {sr}")
    if not report["record_platform"]:
        where = "not recorded"
    elif report["same_platform"]:
        where = "the same, so the difference is the code's or the run's, not the platform's"
    else:
        where = f"another: {describe_platform(report['record_platform'])}"
    at = curve["first_difference"]["update"] if curve["first_difference"] else "?"
    finish(f"another sample: training curves differ from update {at} (platform: {where}); {sr}")


if __name__ == "__main__":
    main()

"""Speed of the probability of improvement: rliable's per-resample Mann-Whitney tests against
report.results.probability_of_improvement_fast (all resamples at once), and of a cold report.

    OMP_NUM_THREADS=1 python bench/report_speed.py [--suite results/objplace_ahead_small] [--no-report]

First, for one pair of the suite's committed records (the table's: a method's SR against PPO's, the
first such pair), and for a pair with a real interval (that method against itself, its runs and scenes
turned round), the seconds of the old computation (``_interval_estimates`` with rliable's
``metrics.probability_of_improvement``) and of the new one at ``BOOTSTRAP_REPS`` resamples, their
ratio, and whether their (point, low, high) are equal. Then ``python -m report dir=SUITE`` cold, once
with the new computation and once with the old one patched back in: each on a copy of the suite in a
temporary folder, with a fresh ``out=`` (so no p_improvement_cache.json to reuse: cold by
construction) and no project README to renew, so nothing committed is written; the two summary.json
files must be equal.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

# Run as a script, this file's folder comes first on sys.path and bench/rl.py would shadow the `rl`
# package; take the folder out.
sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import numpy as np  # noqa: E402

import report.results as R  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent

# the old p_improvement, for a subprocess: report with rliable's metric patched back in
OLD_REPORT = """
import sys, numpy as np, report.results as R
from rliable import metrics
def old(scores, baseline, seed=0, reps=None):
    point, ci = R._interval_estimates({"pair": (scores, baseline)}, metrics.probability_of_improvement, seed, reps)
    return float(np.ravel(point["pair"])[0]), *map(float, np.ravel(ci["pair"])[:2])
R.probability_of_improvement_fast = old
from report.command import main
sys.exit(main(sys.argv[1:]))
"""


def old(scores: np.ndarray, baseline: np.ndarray, seed: int, reps: int) -> tuple[float, float, float]:
    from rliable import metrics

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # arch's FutureWarning on random_state
        point, ci = R._interval_estimates({"pair": (scores, baseline)}, metrics.probability_of_improvement, seed, reps)
    return float(np.ravel(point["pair"])[0]), *map(float, np.ravel(ci["pair"])[:2])


def timed(func, *args) -> tuple[float, tuple]:
    start = time.perf_counter()
    out = func(*args)
    return time.perf_counter() - start, out


def cold_report(suite: Path, code: list[str], tmp: Path, name: str) -> tuple[float, dict]:
    """Seconds of `python -m report` on a copy of ``suite`` with an empty cache folder, and the summary it wrote."""
    copy = tmp / name / suite.name
    shutil.copytree(suite, copy)
    out = tmp / name / "report"  # does not exist yet: no cache
    env = os.environ | {"OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}
    args = [f"dir={copy}", f"out={out}", f"readme={tmp / 'no_README.md'}"]
    start = time.perf_counter()
    subprocess.run([sys.executable, *code, *args], check=True, cwd=ROOT, env=env, stdout=subprocess.DEVNULL)
    seconds = time.perf_counter() - start
    summary = json.loads((copy / "summary.json").read_text())
    return seconds, summary


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--suite", default=str(ROOT / "results/objplace_ahead_small"))
    parser.add_argument("--reps", type=int, default=R.BOOTSTRAP_REPS)
    parser.add_argument("--no-report", action="store_true", help="leave out the two cold reports")
    args = parser.parse_args()
    suite = Path(args.suite)

    records = R.load_records(suite)
    baseline = "rgbd" if "rgbd" in records else sorted(records)[0]
    method = next(m for m in sorted(records) if m != baseline)
    x, y = R.score_matrix(records[method], "success"), R.score_matrix(records[baseline], "success")
    pairs = {f"{method} vs {baseline}, SR": (x, y)}
    # the committed pairs may lie wholly on one side (P = 0 or 1, no spread): one with a real interval too
    pairs[f"{method} vs itself with runs and scenes turned round, SR"] = (x, x[::-1, ::-1])
    for name, (x, y) in pairs.items():
        print(f"pair: {name}, score matrices {x.shape} and {y.shape}, {args.reps} resamples")
        old_s, old_out = timed(old, x, y, 0, args.reps)
        new_s, new_out = timed(R.probability_of_improvement_fast, x, y, 0, args.reps)
        diff = float(np.max(np.abs(np.subtract(old_out, new_out))))
        print(f"  old (rliable, Mann-Whitney per scene per resample): {old_s:.2f} s -> {old_out}")
        print(f"  new (probability_of_improvement_fast):             {new_s:.3f} s -> {new_out}")
        print(f"  speed-up: {old_s / new_s:.0f} x; equal: {diff <= 1e-9} (max abs difference {diff:.3g})")

    if not args.no_report:
        with tempfile.TemporaryDirectory() as tmp:
            new_r, new_summary = cold_report(suite, ["-m", "report"], Path(tmp), "new")
            old_r, old_summary = cold_report(suite, ["-c", OLD_REPORT], Path(tmp), "old")
        print(f"cold `python -m report dir={suite.name}`: old {old_r:.1f} s, new {new_r:.1f} s ({old_r / new_r:.1f} x)")
        print(f"summary.json the same with both: {old_summary == new_summary}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

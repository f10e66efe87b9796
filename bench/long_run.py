"""Where one long run's wall time went: training (envs, learner, the rest) and each evaluation.

    python bench/long_run.py results/obsnav_ladder/rgbd/seed4.json [--run runs/suites/obsnav_ladder/rgbd/seed4]

The figure this measures is one 300k-step PPO run with its evaluations on the 250
test episodes, alone on this machine. Run it as a suite run, so that it is also
a ladder record (nothing else may run beside it, which this script cannot check):

    python -m rl.suite suite=obsnav_ladder only=rgbd/4
    python bench/long_run.py results/obsnav_ladder/rgbd/seed4.json

The record's ``phases_s`` holds the wall seconds of each command the suite ran
(rl.train, then each rl.eval). The training's split comes from the run's
metrics.csv: per update, seconds waiting on the envs (``env_s``) and the rest of
the update's wall time (``learner_s``: the policy's forwards in the rollout and
the PPO update). What the training phase spent outside updates is start-up
(imports, scene builds of the first episodes), checkpoints, rung copies and
plots. A resumed run's ``phases_s`` times its last invocation only: the split
says so, and gives the record's ``train_s`` (rl.train's own clock, summed over
every invocation to its last checkpoint) where the record has one.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

# Run as a script, this file's folder comes first on sys.path and bench/rl.py would shadow the `rl` package
sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

from rl.run_log import read_metrics  # noqa: E402


def split(record: dict, metrics: Path) -> dict:
    """Seconds by part of one run, from its record and its metrics.csv."""
    phases = record.get("phases_s")
    if not phases:
        raise SystemExit("error: the record has no phases_s (made before runs were timed by phase); rerun it")
    rows = read_metrics(metrics, ("global_step", "env_s", "learner_s"))
    env = sum(r["env_s"] for r in rows)
    learner = sum(r["learner_s"] for r in rows)
    steps = int(rows[-1]["global_step"]) if rows else 0
    out = {"total": record["seconds"], "train": phases.get("train", 0.0), "env": env, "learner": learner}
    out["train_other"] = out["train"] - env - learner  # negative: the updates span more than this invocation
    evaluations = sorted((k for k in phases if k.startswith("eval")), key=lambda k: (len(k), k))  # step order
    out["evaluations"] = {k: phases[k] for k in evaluations}
    out["eval"] = sum(out["evaluations"].values())
    out["steps"], out["resumed"] = steps, out["train_other"] < 0 or (record.get("invocations") or 1) > 1
    out["train_all"], out["invocations"] = record.get("train_s"), record.get("invocations")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("record", type=Path, help="a suite record (results/<suite>/<method>/seed<k>.json)")
    parser.add_argument("--run", type=Path, help="its run folder (default: the record's config.out)")
    args = parser.parse_args()
    record = json.loads(args.record.read_text())
    metrics = (args.run or Path(record["config"]["out"])) / "metrics.csv"
    if not metrics.exists():
        sys.exit(f"error: {metrics} not found; give the run folder with --run")
    s = split(record, metrics)
    minutes = lambda x: f"{x:8.1f} s  {x / 60:5.1f} min"  # noqa: E731
    platform = record["platform"]
    print(f"{args.record}: {s['steps']} env steps; {platform['cpu']}, {platform['cores']} cores")
    if s["resumed"]:
        print("  resumed: the updates' seconds span earlier invocations too; this split is not one run's")
        if s["train_all"] is not None:
            print(f"  training, all {s['invocations']} invocations {minutes(s['train_all'])}  (rl.train's clock)")
    print(f"  total              {minutes(s['total'])}")
    rate = s["steps"] / max(s["env"] + s["learner"], 1e-9)
    print(f"  training           {minutes(s['train'])}  ({rate:.1f} steps/s in updates)")
    print(f"    waiting on envs  {minutes(s['env'])}")
    print(f"    learner          {minutes(s['learner'])}")
    print(f"    start-up, saves  {minutes(s['train_other'])}")
    print(f"  evaluation         {minutes(s['eval'])}")
    for name, seconds in s["evaluations"].items():
        print(f"    {name:<16} {minutes(seconds)}")
    print(f"  suite bookkeeping  {minutes(s['total'] - s['train'] - s['eval'])}")


if __name__ == "__main__":
    main()

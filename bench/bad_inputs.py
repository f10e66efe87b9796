"""Bad inputs as a user meets them: each case's command, exit code, stderr line count and line.

    python bench/bad_inputs.py [--work DIR] [--only NAME]

Builds what the cases need in ``--work`` (two ObjPlace episodes at 40 px, a tiny trained run, a
dataset folder being written), then runs every case as a user would, ``python -m ...`` in a
subprocess, and prints a markdown table: what a user sees now. A user's mistake is one line on
stderr and exit 2 and leaves no folder behind that would block the corrected command; a bug is a
traceback and exit 1. ``tests/test_bad_inputs.py`` asserts the same for every case.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

ROOT = Path(__file__).resolve().parents[1]
RES = 40


@dataclass
class Case:
    name: str
    args: list[str]  # after `python`; {w} is the work folder
    says: str  # what the line must contain
    code: int = 2
    no_folder: str | None = None  # a folder the refused command must not leave behind
    lines: int = 1  # stderr lines (a bug: at least this many)


def cases() -> list[Case]:
    train = ["-m", "rl.train", "episodes={w}/eps/train.jsonl", "task=objplace", f"resolution={RES}", "vector=sync"]
    train += ["num_envs=2", "ppo.rollout=10", "total_steps=20", "progress=false"]
    bug = (
        "import sys, numpy as np, rl.ppo, rl.train; "
        "rl.train.advantages = lambda r, c: np.zeros((2, 3)) + np.zeros((4, 5)); "  # a shape bug, as injected
        "sys.argv = ['rl.train', *sys.argv[1:]]; rl.train.main()"
    )
    return [
        Case("torn checkpoint.pt, rerun", [*train, "out={w}/torn_ckpt"], "checkpoint.pt: truncated or corrupt"),
        Case(
            "random bytes as policy.pt",
            ["-m", "rl.eval", "run={w}/bytes_policy", "episodes={w}/eps/test.jsonl"],
            "policy.pt: truncated or corrupt",
        ),
        Case(
            "random bytes as nie.checkpoint",
            [*train, "+nie=pretrained", "nie.checkpoint={w}/bytes.pt", "out={w}/nie_bytes"],
            "bytes.pt: truncated or corrupt",
            no_folder="{w}/nie_bytes",
        ),
        Case(
            "episode of an unknown scene",
            [*train[:2], "episodes={w}/bad_scene/train.jsonl", *train[3:], "out={w}/bad_scene_run"],
            "unknown scene 'kitchen_99'",
            no_folder="{w}/bad_scene_run",
        ),
        Case(
            "episode of an unknown category",
            [*train[:2], "episodes={w}/bad_category/train.jsonl", *train[3:], "out={w}/bad_cat_run"],
            "unknown category 'Teapot'",
            no_folder="{w}/bad_cat_run",
        ),
        Case(
            "empty episodes file",
            [*train[:2], "episodes={w}/empty/train.jsonl", *train[3:], "out={w}/empty_run"],
            "holds no episodes",
            no_folder="{w}/empty_run",
        ),
        Case(
            "collect resolution=100000",
            ["-m", "collect", "scenes=kitchen_01", "resolution=100000", "out={w}/huge"],
            "resolution=100000 is too large",
            no_folder="{w}/huge",
        ),
        Case(
            "collect fov_deg=0",
            ["-m", "collect", "scenes=kitchen_01", "world.camera.fov_deg=0", "out={w}/fov0"],
            "fov_deg=0",
            no_folder="{w}/fov0",
        ),
        Case(
            "collect fov_deg=180",
            ["-m", "collect", "scenes=kitchen_01", "world.camera.fov_deg=180", "out={w}/fov180"],
            "fov_deg=180",
            no_folder="{w}/fov180",
        ),
        Case(
            "collect fov_deg=-30",
            ["-m", "collect", "scenes=kitchen_01", "world.camera.fov_deg=-30", "out={w}/fovneg"],
            "fov_deg=-30",
            no_folder="{w}/fovneg",
        ),
        Case(
            "rl.train resolution=100000",
            [*train[:4], "resolution=100000", *train[5:], "out={w}/res_run"],
            "resolution=100000; must be 40 to 1024",
            no_folder="{w}/res_run",
        ),
        Case(
            "rl.eval count=0",
            ["-m", "rl.eval", "run={w}/trained", "episodes={w}/eps/test.jsonl", "count=0"],
            "count=0; must be an integer >= 1",
        ),
        Case(
            "rl.train seed=-1",
            [*train, "seed=-1", "out={w}/seed_neg"],
            "seed=-1; must be an integer from 0",
            no_folder="{w}/seed_neg",
        ),
        Case(
            "rl.train seed=10^20",
            [*train, "seed=100000000000000000000", "out={w}/seed_big"],
            "seed=",
            no_folder="{w}/seed_big",
        ),
        Case(
            "rl.eval task= with a trained run",
            ["-m", "rl.eval", "run={w}/trained", "task=objplace"],
            "task= is for run=random only",
        ),
        Case(
            "a NaN in a record",
            ["-m", "report", "dir={w}/nan_suite", "out={w}/report"],
            "test.overall.fdt is not a finite number",
        ),
        Case(
            "a truncated record",
            ["-m", "report", "dir={w}/torn_suite", "out={w}/report"],
            "seed0.json: truncated or not JSON",
        ),
        Case(
            "data.validate on a dataset being collected",
            ["-m", "data.validate", "dataset={w}/collecting"],
            "being collected by pid",
            code=1,
        ),
        Case(
            "a bug (a shape error injected into GAE)",
            ["-c", bug, *train[2:], "out={w}/bug_run"],
            "operands could not be broadcast",
            code=1,
            lines=5,
        ),
    ]


def prepare(work: Path) -> None:
    """What the cases need: episodes, a trained run, damaged files, a dataset being collected."""
    from rl.episode_file import load_episodes, write
    from rl.tasks import GenerationConfig, generate_objplace
    from sim.config import WorldConfig
    from sim.world import World

    if not (work / "eps" / "train.jsonl").exists():
        cfg = WorldConfig()
        cfg.camera.resolution = RES
        with World(cfg) as world:
            episodes = [generate_objplace(world, "kitchen_03", 2000 + i, i, GenerationConfig()) for i in range(2)]
        episodes = [e for e in episodes if e]
        write(work / "eps", "train", episodes, {})
        write(work / "eps", "test", episodes, {"split": "test"})
    if not (work / "trained" / "policy.pt").exists():
        args = ["episodes=eps/train.jsonl", "task=objplace", f"resolution={RES}", "vector=sync", "num_envs=2"]
        args += ["ppo.rollout=10", "total_steps=20", "progress=false", "out=trained"]
        subprocess.run([sys.executable, "-m", "rl.train", *args], cwd=work, check=True, capture_output=True)
    episode = json.loads((work / "eps" / "train.jsonl").read_text().splitlines()[0])
    for name, change in (("bad_scene", {"scene": "kitchen_99"}), ("bad_category", None), ("empty", None)):
        folder = work / name
        folder.mkdir(exist_ok=True)
        bad = dict(episode, **(change or {}))
        if name == "bad_category":
            bad["objects"] = [["Teapot", *bad["objects"][0][1:]], *bad["objects"][1:]]
        (folder / "train.jsonl").write_text("" if name == "empty" else json.dumps(bad) + "\n")
        (folder / "train.json").write_text((work / "eps" / "train.json").read_text())
    (work / "torn_ckpt").mkdir(exist_ok=True)
    ckpt = (work / "trained" / "checkpoint.pt").read_bytes()
    (work / "torn_ckpt" / "checkpoint.pt").write_bytes(ckpt[: len(ckpt) // 3])
    (work / "bytes_policy").mkdir(exist_ok=True)
    (work / "bytes_policy" / "policy.pt").write_bytes(os.urandom(4096))
    (work / "bytes.pt").write_bytes(os.urandom(4096))
    record = {
        "method": "rgbd",
        "seed": 0,
        "code_version": "x",
        "curve": [],
        "episodes": [],
        "test": {"overall": {"fdt": float("nan")}},
    }
    for name, text in (("nan_suite", json.dumps(record)), ("torn_suite", json.dumps(record)[:40])):
        (work / name / "rgbd").mkdir(parents=True, exist_ok=True)
        (work / name / "rgbd" / "seed0.json").write_text(text)
    (work / "collecting" / "shards").mkdir(parents=True, exist_ok=True)
    assert load_episodes(work / "eps" / "train.jsonl")


def run_case(case: Case, work: Path) -> dict:
    args = [a.replace("{w}", str(work)) for a in case.args]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    holder = None
    if case.name.startswith("data.validate"):  # a collector at work: it holds its shard's lock
        lock = work / "collecting" / "shards" / ".shard-00000.lock"
        code = "import sys, time; from data.atomic import try_lock\nwith try_lock(sys.argv[1]):\n    time.sleep(60)"
        holder = subprocess.Popen([sys.executable, "-c", code, str(lock)], cwd=ROOT, env=env)
        for _ in range(100):
            if lock.exists() and lock.read_text().strip():
                break
            __import__("time").sleep(0.1)
    try:
        done = subprocess.run([sys.executable, *args], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    finally:
        if holder is not None:
            holder.kill()
            holder.wait()
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    out_lines = [line for line in done.stdout.splitlines() if line.strip()]
    shown = lines or out_lines or [""]
    text = shown[-1] if case.code == 1 and case.lines > 1 else shown[0]
    left = case.no_folder and Path(case.no_folder.replace("{w}", str(work))).exists()
    return {
        "name": case.name,
        "code": done.returncode,
        "lines": len(lines),
        "line": text,
        "left_folder": bool(left),
        "ok": done.returncode == case.code
        and case.says in (done.stderr + done.stdout)
        and not left
        and (len(lines) >= case.lines if case.code == 1 and case.lines > 1 else case.code != 2 or len(lines) == 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", default="runs/bad_inputs")
    parser.add_argument("--only", default=None, help="one case, by the start of its name")
    args = parser.parse_args()
    work = Path(args.work).resolve()
    work.mkdir(parents=True, exist_ok=True)
    prepare(work)
    print("| case | exit | stderr lines | what the user reads (first line; a bug's last) | as expected |")
    print("|---|---:|---:|---|---|")
    for case in cases():
        if args.only and not case.name.startswith(args.only):
            continue
        r = run_case(case, work)
        line = r["line"].replace(str(work), "W").replace("|", "\\|")
        print(f"| {r['name']} | {r['code']} | {r['lines']} | `{line[:220]}` | {'yes' if r['ok'] else 'NO'} |")


if __name__ == "__main__":
    main()

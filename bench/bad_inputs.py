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
ENV = dict(os.environ, PYTHONPATH=str(ROOT))  # commands run in the work folder use this checkout's code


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
    test = ["episodes={w}/eps/test.jsonl"]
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
            "task= is for run=random|planner only",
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
        # data lost or replaced: each refuses
        Case(
            "rl.eval run=random out=<a trained run>",
            ["-m", "rl.eval", "run=random", "task=objplace", f"resolution={RES}", "out={w}/trained", *test],
            "holds a trained run",
        ),
        Case(
            "rl.episodes count=0 out=<a folder of episodes>",
            ["-m", "rl.episodes", "task=objplace", "split=train", "count=0", "out={w}/eps"],
            "count=0; must be an integer >= 1",
        ),
        Case(
            "rl.episodes out=<episodes made otherwise>",
            ["-m", "rl.episodes", "task=objplace", "split=train", "count=5", "out={w}/eps", "progress=false"],
            "holds episodes that rl.episodes did not make",
        ),
        Case(
            "train_nie export=<an rl policy.pt>",
            ["-m", "train_nie", "data={w}/ds", "out={w}/nie_over_policy", "export={w}/trained/policy.pt"],
            "holds a pushnav-policy-1 file, not a NIE engine",
            no_folder="{w}/nie_over_policy",
        ),
        Case(
            "data.convert force=true with a corrupt MCAP shard",
            ["-m", "data.convert", "dataset={w}/corrupt_mcap", "force=true"],
            "data CRC mismatch",
        ),
        Case(
            "rl.eval max_episode_steps=0",
            ["-m", "rl.eval", "run={w}/trained", *test, "max_episode_steps=0"],
            "max_episode_steps=0; must be an integer >= 1",
        ),
        Case(
            "rl.eval count=1 over an eval of count=2",
            ["-m", "rl.eval", "run={w}/evaluated", *test, "count=1", "videos=0"],
            "holds another evaluation (count=2 there, 1 here)",
        ),
        # settings checked where they are declared
        *[
            Case(f"rl.train {s}", [*train, s, "out={w}/bad_ppo"], says, no_folder="{w}/bad_ppo")
            for s, says in (
                ("ppo.rollout=0", "ppo.rollout=0; must be an integer >= 1"),
                ("ppo.lr=-1", "ppo.lr=-1.0; must be >= 0"),
                ("ppo.epochs=0", "ppo.epochs=0; must be an integer >= 1"),
                ("ppo.gamma=2", "ppo.gamma=2.0; must be in (0, 1]"),
                ("ppo.num_minibatches=3", "ppo.num_minibatches=3 with num_envs=2"),
                ("total_steps=10", "total_steps=10 is less than one rollout"),
                ("world.physics.timestep_s=0", "world.physics.timestep_s=0.0; must be in (0, 0.1]"),
            )
        ],
        Case(
            "rl.train model.nie_config.hidden_dim=128 beside a 32-wide engine",
            [*train, "+nie=pretrained", "nie.checkpoint={w}/nie32.pt", "model.nie_config.hidden_dim=128"]
            + ["out={w}/nie128"],
            "model.nie_config.hidden_dim=128, but",
            no_folder="{w}/nie128",
        ),
        Case(
            "train_nie batch_size=0",
            ["-m", "train_nie", "data={w}/ds", "batch_size=0", "out={w}/nie_bs0"],
            "batch_size=0; must be an integer >= 1",
            no_folder="{w}/nie_bs0",
        ),
        Case(
            "train_nie max_epochs=0",
            ["-m", "train_nie", "data={w}/ds", "max_epochs=0", "out={w}/nie_ep0", "export="],
            "max_epochs=0; must be an integer >= 1",
            no_folder="{w}/nie_ep0",
        ),
        *[
            Case(f"collect {s}", ["-m", "collect", "scenes=kitchen_01", s, "out={w}/phys"], says, no_folder="{w}/phys")
            for s, says in (
                ("world.physics.timestep_s=0", "world.physics.timestep_s=0.0; must be in (0, 0.1]"),
                ("world.physics.solver_iterations=0", "world.physics.solver_iterations=0; must be an integer >= 1"),
            )
        ],
        # the machine's faults: one line naming the path and what to do
        *[
            Case(f"{name} out=<{what}>", [*args, f"out={{w}}/{where}/x"], says)
            for name, args in (
                ("rl.train", train),
                ("rl.episodes", ["-m", "rl.episodes", "task=objplace", "count=1"]),
                ("rl.eval", ["-m", "rl.eval", "run=random", "task=objplace", f"resolution={RES}", *test]),
                ("train_nie", ["-m", "train_nie", "data={w}/ds", "export="]),
            )
            for what, where, says in (("a file", "afile", "afile"), ("a symlink loop", "loop", "loop"))
        ],
        Case("report dir=<a symlink loop>", ["-m", "report", "dir={w}/loop"], "loop"),
        # results that say what they are
        Case(
            "rl.eval episodes=<the train file>",
            ["-m", "rl.eval", "run={w}/trained", "episodes={w}/eps/train.jsonl"],
            "holds train episodes, not test: say split=train",
        ),
        Case(
            "rl.train on the test split",
            [*train[:2], "episodes={w}/eps/test.jsonl", *train[3:], "out={w}/on_test"],
            "holds test episodes",
            no_folder="{w}/on_test",
        ),
        Case(
            "episode ids twice",
            [*train[:2], "episodes={w}/dup/train.jsonl", *train[3:], "out={w}/dup_run"],
            "again (first on line 1)",
            no_folder="{w}/dup_run",
        ),
        Case(
            "a target inside a wall",
            [*train[:2], "episodes={w}/walled/train.jsonl", *train[3:], "out={w}/walled_run"],
            "cannot be reached",
            no_folder="{w}/walled_run",
        ),
        Case("report of two suites in one row", ["-m", "report", "dir={w}/two_suites"], "differ in suite"),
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
        subprocess.run([sys.executable, "-m", "rl.train", *args], cwd=work, check=True, capture_output=True, env=ENV)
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
    prepare_more(work, episode)


def prepare_more(work: Path, episode: dict) -> None:
    """What the cases of data lost, machine faults and results need: a small dataset and a damaged copy,
    an evaluated run, a 32-wide engine, a file and a symlink loop where folders belong, bad episode files."""
    import shutil

    import torch

    from train_nie.module import NIEPretraining

    if not (work / "ds" / "manifest.json").exists():
        args = ["scenes='kitchen_02,kitchen_22,kitchen_27'", "episodes_per_scene=1", "steps_per_episode=4"]
        args += [f"resolution={RES}", "progress=false", "out=ds"]
        subprocess.run([sys.executable, "-m", "collect", *args], cwd=work, check=True, capture_output=True, env=ENV)
    if not (work / "corrupt_mcap").exists():
        shutil.copytree(work / "ds", work / "corrupt_mcap")
        mcap = sorted((work / "corrupt_mcap" / "mcap").glob("*.mcap"))[-1]
        data = bytearray(mcap.read_bytes())
        data[len(data) // 2 : len(data) // 2 + 64] = os.urandom(64)
        mcap.write_bytes(bytes(data))
    if not (work / "evaluated" / "eval_test.json").exists():
        shutil.copytree(work / "trained", work / "evaluated", dirs_exist_ok=True)
        args = ["run=evaluated", "episodes=eps/test.jsonl", "count=2", "videos=0"]
        subprocess.run([sys.executable, "-m", "rl.eval", *args], cwd=work, check=True, capture_output=True, env=ENV)
    torch.save(NIEPretraining(RES, {"hidden_dim": 32}).export(), work / "nie32.pt")
    (work / "afile").write_text("a file where a folder belongs\n")
    if not (work / "loop").is_symlink():
        (work / "loop").symlink_to("loop")
    for name, lines in (("dup", [episode, episode]), ("walled", [dict(episode, target=[-3.0, -3.0])])):
        (work / name).mkdir(exist_ok=True)
        (work / name / "train.jsonl").write_text("".join(json.dumps(e) + "\n" for e in lines))
        (work / name / "train.json").write_text((work / "eps" / "train.json").read_text())
    record = json.loads((work / "nan_suite" / "rgbd" / "seed0.json").read_text())
    record["test"]["overall"]["fdt"] = 0.5
    for seed, suite in ((0, "a"), (1, "b")):
        (work / "two_suites" / "rgbd").mkdir(parents=True, exist_ok=True)
        (work / "two_suites" / "rgbd" / f"seed{seed}.json").write_text(json.dumps(record | {"suite": suite}))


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

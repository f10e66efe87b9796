"""Nothing replaced, nothing silent: each cause of a wrong result or a lost file, tested where it is removed.

- every setting is checked where it is declared (a sweep over the schemas' bad values);
- outputs are protected by kind and settings, and a refused command leaves nothing behind;
- the machine's faults are one line (a full disk, a read-only file system: small tmpfs mounts where the
  test may make them, skipped where it may not), the code's own OSErrors keep their traceback;
- Ctrl-C and SIGTERM stop a command with one line;
- evaluation results say what they are; episode files and splits are checked;
- bench/rl.py skips its bf16 legs with a reason where the CPU has no bfloat16 instructions.
"""

from __future__ import annotations

import dataclasses
import errno
import importlib.util
import io
import json
import os
import signal
import subprocess
import sys
import time
from contextlib import redirect_stdout
from pathlib import Path

import pytest
import torch
from conftest import RL_RES, run_module
from omegaconf import OmegaConf

from cli import UsageError, compose, machine_fault, note_setting_paths

ROOT = Path(__file__).resolve().parents[1]


def eval_cfg(**values) -> dict:
    """rl.eval's config (the random policy on ObjPlace at the tests' size) with ``values``."""
    cfg = OmegaConf.to_container(compose("rl_eval", ["run=random", "task=objplace"]), resolve=True)
    return cfg | {"resolution": RL_RES, "videos": 0} | values


def train_cfg(episodes, out, *extra):
    args = [f"episodes={episodes}", f"out={out}", f"resolution={RL_RES}", "task=objplace", "vector=sync"]
    args += ["num_envs=2", "ppo.rollout=10", "total_steps=20", "progress=false", *extra]
    return OmegaConf.to_container(compose("rl_train", args), resolve=True)


# ---------------------------------------------------------------- every setting checked where declared


COMPOSED = {  # schemas that Hydra composes with config groups: their command's config, then the values
    "TrainConfig": "rl_train",
    "EvalConfig": "rl_eval",
    "EpisodesConfig": "episodes",
    "TrainNIEConfig": "train_nie",
    "TrainSegConfig": "train_seg",
    "DynamicsBenchmarkConfig": "dynamics_benchmark",
    "EvalNIEConfig": "eval_nie",
}


def _typed(schema_path: str, values: dict):
    module, _, name = schema_path.rpartition(".")
    schema = getattr(importlib.import_module(module), name)
    from cli.checks import typed

    node = OmegaConf.merge(compose(COMPOSED[name]), values) if name in COMPOSED else values
    return typed(schema, node, name)


BAD_SETTINGS = [
    ("rl.ppo.PPOConfig", {"rollout": 0}, "ppo.rollout=0; must be an integer >= 1"),
    ("rl.ppo.PPOConfig", {"epochs": 0}, "ppo.epochs=0; must be an integer >= 1"),
    ("rl.ppo.PPOConfig", {"num_minibatches": 0}, "ppo.num_minibatches=0; must be an integer >= 1"),
    ("rl.ppo.PPOConfig", {"lr": -1.0}, r"ppo.lr=-1.0; must be >= 0"),
    ("rl.ppo.PPOConfig", {"gamma": 2.0}, r"ppo.gamma=2.0; must be in \(0, 1\]"),
    ("rl.ppo.PPOConfig", {"gamma": 0.0}, r"ppo.gamma=0.0; must be in \(0, 1\]"),
    ("rl.ppo.PPOConfig", {"gae_lambda": 1.5}, r"ppo.gae_lambda=1.5; must be in \[0, 1\]"),
    ("rl.ppo.PPOConfig", {"clip": 0.0}, "ppo.clip=0.0; must be > 0"),
    ("rl.ppo.PPOConfig", {"max_grad_norm": -1.0}, "ppo.max_grad_norm=-1.0; must be > 0"),
    ("rl.ppo.PPOConfig", {"entropy_coef": -0.1}, "ppo.entropy_coef=-0.1; must be >= 0"),
    ("rl.ppo.PPOConfig", {"lr": float("nan")}, "ppo.lr=nan; must be >= 0"),
    ("sim.config.PhysicsConfig", {"timestep_s": 0.0}, r"world.physics.timestep_s=0.0; must be in \(0, 0.1\]"),
    ("sim.config.PhysicsConfig", {"solver_iterations": 0}, "world.physics.solver_iterations=0; must be an integer"),
    ("sim.config.PhysicsConfig", {"settle_max_s": 0.0}, "world.physics.settle_max_s=0.0; must be > 0"),
    ("sim.config.PhysicsConfig", {"settle_check_every": 0}, "world.physics.settle_check_every=0"),
    ("sim.config.PhysicsConfig", {"rest_linear_mps": -1.0}, "world.physics.rest_linear_mps=-1.0; must be >= 0"),
    ("sim.config.CameraConfig", {"fov_deg": 0.0}, r"world.camera.fov_deg=0.0; must be in \(0, 180\)"),
    ("sim.config.CameraConfig", {"height_m": 0.0}, "world.camera.height_m=0.0; must be > 0"),
    ("sim.config.ActionConfig", {"reach_m": 0.0}, "world.actions.reach_m=0.0; must be > 0"),
    ("sim.config.ActionConfig", {"push_duration_s": 0.0}, "world.actions.push_duration_s=0.0; must be > 0"),
    ("sim.config.ActionConfig", {"horizon_min_deg": 70.0}, "world.actions.horizon_min_deg=70.0 is above"),
    ("sim.config.AgentConfig", {"radius_m": 0.0}, "world.agent.radius_m=0.0; must be > 0"),
    ("rl.config.TrainConfig", {"num_envs": 0}, "num_envs=0; must be an integer >= 1"),
    ("rl.config.TrainConfig", {"total_steps": 10}, r"total_steps=10 is less than one rollout \(ppo.rollout=30"),
    ("rl.config.TrainConfig", {"num_envs": 2, "ppo": {"num_minibatches": 3}}, "ppo.num_minibatches=3 with num_envs=2"),
    ("rl.config.TrainConfig", {"vector": "threads"}, "vector='threads'; valid: sync, async"),
    ("rl.config.TrainConfig", {"checkpoint_every_s": 0.0}, "checkpoint_every_s=0.0; must be a number of seconds > 0"),
    ("rl.config.TrainConfig", {"diagnostics_every": -1}, "diagnostics_every=-1; must be an integer >= 0"),
    ("rl.config.TrainConfig", {"eval_at": [10**9]}, "eval_at=.*must be env steps in 1..total_steps"),
    ("rl.config.TrainConfig", {"amp": "fp8"}, "amp='fp8'; valid: none, bf16"),
    ("rl.config.EvalConfig", {"count": 0}, "count=0; must be an integer >= 1"),
    ("rl.config.EvalConfig", {"max_episode_steps": 0}, "max_episode_steps=0; must be an integer >= 1"),
    ("rl.config.EvalConfig", {"split": "dev"}, "split='dev'; valid: train, val, test"),
    ("rl.config.EvalConfig", {"videos": -1}, "videos=-1; must be an integer >= 0"),
    ("rl.config.EvalConfig", {"rung": 0}, "rung=0; must be an integer >= 1, or null"),
    ("rl.config.EpisodesConfig", {"count": 0}, "count=0; must be an integer >= 1, or null"),
    ("rl.config.EpisodesConfig", {"workers": 0}, "workers=0; must be an integer >= 1"),
    ("rl.config.EpisodesConfig", {"seed": -1}, "seed=-1; must be an integer from 0"),
    ("train_nie.config.TrainNIEConfig", {"batch_size": 0}, "batch_size=0; must be an integer >= 1"),
    ("train_nie.config.TrainNIEConfig", {"max_epochs": 0}, "max_epochs=0; must be an integer >= 1"),
    ("train_nie.config.TrainNIEConfig", {"lr": -0.1}, "lr=-0.1; must be >= 0"),
    ("train_nie.config.TrainNIEConfig", {"num_workers": -1}, "num_workers=-1; must be an integer >= 0"),
    ("train_nie.config.TrainNIEConfig", {"max_objects": 0}, "max_objects=0; must be an integer >= 1"),
    ("train_seg.config.TrainSegConfig", {"batch_size": 0}, "batch_size=0; must be an integer >= 1"),
    ("train_seg.config.TrainSegConfig", {"shuffle_window": 0}, "shuffle_window=0; must be an integer >= 1"),
    ("train_seg.config.TrainSegConfig", {"dice_weight": -1.0}, "dice_weight=-1.0; must be >= 0"),
    ("train_nie.config.DynamicsBenchmarkConfig", {"rollout_steps": 0}, "rollout_steps=0; must be an integer >= 1"),
    ("train_nie.config.DynamicsBenchmarkConfig", {"only": ["kinet"]}, "only=.*not on the leaderboard"),
    ("train_nie.config.EvalNIEConfig", {"splits": ["dev"]}, "splits=.*give one or more of train, val, test"),
    ("train_nie.config.EvalNIEConfig", {"rollout_steps": -1}, "rollout_steps=-1; must be an integer >= 0"),
]


@pytest.mark.parametrize(
    "schema, values, says", BAD_SETTINGS, ids=[f"{s.rpartition('.')[2]}-{v}" for s, v, _ in BAD_SETTINGS]
)
def test_a_bad_value_is_refused_by_the_dataclass_that_declares_it(schema, values, says):
    with pytest.raises(UsageError, match=says):
        _typed(schema, values)


def test_the_defaults_pass_their_own_checks():
    for schema in sorted({s for s, _, _ in BAD_SETTINGS}):
        _typed(schema, {})


@pytest.mark.parametrize(
    "setting, says",
    [
        ("world.physics.timestep_s=0", r"world.physics.timestep_s=0.0; must be in \(0, 0.1\]"),
        ("world.physics.solver_iterations=0", "world.physics.solver_iterations=0; must be an integer >= 1"),
    ],
)
def test_collect_refuses_bad_physics_before_it_writes_a_plan(tmp_path, setting, says):
    """The corrected command then finds no plan.json of the bad one; Hydra's output folder goes too."""
    out, hydra = tmp_path / "ds", tmp_path / "hydra_out"
    done = run_module("collect", "scenes=kitchen_01", setting, f"out={out}", f"hydra.run.dir={hydra}")
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and says.split(";")[0] in done.stderr
    assert not out.exists() and not hydra.exists()


# ---------------------------------------------------------------- outputs protected by kind and settings


def test_rl_eval_of_the_random_policy_refuses_a_trained_runs_folder(tmp_path, episodes_file):
    from rl.eval import run_eval

    run = tmp_path / "trained"
    run.mkdir()
    (run / "policy.pt").write_bytes(b"")  # only its presence matters: nothing is read
    cfg = eval_cfg(out=str(run), episodes=str(episodes_file).replace("train", "test"), count=1)
    with pytest.raises(UsageError, match=r"holds a trained run .*give another out=, or force=true"):
        run_eval(cfg)
    assert sorted(p.name for p in run.iterdir()) == ["policy.pt"]


def test_an_eval_file_is_replaced_only_by_the_same_evaluation(tmp_path, episodes_file):
    """Its count, seed and step limit are its own: another is refused unless force=true."""
    from rl.eval import run_eval

    test = str(Path(episodes_file).with_name("test.jsonl"))
    base = eval_cfg(out=str(tmp_path / "r"), episodes=test, count=1, max_episode_steps=5)
    result, path = run_eval(base)
    held = json.loads(path.read_text())
    assert {k: held[k] for k in ("count", "max_episode_steps", "greedy", "seed", "split", "policy", "kind")} == {
        "count": 1,
        "max_episode_steps": 5,
        "greedy": False,
        "seed": 0,
        "split": "test",
        "policy": "random",
        "kind": "random",
    }
    import hashlib

    assert held["episodes_sha256"] == hashlib.sha256(Path(test).read_bytes()).hexdigest()
    run_eval(base)  # the same evaluation again: replaced
    for change, says in (({"count": 2}, "count=1 there, 2 here"), ({"seed": 3}, "seed=0 there, 3 here")):
        with pytest.raises(UsageError, match=rf"holds another evaluation \({says}"):
            run_eval(base | change)
    assert json.loads(path.read_text())["count"] == 1  # kept
    run_eval(base | {"max_episode_steps": 6, "force": True})
    assert json.loads(path.read_text())["max_episode_steps"] == 6


def test_rl_eval_checks_the_split_against_the_episode_files_own(tmp_path, episodes_file):
    from rl.eval import run_eval

    cfg = eval_cfg(out=str(tmp_path / "r"), episodes=str(episodes_file), count=1)
    with pytest.raises(UsageError, match=r"holds train episodes, not test: say split=train"):
        run_eval(cfg)
    assert not (tmp_path / "r").exists()
    _, path = run_eval(cfg | {"split": "train", "max_episode_steps": 3})
    assert path.name == "eval_train.json"


def test_rl_episodes_refuses_to_replace_a_file_of_other_settings(tmp_path):
    from rl.episodes import check_replaceable

    settings = {"task": "obsnav", "split": "train", "scenes": "bedrooms", "seed": 0, "count": 4, "generation": {}}
    check_replaceable(tmp_path, "train", settings, force=False)  # nothing there yet
    (tmp_path / "train.json").write_text(json.dumps({"version": 1} | settings))
    check_replaceable(tmp_path, "train", settings, force=False)  # the same file again
    with pytest.raises(UsageError, match=r"other settings \(count=4 there, 9 here\)"):
        check_replaceable(tmp_path, "train", settings | {"count": 9}, force=False)
    check_replaceable(tmp_path, "train", settings | {"count": 9}, force=True)
    (tmp_path / "train.json").write_text(json.dumps({"version": 1, "count": 4}))
    with pytest.raises(UsageError, match="holds episodes that rl.episodes did not make"):
        check_replaceable(tmp_path, "train", settings, force=False)


def test_an_export_is_refused_over_a_file_of_another_kind_or_run(tmp_path):
    from training.run_folder import check_export

    path = tmp_path / "policy.pt"
    torch.save({"format": "pushnav-policy-1"}, path)
    with pytest.raises(UsageError, match=r"holds a pushnav-policy-1 file, not a NIE engine \(pushnav-nie-1\)"):
        check_export(path, "pushnav-nie-1", "NIE engine", {}, force=False)
    check_export(path, "pushnav-nie-1", "NIE engine", {}, force=True)
    torch.save({"format": "pushnav-nie-1", "dataset_fingerprint": "a"}, path)
    with pytest.raises(UsageError, match="another run .dataset_fingerprint='a' there, 'b' here"):
        check_export(path, "pushnav-nie-1", "NIE engine", {"dataset_fingerprint": "b"}, force=False)
    check_export(path, "pushnav-nie-1", "NIE engine", {"dataset_fingerprint": "a"}, force=False)  # its own
    path.write_bytes(os.urandom(100))
    with pytest.raises(UsageError, match="no torch file of this project"):
        check_export(path, "pushnav-nie-1", "NIE engine", {}, force=False)


def test_data_convert_is_all_or_nothing(tmp_path):
    """A corrupt MCAP shard stops it before any Parquet shard is replaced: the dataset still validates."""
    from collect.config import collect_config
    from collect.run import collect
    from data.convert import convert
    from data.validate import validate_dataset

    args = ["scenes='kitchen_02,kitchen_03'", "episodes_per_scene=1", "steps_per_episode=3", "episodes_per_shard=1"]
    out = collect(collect_config([*args, "resolution=32", "format=both", "progress=false", f"out={tmp_path / 'd'}"]))
    before = {p.name: p.read_bytes() for p in (out / "parquet").iterdir()}
    mcap = sorted((out / "mcap").glob("*.mcap"))[-1]
    data = bytearray(mcap.read_bytes())
    data[len(data) // 2 : len(data) // 2 + 64] = os.urandom(64)
    mcap.write_bytes(bytes(data))
    with pytest.raises(UsageError, match=mcap.name):
        convert(out, force=True)
    assert {p.name: p.read_bytes() for p in (out / "parquet").iterdir()} == before  # no shard rewritten, no temporary
    problems, _ = validate_dataset(out)
    assert [p for p in problems if "parquet" in p] == []


# ---------------------------------------------------------------- the machine's faults, in one line


def test_an_oserror_on_a_settings_path_is_one_line_and_one_on_the_codes_own_is_a_bug(tmp_path):
    note_setting_paths([{"out": str(tmp_path / "given")}])
    line = machine_fault(NotADirectoryError(errno.ENOTDIR, "Not a directory", str(tmp_path / "given" / "x")))
    assert line.startswith(f"{tmp_path / 'given' / 'x'}: Not a directory (ENOTDIR); a file stands where a folder")
    own = FileNotFoundError(errno.ENOENT, "No such file or directory", str(ROOT / "conf" / "missing.yaml"))
    assert machine_fault(own) is None  # the code's own file: a bug, with its traceback
    full = OSError(errno.ENOSPC, "No space left on device")
    assert "the disk is full" in machine_fault(full) and "free some space" in machine_fault(full)


def _mount_tmpfs(where: Path, options: str) -> None:
    where.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(where)], capture_output=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({done.stderr.decode().strip() or 'not permitted'})")


@pytest.fixture
def small_disk(tmp_path):
    where = tmp_path / "small"
    _mount_tmpfs(where, "size=512k")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], capture_output=True)


@pytest.fixture
def read_only(tmp_path):
    where = tmp_path / "ro"
    _mount_tmpfs(where, "ro,size=64k")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], capture_output=True)


def test_a_full_disk_is_one_line(small_disk, episodes_file):
    filler = small_disk / "filler"
    with open(filler, "wb") as f, pytest.raises(OSError):
        while True:
            f.write(b"\0" * 65536)
            f.flush()
    test = Path(episodes_file).with_name("test.jsonl")
    args = ["run=random", "task=objplace", f"resolution={RL_RES}", f"episodes={test}", "count=1", "videos=0"]
    done = run_module("rl.eval", *args, f"out={small_disk / 'r'}", f"hydra.run.dir={small_disk.parent / 'h'}")
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and "No space left on device (the disk is full)" in done.stderr


def test_a_read_only_file_system_is_one_line(read_only, episodes_file):
    done = run_module("rl.train", *_train_args(episodes_file, read_only / "run"))
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and "Read-only file system" in done.stderr and str(read_only) in done.stderr


def _train_args(episodes_file, out, *extra) -> list[str]:
    args = [f"episodes={episodes_file}", f"out={out}", f"resolution={RL_RES}", "task=objplace", "vector=sync"]
    return [*args, "num_envs=2", "ppo.rollout=10", "total_steps=20", "progress=false", *extra]


@pytest.mark.parametrize("where", ["a file", "a symlink loop"])
def test_a_file_or_a_loop_where_a_folder_belongs_is_one_line(tmp_path, episodes_file, where):
    if where == "a file":
        (tmp_path / "x").write_text("")
    else:
        (tmp_path / "x").symlink_to("x")
    for module, args in (
        ("rl.train", _train_args(episodes_file, tmp_path / "x" / "run")),
        ("report", [f"dir={tmp_path / 'x'}"]),
    ):
        done = run_module(module, *args)
        assert done.returncode == 2 and done.stderr.count("\n") == 1, (module, done.stderr)
        assert str(tmp_path / "x") in done.stderr, (module, done.stderr)


# ---------------------------------------------------------------- Ctrl-C and SIGTERM


def _as_from_a_terminal() -> None:
    """SIGINT at its default, as in a command typed at a terminal. A test run started as a shell's
    background job (``nohup make test &``) inherits SIGINT ignored, its commands too, and Python then
    never raises KeyboardInterrupt: the child ran on through the Ctrl-C (the flaky stop test)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _stop_after(args: list[str], signum: int, ready) -> subprocess.CompletedProcess:
    """Run ``python -m args``, stop it with ``signum`` once ``ready()`` holds, and wait for it."""
    process = subprocess.Popen(
        [sys.executable, "-m", *args], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,  # its own group, as a terminal's Ctrl-C reaches every process of the command
        preexec_fn=_as_from_a_terminal,
    )  # fmt: skip
    deadline = time.monotonic() + 300
    while not ready() and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.5)  # (a loaded machine may take a while to make its first checkpoint)
    if process.poll() is None and not ready():  # say where it is stuck (the stop is not what failed)
        where = _stacks_of_group(process.pid)
        os.killpg(process.pid, signal.SIGKILL)
        out, err = process.communicate()
        pytest.fail(f"not ready after 300 s; stderr:\n{err[-2000:]}\n{where}")
    os.killpg(process.pid, signum)
    try:
        out, err = process.communicate(timeout=120)
    except subprocess.TimeoutExpired:  # say where it hangs: every process of its group, and its stacks
        where = _stacks_of_group(process.pid)
        os.killpg(process.pid, signal.SIGKILL)
        out, err = process.communicate()
        pytest.fail(f"no exit 120 s after {signal.Signals(signum).name}; stderr:\n{err[-2000:]}\n{where}")
    return subprocess.CompletedProcess(args, process.returncode, out, err)


def _stacks_of_group(pgid: int) -> str:
    ps = subprocess.run(["ps", "-o", "pid,stat,etime,args", "-g", str(pgid)], capture_output=True, text=True).stdout
    spy = Path(sys.executable).with_name("py-spy")
    stacks = ""
    if spy.exists():
        for pid in [line.split()[0] for line in ps.splitlines()[1:]]:
            dump = subprocess.run([str(spy), "dump", "--pid", pid], capture_output=True, text=True, timeout=60)
            status = Path(f"/proc/{pid}/status")  # (its signals: one ignored or blocked never arrives)
            signals = [x for x in status.read_text().splitlines() if x.startswith("Sig")] if status.exists() else []
            stacks += f"--- {pid}: {' '.join(signals)}\n{dump.stdout}{dump.stderr}"
    return f"{ps}{stacks}"


@pytest.mark.parametrize(
    "signum, vector, says, code",
    [
        (signal.SIGINT, "sync", "stopped (Ctrl-C); rerun the same command to go on", 130),
        pytest.param(
            signal.SIGINT, "async", "stopped (Ctrl-C); rerun the same command to go on", 130, marks=pytest.mark.slow
        ),
        (signal.SIGTERM, "sync", "stopped (SIGTERM); rerun the same command to go on", 143),
    ],
)
def test_a_stopped_training_says_so_in_one_line_and_resumes(tmp_path, episodes_file, signum, vector, says, code):
    out = tmp_path / "run"
    args = ["rl.train", *_train_args(episodes_file, out, f"vector={vector}", "total_steps=200000")]
    args += ["checkpoint_every_s=1", f"hydra.run.dir={tmp_path / 'h'}"]
    done = _stop_after(args, signum, lambda: (out / "checkpoint.pt").exists())
    assert (done.returncode, done.stderr) == (code, says + "\n")
    assert (out / "checkpoint.pt").exists()  # what it trained is kept: the rerun goes on from there


# ---------------------------------------------------------------- evaluation results and episode files


def test_episode_files_with_duplicate_ids_or_unreachable_targets_are_refused_at_load(tmp_path, episodes_file):
    from rl.episode_file import load_episodes

    first = json.loads(Path(episodes_file).read_text().splitlines()[0])
    meta = Path(episodes_file).with_suffix(".json").read_text()
    for name, lines, says in (
        ("dup", [first, first], r"train.jsonl:2: episode id .* again \(first on line 1\)"),
        ("wall", [first | {"target": [-2.0, -2.0]}], r"train.jsonl:1: .* cannot be reached from the object"),
    ):
        (tmp_path / name).mkdir()
        (tmp_path / name / "train.jsonl").write_text("".join(json.dumps(e) + "\n" for e in lines))
        (tmp_path / name / "train.json").write_text(meta)
        with pytest.raises(UsageError, match=says):
            load_episodes(tmp_path / name / "train.jsonl")


def test_training_on_the_test_split_needs_a_setting(tmp_path, episodes_file, capsys):
    from rl.train import setup

    test = Path(episodes_file).with_name("test.jsonl")
    with pytest.raises(UsageError, match="holds test episodes: .*train_on_test=true if meant"):
        setup(train_cfg(test, tmp_path / "run"))
    setup(train_cfg(test, tmp_path / "run", "train_on_test=true"))
    assert "training on the test episodes" in capsys.readouterr().out
    assert not (tmp_path / "run").exists()


def test_a_run_still_training_is_tested_as_its_checkpoint_and_named_so(tmp_path, episodes_file):
    """Its result never lies beside the final policy's name; policy.pt's result says the update it holds."""
    from rl.eval import run_eval
    from rl.train import train

    run = train(train_cfg(episodes_file, tmp_path / "run", "total_steps=40"))
    test = str(Path(episodes_file).with_name("test.jsonl"))
    cfg = eval_cfg(run=str(run), episodes=test, count=1, max_episode_steps=5)  # (task, resolution: the run's own)
    result, path = run_eval(cfg)
    assert path.name == "eval_test.json" and (result["policy"], result["update"], result["global_step"]) == (
        "policy.pt",
        2,
        40,
    )
    (run / "policy.pt").unlink()  # as while it trains: checkpoint.pt is what there is
    result, path = run_eval(cfg)
    assert path.name == "eval_test_update2.json" and result["policy"] == "checkpoint.pt"


def test_a_loaded_engine_refuses_an_architecture_setting_it_would_drop(tmp_path, episodes_file):
    from rl.train import setup
    from train_nie.module import NIEPretraining

    torch.save(NIEPretraining(RL_RES, {"hidden_dim": 32}).export(), tmp_path / "nie32.pt")
    nie = ["+nie=pretrained", f"nie.checkpoint={tmp_path / 'nie32.pt'}"]
    with pytest.raises(
        UsageError, match=r"model.nie_config.hidden_dim=128, but .*nie32.pt holds an engine with hidden"
    ):
        setup(train_cfg(episodes_file, tmp_path / "run", *nie, "model.nie_config.hidden_dim=128"))
    setup(train_cfg(episodes_file, tmp_path / "run", *nie))  # its own shape: as before
    setup(train_cfg(episodes_file, tmp_path / "run", *nie, "model.nie_config.hidden_dim=32"))  # the same: fine


# ---------------------------------------------------------------- bench/rl.py on any CPU


def test_bench_rl_skips_its_bf16_legs_with_a_reason_where_the_cpu_has_none(monkeypatch):
    spec = importlib.util.spec_from_file_location("bench_rl", ROOT / "bench" / "rl.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    monkeypatch.setattr(bench, "native_bf16", lambda: False)
    monkeypatch.setattr(
        bench, "learner_ms", lambda model, n, amp: pytest.fail("bf16 measured") if amp != "none" else 1.0
    )
    text = io.StringIO()
    with redirect_stdout(text):
        bench.learner_report(2)
    assert text.getvalue().count("amp=bf16 skipped: this CPU has no bfloat16 instructions") == 2
    monkeypatch.setattr(bench, "native_bf16", lambda: True)
    assert bench.bf16_skip_reason() is None


def test_records_of_dataclasses_are_plain_dicts():
    """A typed config's dict is what the manifest and run folders held before (their fingerprints stay)."""
    from collect.config import collect_config
    from collect.plan import fingerprint

    cfg = collect_config(["scenes=bedrooms", "out=datasets/bedrooms_64", "workers=2", "progress=false"])
    plain = OmegaConf.to_container(compose("collect", ["scenes=bedrooms", "out=datasets/bedrooms_64"]), resolve=True)
    assert fingerprint(dataclasses.asdict(cfg)) == fingerprint(plain) == "9fa56323a7fff412"  # results/'s dataset's

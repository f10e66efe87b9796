"""rl.suite's launchers: cells as submitit jobs (local executor, Slurm), requeued at their time limit and
resumed exactly, killed and resubmitted, run once however many jobs ask; rl.train stopped by SIGUSR2;
rl.suite stopped by SIGTERM; torn records; the sbatch scripts submitit writes, with a fake sbatch."""

import json
import os
import pickle
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from conftest import ROOT, run_module
from omegaconf import OmegaConf

from cli import UsageError, compose
from data.atomic import held_by
from rl.suite import CellJob, as_suite_config, cell_commands, record_fault, record_path, run_folder, run_suite

# 20 updates of 20 steps (2 envs x 10) at 40 px: long enough to span several of the tests' short time
# limits; a checkpoint every 2 updates (and on every stop)
TRAIN = ["resolution=40", "vector=sync", "num_envs=2", "ppo.rollout=10", "ppo.epochs=1", "total_steps=400"]
TRAIN += ["max_episode_steps=15", "torch_threads=1", "progress=false", "checkpoint_every=2"]
# what may differ between two records of one run: the clocks, and where and how often it ran
VOLATILE = ("seconds", "phases_s", "train_s", "invocations", "launcher", "job_id", "job_starts")


def split_file_of_test(train_file) -> str:
    return str(train_file).replace("train.jsonl", "test.jsonl")


def suite_cfg(tmp_path, episodes_file, *overrides, seeds=(0,), total_steps=None) -> dict:
    cfg = OmegaConf.to_container(
        compose("rl_suite", [f"runs={tmp_path / 'runs'}", f"results={tmp_path / 'res'}", *overrides])
    )
    train = [f"episodes={episodes_file}", *TRAIN]
    if total_steps:
        train[train.index("total_steps=400")] = f"total_steps={total_steps}"
    cfg["suite"] = {
        "name": "tiny",
        "task": "objplace",
        "seeds": list(seeds),
        "methods": {"rgbd": []},
        "train": train,
        # the test split's file beside it (the same episodes): rl.eval checks the split
        "eval": [
            f"episodes={split_file_of_test(episodes_file)}",
            "count=2",
            "max_episode_steps=15",
            "videos=0",
            "torch_threads=1",
        ],
    }
    return cfg


def comparable(record: dict) -> dict:
    """A record without its clocks and launcher fields: what two launchers of one run must agree on."""
    out = {k: v for k, v in record.items() if k not in VOLATILE}
    out["config"] = {k: v for k, v in record["config"].items() if k != "out"}  # each its own run folder
    out["rungs"] = [{k: v for k, v in r.items() if k != "train_s"} for r in record.get("rungs", [])]
    out["platform"] = {k: v for k, v in record["platform"].items() if k != "torch_threads"}
    return out


def policy_tensors(cfg: dict) -> dict:
    typed = as_suite_config(cfg)
    return torch.load(run_folder(typed, "rgbd", 0) / "policy.pt", weights_only=False)["policy"]


def assert_same_policy(cfg: dict, reference: dict) -> None:
    mine, theirs = policy_tensors(cfg), policy_tensors(reference)
    assert mine.keys() == theirs.keys()
    for name, tensor in theirs.items():
        assert torch.equal(mine[name], tensor), name


def the_record(cfg: dict) -> dict:
    return json.loads(record_path(as_suite_config(cfg), "rgbd", 0).read_text())


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory, episodes_file):
    """The run as the threads launcher makes it, never stopped."""
    cfg = suite_cfg(tmp_path_factory.mktemp("threads"), episodes_file)
    run_suite(cfg)
    return cfg


@pytest.fixture(scope="module")
def uninterrupted_short(tmp_path_factory, episodes_file):
    """The same, 3 updates long."""
    cfg = suite_cfg(tmp_path_factory.mktemp("threads"), episodes_file, total_steps=60)
    run_suite(cfg)
    return cfg


def checkpointed_update(folder: Path) -> int:
    try:
        return torch.load(folder / "checkpoint.pt", weights_only=False)["training"]["update"]
    except Exception:  # not there yet, or being renamed into place
        return 0


# ------------------------------------------------------------------------------ rl.train's stop ----


@pytest.mark.slow  # (the local requeue test stops rl.train the same way)
def test_sigusr2_makes_rl_train_checkpoint_exit_75_and_a_rerun_ends_as_the_uninterrupted_run(
    tmp_path, episodes_file, uninterrupted
):
    typed = as_suite_config(uninterrupted)
    [train] = [c for c in cell_commands(typed, "rgbd", 0) if c[0] == "rl.train"]
    out = tmp_path / "run"
    command = [sys.executable, "-m", *[a for a in train if not a.startswith("out=")], f"out={out}"]
    child = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while checkpointed_update(out) < 1 and child.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    child.send_signal(signal.SIGUSR2)
    stdout, stderr = child.communicate(timeout=120)
    assert child.returncode == 75, stderr[-2000:]
    said = stdout.strip().splitlines()[-1]
    assert said.startswith("stopped at update ") and said.endswith(
        "/20 (SIGUSR2): checkpoint saved; rerun the same command to go on"
    )
    stopped_at = checkpointed_update(out)
    assert 1 <= stopped_at < 20 and not stderr.strip()
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and f"resumed {out} at update {stopped_at}/20" in done.stdout
    mine = torch.load(out / "policy.pt", weights_only=False)["policy"]
    for name, tensor in policy_tensors(uninterrupted).items():
        assert torch.equal(mine[name], tensor), name


# --------------------------------------------------------------------------- the local executor ----


def test_a_local_job_past_its_time_limit_is_requeued_and_ends_as_the_uninterrupted_run(
    tmp_path, episodes_file, uninterrupted_short
):
    """A time limit of 30 s, SIGUSR2 28 s before it: every start gets the signal while it imports,
    does one command's worth (an update, then checkpoints and exits; or the evaluation) and is
    requeued: 3 updates and an evaluation in 4 starts. The policy and the record are the threads
    launcher's, but for the clocks and where it ran."""
    cfg = suite_cfg(
        tmp_path,
        episodes_file,
        "launcher=local",
        "launcher.time_min=0.5",
        "launcher.signal_delay_s=28",
        "launcher.max_requeues=10",
        total_steps=60,
    )
    [path] = run_suite(cfg)
    record = json.loads(path.read_text())
    log = (run_folder(as_suite_config(cfg), "rgbd", 0) / "suite.log").read_text()
    assert log.count("(SIGUSR2): checkpoint saved") == 2  # at updates 1 and 2; the 3rd is the last
    assert [line.split(" (")[0] for line in log.splitlines() if line.startswith("stopped at")] == [
        "stopped at update 1/3",
        "stopped at update 2/3",
    ]
    # 4 starts; one more where a loaded machine makes a command outlast the 21 s a start gives it
    assert record["launcher"] == "local" and record["job_starts"] >= 4 and record["job_id"].isdigit()
    assert record["invocations"] == 3  # rl.train's own count of the invocations that trained
    assert set(record["phases_s"]) == {"train", "eval"}
    assert_same_policy(cfg, uninterrupted_short)
    assert comparable(record) == comparable(the_record(uninterrupted_short))
    threads = the_record(uninterrupted_short)
    assert threads["launcher"] == "threads" and threads["job_id"] is None


@pytest.mark.slow
def test_a_local_job_killed_by_sigkill_and_resubmitted_ends_as_the_uninterrupted_run(
    tmp_path, episodes_file, uninterrupted
):
    from rl.launcher import local_executor

    cfg = suite_cfg(tmp_path, episodes_file, "launcher=local")
    typed = as_suite_config(cfg)
    folder = run_folder(typed, "rgbd", 0)
    executor = local_executor(typed.launcher, tmp_path / "submitit")
    job = executor.submit(CellJob(typed, "rgbd", 0, "local"))
    deadline = time.monotonic() + 120
    while checkpointed_update(folder) < 2 and not job.done() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not job.done(), job.paths.stderr.read_text()[-2000:]
    os.killpg(int(job.job_id), signal.SIGKILL)  # the controller's session: it, the cell's job and its training
    job._process.wait()
    deadline = time.monotonic() + 10
    while held_by(folder / ".lock") is not None and time.monotonic() < deadline:  # the training went with it
        time.sleep(0.05)
    assert held_by(folder / ".lock") is None and held_by(folder / ".cell.lock") is None
    [path] = run_suite(cfg)  # submitted again: it resumes
    assert "resumed" in (folder / "suite.log").read_text()
    assert_same_policy(cfg, uninterrupted)
    assert comparable(json.loads(path.read_text())) == comparable(the_record(uninterrupted))


def test_two_jobs_for_one_cell_one_runs_it_and_the_other_says_who_does(tmp_path, episodes_file, capsys):
    from rl.launcher import local_executor

    cfg = suite_cfg(tmp_path, episodes_file, "launcher=local")
    typed = as_suite_config(cfg)
    executor = local_executor(typed.launcher, tmp_path / "submitit")
    first = executor.submit(CellJob(typed, "rgbd", 0, "local"))
    deadline = time.monotonic() + 120
    while held_by(run_folder(typed, "rgbd", 0) / ".cell.lock") is None and time.monotonic() < deadline:
        time.sleep(0.05)
    second = executor.submit(CellJob(typed, "rgbd", 0, "local"))
    said = second.result()
    assert said["status"] == "in use" and not first.done()
    assert f"local job {first.job_id}" in said["detail"] and said["detail"].startswith("pid ")
    assert first.result()["status"] == "recorded" and the_record(cfg)["job_id"] == first.job_id
    capsys.readouterr()
    run_suite(cfg)  # done: nothing to run
    assert "1 recorded, 0 to run" in capsys.readouterr().out


# -------------------------------------------------------------------------------------- stopping ----


def test_sigterm_to_rl_suite_stops_its_training_at_a_checkpoint_waits_and_a_rerun_goes_on(tmp_path, episodes_file):
    """(That a run stopped by SIGUSR2 at a checkpoint resumes exactly: the requeue test above.)"""
    cfg = suite_cfg(tmp_path, episodes_file)
    folder = run_folder(as_suite_config(cfg), "rgbd", 0)
    script = (
        "import json, sys; import rl.config; from rl.suite import _suite_job, as_suite_config; "
        f"_suite_job(as_suite_config(json.loads({json.dumps(json.dumps(cfg))})))"
    )
    suite = subprocess.Popen([sys.executable, "-c", script], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while checkpointed_update(folder) < 2 and suite.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    training = held_by(folder / ".lock")
    assert training, suite.stderr.read().decode()[-2000:]
    suite.send_signal(signal.SIGTERM)
    _, stderr = suite.communicate(timeout=120)
    assert suite.returncode == 128 + signal.SIGTERM
    assert stderr.decode().strip().splitlines()[-1] == "stopped; rerun the same command to go on"
    assert held_by(folder / ".lock") is None and not Path(f"/proc/{training}").exists()  # no orphan left
    log = (folder / "suite.log").read_text()
    assert "(SIGUSR2): checkpoint saved" in log  # stopped at a checkpoint
    stopped_at = checkpointed_update(folder)
    [path] = run_suite(cfg)
    assert f"resumed {folder} at update {stopped_at}/20" in (folder / "suite.log").read_text()
    assert json.loads(path.read_text())["invocations"] == 2


# --------------------------------------------------------------------------------- torn records ----


@pytest.mark.parametrize(
    "text, says",
    [
        ('{"method": "random", "episodes": [', "torn or not strict JSON"),
        ('{"method": "random", "seed": NaN, "episodes": []}', "torn or not strict JSON (NaN is no number"),
        ('{"method": "random", "episodes": [], "x": 1e999}', "x is not a finite number"),
        ("[1, 2]", "not a suite record"),
        ('{"method": "random", "episodes": []}', None),
    ],
)
def test_a_torn_or_non_finite_record_is_not_done(tmp_path, text, says):
    (tmp_path / "seed0.json").write_text(text)
    fault = record_fault(tmp_path / "seed0.json")
    assert fault is None if says is None else says in fault


def test_a_torn_record_is_said_in_one_line_and_made_again(tmp_path, episodes_file, capsys):
    cfg = suite_cfg(tmp_path, episodes_file, "only=random/0")
    cfg["suite"]["random_baseline"] = True
    path = record_path(as_suite_config(cfg), "random", 0)
    path.parent.mkdir(parents=True)
    path.write_text('{"method": "random", "seed": NaN, "episodes": [')
    run_suite(cfg)
    lines = [line for line in capsys.readouterr().out.splitlines() if str(path) in line]
    assert lines[0] == (
        f"tiny: {path}: torn or not strict JSON (NaN is no number strict JSON has): not done; random seed 0 runs again"
    )
    assert record_fault(path) is None and json.loads(path.read_text())["method"] == "random"


# ------------------------------------------------------------------------------------- settings ----


@pytest.mark.parametrize(
    "overrides, says",
    [
        (["launcher=nope"], "Could not find 'launcher/nope'"),
        (["launcher.name=nope"], "launcher='nope'; valid: threads, local, slurm"),
        (["jobs=0"], "jobs=0; must be an integer >= 1"),
        (["launcher=slurm", "launcher.time_min=0.5"], "Slurm takes whole minutes"),
        (["launcher.signal_delay_s=99999"], "must be seconds > 0 and below the time limit"),
        (["launcher.mem_gb=0"], "launcher.mem_gb=0.0; must be > 0"),
        (["launcher.max_requeues=-1"], "launcher.max_requeues=-1; must be an integer >= 0"),
        (["+launcher.sbatch.Account=lab"], "the options are sbatch's long names"),
    ],
)
def test_bad_launcher_settings_are_refused_where_they_are_declared(overrides, says):
    from hydra.errors import HydraException

    with pytest.raises((UsageError, HydraException)) as refused:
        as_suite_config(compose("rl_suite", overrides))
    assert says in str(refused.value) or says in str(refused.value.__cause__)


def test_a_bad_launcher_setting_is_one_line_before_anything_runs(tmp_path):
    done = run_module("rl.suite", "suite=obsnav_small", f"runs={tmp_path}/runs", "launcher.mem_gb=0")
    assert done.returncode == 2 and done.stderr == "error: launcher.mem_gb=0.0; must be > 0\n"
    assert not (tmp_path / "runs").exists()


def test_a_suite_with_a_bad_grid_is_refused_where_it_is_declared(tmp_path, episodes_file):
    cfg = suite_cfg(tmp_path, episodes_file)
    with pytest.raises(UsageError, match=r"learned_seg names \['nie'\], not methods"):
        as_suite_config(cfg | {"suite": cfg["suite"] | {"learned_seg": ["nie"]}})
    with pytest.raises(UsageError, match=r"seeds \[0, 0\]; must be distinct"):
        as_suite_config(cfg | {"suite": cfg["suite"] | {"seeds": [0, 0]}})
    with pytest.raises(UsageError, match="seed=-1"):
        as_suite_config(cfg | {"suite": cfg["suite"] | {"seeds": [-1]}})
    with pytest.raises(UsageError, match=r"method names \['a/b'\] hold '/'"):
        as_suite_config(cfg | {"suite": cfg["suite"] | {"methods": {"a/b": []}}})


# ----------------------------------------------------------------------------------------- Slurm ----

FAKE_SLURM = {
    # sbatch: keeps the script it was given, says the job id the way Slurm does
    "sbatch": 'cp "$1" "$FAKE_SLURM/script_$(ls $FAKE_SLURM | grep -c script_).sh"\necho "Submitted batch job 4242"',
    "srun": 'exec "$@"',
    # sacct: the states in $FAKE_SLURM/sacct (none: no job known)
    "sacct": 'echo "JobID|State|NodeList"; cat "$FAKE_SLURM/sacct" 2>/dev/null || true',
    "scontrol": 'echo "$@" >> "$FAKE_SLURM/scontrol"',
}


@pytest.fixture
def fake_slurm(tmp_path, monkeypatch):
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    for name, body in FAKE_SLURM.items():
        (bin_dir / name).write_text(f"#!/bin/sh\n{body}\n")
        (bin_dir / name).chmod(stat.S_IRWXU)
    state = tmp_path / "slurm"
    state.mkdir()
    monkeypatch.setenv("PATH", f"{bin_dir}:{os.environ['PATH']}")
    monkeypatch.setenv("FAKE_SLURM", str(state))
    return state


def test_a_suite_goes_to_slurm_as_one_job_array_with_its_resources_and_each_cells_commands(
    tmp_path, episodes_file, fake_slurm, capsys
):
    overrides = ["launcher=slurm", "launcher.partition=cpu", "launcher.time_min=120", "launcher.cpus_per_task=2"]
    overrides += ["launcher.mem_gb=8", "jobs=2", "+launcher.sbatch={account: lab, qos: low, exclusive: true}"]
    overrides += ["launcher.setup=['source .venv/bin/activate']", f"launcher.folder={tmp_path / 'sub'}"]
    cfg = suite_cfg(tmp_path, episodes_file, *overrides, seeds=(0, 1, 2))
    run_suite(cfg)
    said = capsys.readouterr().out
    assert "3 cells submitted as Slurm job 4242 to partition cpu, 2 at a time" in said and "squeue -j 4242" in said
    [script] = fake_slurm.glob("script_*.sh")
    lines = script.read_text().splitlines()
    sbatch = {line for line in lines if line.startswith("#SBATCH")}
    for flag in ("--array=0-2%2", "--partition=cpu", "--time=120", "--cpus-per-task=2", "--mem=8GB"):
        assert f"#SBATCH {flag}" in sbatch, flag
    assert {"#SBATCH --signal=USR2@120", "#SBATCH --account=lab", "#SBATCH --qos=low", "#SBATCH --exclusive"} <= sbatch
    assert "#SBATCH --job-name=tiny" in sbatch and "#SBATCH --ntasks-per-node=1" in sbatch
    assert "source .venv/bin/activate" in lines
    [run] = [line for line in lines if line.startswith("srun ")]
    assert run.endswith(f"{sys.executable} -u -m submitit.core._submit {tmp_path / 'sub'}")
    typed = as_suite_config(cfg)
    ledger = json.loads((tmp_path / "sub" / "submitted.json").read_text())
    assert {cell: e["job_id"] for cell, e in ledger.items()} == {f"rgbd/{k}": f"4242_{k}" for k in range(3)}
    for k in range(3):  # the cell each array task runs, as its pickle holds it
        with open(tmp_path / "sub" / f"4242_{k}_submitted.pkl", "rb") as f:
            cell = pickle.load(f).function
        assert isinstance(cell, CellJob) and (cell.method, cell.seed, cell.launcher) == ("rgbd", k, "slurm")
        assert cell.commands() == cell_commands(typed, "rgbd", k) == ledger[f"rgbd/{k}"]["commands"]
        assert cell.commands()[0][:2] == ["rl.train", "task=objplace"] and f"seed={k}" in cell.commands()[0]
    # rerun while the array runs: no cell submitted twice
    (fake_slurm / "sacct").write_text("4242_0|RUNNING|n1\n4242_1|PENDING|\n4242_2|FAILED|n2\n")
    run_suite(cfg)
    said = capsys.readouterr().out
    assert "rgbd seed 0: Slurm job 4242_0 is RUNNING" in said and "rgbd seed 1: Slurm job 4242_1 is PENDING" in said
    assert "1 cells submitted as Slurm job 4242" in said  # seed 2 failed: submitted again
    assert len(list(fake_slurm.glob("script_*.sh"))) == 2


@pytest.mark.slow
def test_an_array_task_run_as_slurm_starts_it_trains_and_records_its_job_id(
    tmp_path, episodes_file, fake_slurm, uninterrupted
):
    """The script's command, run with the environment Slurm gives an array task: the cell's record
    says slurm and the task's job id, and its run is the threads launcher's."""
    cfg = suite_cfg(tmp_path, episodes_file, "launcher=slurm", f"launcher.folder={tmp_path / 'sub'}")
    run_suite(cfg)
    # one cell goes as a plain job (4242; more as an array: 4242_<k>, SLURM_ARRAY_JOB_ID and _TASK_ID)
    env = os.environ | {"SUBMITIT_EXECUTOR": "slurm", "SLURM_JOB_ID": "4242", "SLURM_NTASKS": "1"}
    env |= {"SLURM_PROCID": "0", "SLURM_LOCALID": "0", "SLURM_NODEID": "0", "SLURM_JOB_NUM_NODES": "1"}
    task = [sys.executable, "-u", "-m", "submitit.core._submit", str(tmp_path / "sub")]
    done = subprocess.run(task, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    record = the_record(cfg)
    assert record["launcher"] == "slurm" and record["job_id"] == "4242" and record["job_starts"] == 1
    assert_same_policy(cfg, uninterrupted)
    assert comparable(record) == comparable(the_record(uninterrupted))


def test_only_takes_a_list_and_prepare_only_makes_the_inputs_and_stops(tmp_path, episodes_file, capsys):
    from rl.suite import plan

    cfg = suite_cfg(tmp_path, episodes_file, "only=[rgbd/2,random]", seeds=(0, 1, 2))
    cfg["suite"]["random_baseline"] = True
    typed = as_suite_config(cfg)
    assert plan(typed.suite, typed.only) == [("rgbd", 2), ("random", 0), ("random", 1), ("random", 2)]
    with pytest.raises(UsageError, match="only='nie' is no run of suite tiny"):
        plan(typed.suite, ["rgbd", "nie"])
    made = tmp_path / "made.txt"
    cfg["prepare_only"] = True
    cfg["suite"]["prepare"] = {str(made): [["json.tool", "--help"]]}  # a command that makes nothing
    cfg["suite"]["train"] = [*cfg["suite"]["train"], f"init_from={made}"]  # so that the runs need it
    with pytest.raises(UsageError, match="did not make it"):
        run_suite(cfg)
    made.write_text("")
    run_suite(cfg)
    assert "its runs' inputs are made; run it without prepare_only" in capsys.readouterr().out
    assert not (tmp_path / "runs").exists()  # nothing trained

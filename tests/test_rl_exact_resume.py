"""A killed rl.train, rerun with the same command, ends bit-identical to the run that was never stopped:
final weights, optimizer state and every metrics.csv value but the timings.

The stops are made in this process by raising where a kill would land (mid-rollout, mid-update,
during the checkpoint write) and, for real, by SIGKILL of a subprocess."""

import csv
import os
import signal
import subprocess
import sys
import time

import pytest
import torch
from conftest import RL_RES
from omegaconf import OmegaConf

import rl.checkpoint
import rl.ppo
import rl.train
from cli import compose
from cli.platform_info import platform_info, same_platform
from rl.env import InteractiveNavEnv
from rl.train import train

TIMINGS = ("steps_per_s", "env_s", "learner_s")  # wall-clock: the only columns a rerun may change


def args(episodes_file, out, *extra):
    """6 updates of 20 steps (2 envs x 10); episodes of at most 15 steps, so some end inside a rollout
    and resets happen between checkpoints. A checkpoint after every update."""
    return [
        f"episodes={episodes_file}",
        f"out={out}",
        f"resolution={RL_RES}",
        "task=objplace",
        "num_envs=2",
        "ppo.rollout=10",
        "ppo.epochs=2",
        "max_episode_steps=15",
        "total_steps=120",
        "checkpoint_every=1",
        "progress=false",
        "torch_threads=1",
        *extra,
    ]


def config(*a):
    return OmegaConf.to_container(compose("rl_train", list(a)), resolve=True)


def metrics(out):
    rows = list(csv.DictReader(open(out / "metrics.csv")))
    return [{k: v for k, v in r.items() if k not in TIMINGS} for r in rows]


def assert_same_run(out, ref):
    mine, theirs = torch.load(out / "policy.pt", weights_only=False), torch.load(ref / "policy.pt", weights_only=False)
    assert mine["policy"].keys() == theirs["policy"].keys()
    for name, tensor in theirs["policy"].items():
        assert torch.equal(mine["policy"][name], tensor), name
    opt = torch.load(out / "checkpoint.pt", weights_only=False)["training"]["optimizer"]
    ref_opt = torch.load(ref / "checkpoint.pt", weights_only=False)["training"]["optimizer"]
    for key, state in ref_opt["state"].items():
        for name, value in state.items():
            assert torch.equal(opt["state"][key][name], value), (key, name)
    assert metrics(out) == metrics(ref)
    assert [int(r["update"]) for r in metrics(out)] == [1, 2, 3, 4, 5, 6]


def raise_at_call(monkeypatch, owner, name, k):
    """The k-th call of ``owner.name`` in this process raises, as a kill landing there would stop the run."""
    calls, real = [], getattr(owner, name)

    def stopped(*a, **kw):
        calls.append(1)
        if len(calls) == k:
            raise KeyboardInterrupt(f"stopped in {name}")
        return real(*a, **kw)

    monkeypatch.setattr(owner, name, stopped)


def torn_save(monkeypatch, k):
    """The k-th torch.save of rl.checkpoint writes half a file, then the process 'dies'."""
    calls, real = [], torch.save

    def save(obj, path, *a, **kw):
        calls.append(1)
        real(obj, path, *a, **kw)
        if len(calls) == k:
            with open(path, "r+b") as f:
                f.truncate(os.path.getsize(path) // 2)
            raise KeyboardInterrupt("killed while writing a checkpoint")

    monkeypatch.setattr(rl.checkpoint.torch, "save", save)


# (where, kth call): mid-rollout at env steps 25 and 71 (updates 2 and 4, an episode under way),
# mid-update at the 3rd and 9th loss (epoch 2 of update 1, epoch 1 of update 5: weights already moved),
# and during the 3rd checkpoint write
STOPS = {
    "mid-rollout-early": lambda mp: raise_at_call(mp, InteractiveNavEnv, "step", 25),
    "mid-rollout-late": lambda mp: raise_at_call(mp, InteractiveNavEnv, "step", 71),
    "mid-update-early": lambda mp: raise_at_call(mp, rl.ppo, "losses", 3),
    "mid-update-late": lambda mp: raise_at_call(mp, rl.ppo, "losses", 17),
    "checkpoint-write": lambda mp: torn_save(mp, 3),
}


@pytest.fixture(scope="module")
def reference(episodes_file, tmp_path_factory):
    """The uninterrupted runs, one per method (sync; async gives the same, tested below)."""
    refs = {}
    for method, extra in {"ppo": [], "joint-nie": ["+nie=scratch"]}.items():
        out = tmp_path_factory.mktemp("ref") / method
        train(config(*args(episodes_file, out, "vector=sync", *extra)))
        refs[method] = out
    return refs


@pytest.mark.parametrize("stop", list(STOPS))
@pytest.mark.parametrize("method", ["ppo", "joint-nie"])
def test_a_run_stopped_anywhere_resumes_to_the_same_weights(
    tmp_path, episodes_file, reference, monkeypatch, method, stop
):
    extra = ["+nie=scratch"] if method == "joint-nie" else []
    cfg = config(*args(episodes_file, tmp_path / "run", "vector=sync", *extra))
    STOPS[stop](monkeypatch)
    with pytest.raises(KeyboardInterrupt):
        train(cfg)
    monkeypatch.undo()
    train(cfg)
    assert_same_run(tmp_path / "run", reference[method])


def test_async_envs_resume_to_the_same_weights_as_sync(tmp_path, episodes_file, reference, monkeypatch):
    cfg = config(*args(episodes_file, tmp_path / "run", "vector=async", "+nie=scratch"))
    raise_at_call(monkeypatch, rl.train, "update", 4)  # in the learner: env processes can't raise into us
    with pytest.raises(KeyboardInterrupt):
        train(cfg)
    monkeypatch.undo()
    train(cfg)
    assert_same_run(tmp_path / "run", reference["joint-nie"])


def checkpointed_update(out):
    try:
        return torch.load(out / "checkpoint.pt", weights_only=False)["training"]["update"]
    except Exception:  # not there yet, or being renamed into place
        return 0


@pytest.mark.parametrize("vector", ["sync", pytest.param("async", marks=pytest.mark.slow)])  # async in-process above
def test_sigkill_and_rerun_gives_the_uninterrupted_run(tmp_path, episodes_file, reference, vector):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "rl.train", *args(episodes_file, out, f"vector={vector}")]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    deadline = time.monotonic() + 120
    while checkpointed_update(out) < 2 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
    os.killpg(proc.pid, signal.SIGKILL)  # the env processes too, as a kill of the job would
    proc.wait()
    before = rl.checkpoint.load(out / "checkpoint.pt")["wall"]  # the killed invocation, to its last checkpoint
    began = time.monotonic()
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    rerun_s = time.monotonic() - began
    assert done.returncode == 0, done.stderr[-2000:]
    assert "resumed" in done.stdout
    assert_same_run(out, reference["ppo"])
    # the policy's training time counts both invocations: the killed one's to its checkpoint, then the rerun
    wall = rl.checkpoint.load(out / "policy.pt")["wall"]
    assert wall["invocations"] == 2 and before["invocations"] == 1
    assert before["train_s"] > 0 and before["train_s"] < wall["train_s"] <= before["train_s"] + rerun_s
    assert rl.checkpoint.load(reference["ppo"] / "policy.pt")["wall"]["invocations"] == 1
    [platform] = wall["platforms"]  # resumed where it started: one platform
    assert same_platform(platform, platform_info())


def test_a_run_resumed_on_another_platform_says_so_and_lists_both(tmp_path, episodes_file, capsys):
    out = tmp_path / "run"
    train(config(*args(episodes_file, out, "vector=sync", "total_steps=20")))
    ckpt = torch.load(out / "checkpoint.pt", weights_only=False)
    elsewhere = ckpt["wall"]["platforms"][0] | {"cpu": "Other CPU", "torch_cpu_capability": "AVX2"}
    ckpt["wall"]["platforms"] = [elsewhere]  # as if the first invocation ran on another machine
    torch.save(ckpt, out / "checkpoint.pt")
    capsys.readouterr()
    train(config(*args(episodes_file, out, "vector=sync", "total_steps=40")))
    said = capsys.readouterr().out
    assert "was trained on Other CPU (torch kernels AVX2" in said and "not bit for bit" in said
    wall = rl.checkpoint.load(out / "policy.pt")["wall"]
    assert wall["invocations"] == 2 and wall["platforms"][0] == elsewhere and len(wall["platforms"]) == 2
    assert same_platform(wall["platforms"][1], platform_info())
    train(config(*args(episodes_file, out, "vector=sync", "total_steps=40")))  # finished: nothing more trained
    again = rl.checkpoint.load(out / "policy.pt")["wall"]
    assert again["invocations"] == 2 and again["platforms"] == wall["platforms"]


def test_a_run_resumed_at_other_code_says_so_and_lists_both(tmp_path, episodes_file, capsys):
    from cli import code_version

    out = tmp_path / "run"
    train(config(*args(episodes_file, out, "vector=sync", "total_steps=20")))
    ckpt = torch.load(out / "checkpoint.pt", weights_only=False)
    assert ckpt["wall"]["code_versions"] == [code_version()]
    ckpt["wall"]["code_versions"] = ["pushnav 0.1.0 git 0000000"]  # as if started at an earlier commit
    torch.save(ckpt, out / "checkpoint.pt")
    capsys.readouterr()
    train(config(*args(episodes_file, out, "vector=sync", "total_steps=40")))
    assert "was trained at pushnav 0.1.0 git 0000000; this is " in capsys.readouterr().out
    wall = rl.checkpoint.load(out / "policy.pt")["wall"]
    assert wall["code_versions"] == ["pushnav 0.1.0 git 0000000", code_version()]
    train(config(*args(episodes_file, out, "vector=sync", "total_steps=40")))  # finished: nothing more trained
    assert rl.checkpoint.load(out / "policy.pt")["wall"]["code_versions"] == wall["code_versions"]


def test_a_second_run_in_the_same_folder_is_refused_while_the_first_lives(tmp_path, episodes_file):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "rl.train", *args(episodes_file, out, "vector=sync", "total_steps=100000")]
    first = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while checkpointed_update(out) < 1 and first.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        second = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        assert second.returncode == 2
        assert second.stderr.strip() == (
            f"error: out={out} is in use by pid {first.pid}: wait for it to finish, stop it, or use another out="
        )
    finally:
        os.killpg(first.pid, signal.SIGKILL)
        first.wait()
    (out / ".checkpoint.pt.999999.tmp").write_bytes(b"torn")  # a dead writer's temporary
    reached = torch.load(out / "checkpoint.pt", weights_only=False)["training"]["global_step"]
    done = subprocess.run([*cmd[:-1], f"total_steps={reached + 40}"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]  # the dead owner's lock is taken over
    assert "resumed" in done.stdout and not list(out.glob(".*.tmp"))


def test_a_folder_resumes_only_the_run_it_holds(tmp_path, episodes_file):
    from cli import UsageError

    cfg = config(*args(episodes_file, tmp_path / "run", "vector=sync", "total_steps=20"))
    train(cfg)
    with pytest.raises(UsageError, match=r"other settings \(ppo.lr=0.0003 there, 0.001 here; seed=0 there, 3 here\)"):
        train(config(*args(episodes_file, tmp_path / "run", "vector=sync", "total_steps=40", "ppo.lr=0.001", "seed=3")))
    # how it runs may change: envs in processes, threads, more steps
    train(config(*args(episodes_file, tmp_path / "run", "vector=async", "total_steps=40", "torch_threads=2")))

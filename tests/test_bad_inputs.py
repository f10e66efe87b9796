"""Bad inputs are named in one line, and bugs keep their traceback.

The fast tests call what each command calls, in this process; the slow one runs every case of
``bench/bad_inputs.py`` as a user would (subprocesses) and checks exit code, line count and text."""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from conftest import RL_RES
from omegaconf import OmegaConf

from cli import UsageError, compose
from data.torch_file import load_torch_file

ROOT = Path(__file__).resolve().parents[1]


def train_cfg(episodes, out, *extra):
    args = [f"episodes={episodes}", f"out={out}", f"resolution={RL_RES}", "task=objplace", "vector=sync"]
    args += ["num_envs=2", "ppo.rollout=10", "total_steps=20", "progress=false", *extra]
    return OmegaConf.to_container(compose("rl_train", args), resolve=True)


@pytest.mark.parametrize("damage", ["truncated", "random bytes", "flipped byte"])
def test_a_damaged_torch_file_is_one_line_naming_it(tmp_path, damage):
    path = tmp_path / "model.pt"
    torch.save({"w": torch.arange(50_000.0)}, path)
    data = bytearray(path.read_bytes())
    if damage == "truncated":
        data = data[: len(data) // 2]
    elif damage == "random bytes":
        data = bytearray(os.urandom(len(data)))
    else:
        data[len(data) // 2] ^= 0xFF  # torch.load alone would read this as other weights
    path.write_bytes(bytes(data))
    with pytest.raises(UsageError, match=r"model.pt: truncated or corrupt \(.*\); retrain it"):
        load_torch_file(path, "retrain it")


def test_a_torn_checkpoint_stops_rl_train_before_it_writes(tmp_path, episodes_file):
    from rl.train import train

    out = tmp_path / "run"
    out.mkdir()
    (out / "checkpoint.pt").write_bytes(b"PK\x03\x04" + os.urandom(200))
    with pytest.raises(UsageError, match=r"checkpoint.pt: truncated or corrupt .*delete it to start the run over"):
        train(train_cfg(episodes_file, out))
    assert sorted(p.name for p in out.iterdir()) == ["checkpoint.pt"]


def test_a_torn_engine_or_policy_is_named(tmp_path):
    from nie_models.checkpoint import load_nie
    from rl.checkpoint import load

    (tmp_path / "nie.pt").write_bytes(os.urandom(300))
    with pytest.raises(UsageError, match=r"nie.pt: truncated or corrupt .*python -m train_nie"):
        load_nie(tmp_path / "nie.pt")
    (tmp_path / "policy.pt").write_bytes(os.urandom(300))
    with pytest.raises(UsageError, match=r"policy.pt: truncated or corrupt .*evaluate checkpoint.pt beside it"):
        load(tmp_path / "policy.pt")


@pytest.mark.parametrize(
    "change, says",
    [
        ({"scene": "kitchen_99"}, "unknown scene 'kitchen_99'"),
        ({"objects": [["Teapot", 1, 0.0, 0.0, 0.0]]}, "objects[0]: unknown category 'Teapot'"),
        ({"objects": [["Apple", 9, 0.0, 0.0, 0.0]]}, "objects[0]: variant 9; valid: 1, 2, 3, 4, 5"),
        ({"target_object": 7}, "target_object 7 is not an index into its"),
    ],
)
def test_episodes_naming_what_the_world_lacks_are_refused_when_loaded(tmp_path, episodes_file, change, says):
    from rl.episode_file import load_episodes

    episode = json.loads(Path(episodes_file).read_text().splitlines()[0]) | change
    (tmp_path / "train.jsonl").write_text(json.dumps(episode) + "\n")
    (tmp_path / "train.json").write_text(Path(episodes_file).with_suffix(".json").read_text())
    with pytest.raises(UsageError, match=r"train.jsonl:1: " + says.replace("[", r"\[").replace("]", r"\]")):
        load_episodes(tmp_path / "train.jsonl")
    (tmp_path / "train.jsonl").write_text("")
    with pytest.raises(UsageError, match="holds no episodes"):
        load_episodes(tmp_path / "train.jsonl")


@pytest.mark.parametrize(
    "setting, says",
    [
        ("world.camera.fov_deg=0", "fov_deg=0.0; must be in (0, 180)"),
        ("world.camera.fov_deg=180", "fov_deg=180.0; must be in (0, 180)"),
        ("world.camera.fov_deg=-30", "fov_deg=-30.0; must be in (0, 180)"),
        ("resolution=100000", "resolution=100000 is too large; use 1024 or less"),
        ("seed=-1", "seed=-1 is too small; use 0 or more"),
    ],
)
def test_collect_refuses_out_of_range_cameras_before_making_a_folder(tmp_path, setting, says):
    from collect.config import collect_config

    with pytest.raises(UsageError, match=says.replace("(", r"\(").replace(")", r"\)")):
        collect_config(["scenes=kitchen_01", setting, f"out={tmp_path / 'ds'}"])
    assert not (tmp_path / "ds").exists()


@pytest.mark.parametrize(
    "setting, says",
    [
        ("resolution=100000", "resolution=100000; must be 40 to 1024"),
        ("seed=-1", "seed=-1; must be an integer from 0 to 2147483647"),
        ("seed=100000000000000000000", "seed=100000000000000000000; must be an integer from 0"),
        ("world.camera.fov_deg=0", r"camera.fov_deg=0.0; must be in \(0, 180\)"),
    ],
)
def test_rl_train_names_a_bad_size_or_seed_before_writing(tmp_path, episodes_file, setting, says):
    from rl.train import setup

    with pytest.raises(UsageError, match=says):
        setup(train_cfg(episodes_file, tmp_path / "run", setting))
    assert not (tmp_path / "run").exists()


def test_amp_bf16_is_refused_where_the_cpu_would_emulate_it(monkeypatch):
    import rl.config

    monkeypatch.setattr(rl.config, "native_bf16", lambda: False)
    with pytest.raises(UsageError, match="amp=bf16: this CPU has no bfloat16 instructions"):
        rl.config.check_amp("bf16", torch.device("cpu"))
    monkeypatch.setattr(rl.config, "native_bf16", lambda: True)
    rl.config.check_amp("bf16", torch.device("cpu"))


def test_an_absurd_budget_says_how_long_it_would_take(tmp_path, episodes_file, capsys):
    from rl.train import setup

    setup(train_cfg(episodes_file, tmp_path / "run", "total_steps=1000000000000"))
    assert "total_steps=1000000000000: about 57870 days at 200 steps/s" in capsys.readouterr().out


def test_a_bug_keeps_its_traceback_and_exit_1(tmp_path, episodes_file):
    """A ValueError that is no UsageError (here numpy's, from a shape bug injected into GAE) is a bug."""
    code = (
        "import sys, numpy as np, rl.train; "
        "rl.train.advantages = lambda r, c: np.zeros((2, 3)) + np.zeros((4, 5)); "
        "sys.argv = ['rl.train', *sys.argv[1:]]; rl.train.main()"
    )
    args = [f"episodes={episodes_file}", f"out={tmp_path / 'run'}", f"resolution={RL_RES}", "task=objplace"]
    args += ["vector=sync", "num_envs=2", "ppo.rollout=10", "total_steps=20", "progress=false"]
    done = subprocess.run([sys.executable, "-c", code, *args], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 1
    assert "Traceback (most recent call last)" in done.stderr
    assert done.stderr.strip().splitlines()[-1].startswith("ValueError: operands could not be broadcast")
    assert not done.stderr.startswith("error:")


def test_numbers_that_are_no_numbers_never_reach_a_record(tmp_path):
    from report.results import read_record

    path = tmp_path / "seed0.json"
    path.write_text(json.dumps({"method": "rgbd", "curve": [{"success": float("nan")}], "x": [1, float("inf")]}))
    with pytest.raises(UsageError, match=r"seed0.json: x\[1\] is not a finite number"):
        read_record(path)
    path.write_text(json.dumps({"method": "rgbd", "curve": [{"success": float("nan")}]}))
    assert read_record(path)["curve"] == [{"success": None}]  # an old curve's "no episode yet"
    path.write_text('{"method": "rg')
    with pytest.raises(UsageError, match="seed0.json: truncated or not JSON"):
        read_record(path)


@pytest.mark.slow
def test_every_case_of_the_bad_inputs_bench_is_as_a_user_should_see_it(tmp_path):
    spec = importlib.util.spec_from_file_location("bad_inputs", ROOT / "bench" / "bad_inputs.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    bench.prepare(tmp_path)
    failed = [r for r in (bench.run_case(c, tmp_path) for c in bench.cases()) if not r["ok"]]
    assert failed == []


def test_every_writer_of_a_run_folder_refuses_one_in_use(tmp_path, episodes_file, monkeypatch):
    """train_nie and train_seg (training.run_folder), rl.episodes and rl.eval hold their folder as
    rl.train does (whose test runs two real processes): the second one is told who holds it."""
    import data.readers
    from data.atomic import FolderInUse, try_lock
    from rl.eval import run_eval
    from training.run_folder import resumable_run

    monkeypatch.setattr(data.readers, "load_manifest", lambda path: {"fingerprint": "f" * 64})  # any dataset
    out = tmp_path / "run"
    with try_lock(out / ".lock"):
        from train_nie.config import TrainNIEConfig

        cfg = TrainNIEConfig(out=str(out), data="d", max_epochs=1)
        with pytest.raises(FolderInUse, match=rf"out={out} is in use by pid {os.getpid()}"):
            with resumable_run(cfg, ("seed",)):
                pass
        done = subprocess.run(
            [sys.executable, "-m", "rl.episodes", "task=objplace", "count=1", f"out={out}", "progress=false"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert done.returncode == 2 and f"out={out} is in use by pid {os.getpid()}" in done.stderr
    with try_lock(out / ".eval.lock"):
        cfg = OmegaConf.to_container(compose("rl_eval", ["run=random", "task=objplace", f"out={out}"]))
        cfg |= {"episodes": str(Path(episodes_file).with_name("test.jsonl")), "count": 1, "resolution": RL_RES}
        with pytest.raises(FolderInUse, match=rf"out={out} is in use by pid {os.getpid()}"):
            run_eval(cfg)

"""rl.train and rl.eval refuse settings that cannot work: exit code 2, one line on stderr naming the
valid choices, and nothing written to out."""

import csv
import json
from pathlib import Path

import pytest
import torch
from conftest import run_module
from omegaconf import OmegaConf

from cli import compose
from rl import eval as rl_eval
from rl import train as rl_train
from rl.episode_file import load_episodes, write

ROOT = Path(__file__).resolve().parents[1]
RES = 40


def train_config(episodes_file, out, *extra):
    args = [f"episodes={episodes_file}", f"out={out}", f"resolution={RES}", "task=objplace", "vector=sync"]
    args += ["num_envs=2", "ppo.rollout=10", "ppo.epochs=1", "max_episode_steps=15", "progress=false"]
    return OmegaConf.to_container(compose("rl_train", [*args, "torch_threads=1", *extra]), resolve=True)


def refused(job, cfg) -> str:
    """The one line the command prints (cli.fail) for the error ``job`` raises on ``cfg``."""
    with pytest.raises((ValueError, OSError)) as err:
        job(cfg)
    line = f"error: {err.value}"
    assert "\n" not in line, line
    return line


def snapshot(folder: Path) -> dict:
    return {p.name: p.stat().st_mtime_ns for p in folder.rglob("*")}


def run_cli(module, *args):
    return run_module(module, *args, timeout=120)


def test_the_cli_refuses_an_unknown_vector_mode_in_one_line(tmp_path):
    out = tmp_path / "run"
    done = run_cli("rl.train", "vector=foo", f"out={out}")
    assert done.returncode == 2
    assert done.stderr == "error: vector='foo'; valid: sync, async\n"  # no traceback, no banner
    assert not out.exists()


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has CUDA")
def test_device_cuda_without_cuda_is_refused_in_one_line_naming_cuda(tmp_path):
    out = tmp_path / "run"
    done = run_cli("rl.train", "device=cuda", f"out={out}")
    assert done.returncode == 2
    assert done.stderr == (
        "error: device=cuda: no CUDA device here (torch.cuda.is_available() is False); use device=cpu\n"
    )
    assert not out.exists()


def test_an_unknown_model_is_a_missing_config_group_option_in_one_line(tmp_path):
    done = run_cli("rl.train", "model=foo", f"out={tmp_path / 'run'}")
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert "model/foo" in done.stderr and "nie_alpha10" in done.stderr and "rgbd_s" in done.stderr


def test_nie_settings_without_the_nie_group_are_refused_in_one_line(capsys):
    with pytest.raises(SystemExit) as exit_:
        rl_train._check_argv(["nie.freeze=false", "model=nie"])
    assert exit_.value.code == 2
    assert capsys.readouterr().err == (
        "error: nie.freeze=false: add +nie=pretrained or +nie=scratch first (nie.* are settings of that group)\n"
    )
    assert rl_train._check_argv(["+nie=pretrained", "nie.freeze=false"]) == ["+nie=pretrained", "nie.freeze=false"]


def test_an_unknown_task_names_the_tasks():
    from hydra.errors import MissingConfigException

    from cli import hydra_message

    with pytest.raises(MissingConfigException) as err:
        compose("rl_train", ["task=foo"])
    line = hydra_message(err.value, "rl_train")
    assert "task/foo" in line and "objplace" in line and "obsnav" in line and "\n" not in line


@pytest.mark.parametrize(
    "overrides, says",
    [
        (["num_envs=0"], "num_envs=0; must be an integer >= 1"),
        (["checkpoint_every_s=0"], "checkpoint_every_s=0.0; must be a number of seconds > 0"),
        (["device=tpu"], "device='tpu'; valid: cpu, cuda, cuda:N"),
        (["amp=fp16"], "amp='fp16'; valid: none, bf16"),
        (
            ["model=cpca", "+nie=scratch"],
            "+nie=... needs a model with a NIE (rgbd_k, nie, nie_no_vo, nie_alpha1, nie_alpha10, nie_detached, "
            "nie_own_encoder), not model=cpca",
        ),
    ],
)
def test_train_refuses_settings_that_cannot_work(tmp_path, episodes_file, overrides, says):
    out = tmp_path / "run"
    assert refused(rl_train.train, train_config(episodes_file, out, *overrides)) == f"error: {says}"
    assert not out.exists()


def test_train_refuses_a_folder_of_another_run_and_fewer_steps_than_it_holds(tmp_path, episodes_file, capsys):
    out = tmp_path / "run"
    rl_train.train(train_config(episodes_file, out, "total_steps=40"))  # 2 updates of model rgbd
    capsys.readouterr()
    before = snapshot(out)
    line = refused(rl_train.train, train_config(episodes_file, out, "total_steps=40", "model=cpca"))
    assert line == (
        f"error: out={out} holds a run of model=rgbd task=objplace resolution={RES}, "
        f"not model=cpca task=objplace resolution={RES}: use another out= or delete that folder"
    )
    line = refused(rl_train.train, train_config(episodes_file, out, "total_steps=20"))
    assert line == (
        f"error: out={out} already holds 2 updates (40 steps), beyond total_steps=20: "
        "ask for total_steps>=40 to go on, or use another out="
    )
    assert snapshot(out) == before  # refused before anything was written
    rl_train.train(train_config(episodes_file, out, "total_steps=40"))  # the same command again: already done
    assert "at update 2/2 (all of them: nothing left to train)" in capsys.readouterr().out
    assert [r["update"] for r in csv.DictReader(open(out / "metrics.csv"))] == ["1", "2"]
    # rl.eval reads the resumable checkpoint as well as the final policy: one format
    test = Path(episodes_file).with_name("test.jsonl")
    result, _ = rl_eval.run_eval(eval_config(f"run={out}", f"episodes={test}", "count=1", "videos=0"))
    assert result["overall"]["episodes"] == 1
    (out / "policy.pt").unlink()
    result, _ = rl_eval.run_eval(eval_config(f"run={out}", f"episodes={test}", "count=1", "videos=0"))
    assert result["overall"]["episodes"] == 1


def test_a_checkpoint_of_another_format_is_refused_in_one_line(tmp_path, episodes_file):
    out = tmp_path / "run"
    out.mkdir()
    torch.save({"policy": {}, "update": 1}, out / "checkpoint.pt")  # what rl.train wrote before issue 10
    line = refused(rl_train.train, train_config(episodes_file, out))
    assert line == (
        f"error: {out / 'checkpoint.pt'}: not a pushnav-policy-1 file (format none; written by an older "
        "rl.train?): train it again"
    )


GOOD = {
    "task": "objplace",
    "episode_id": "e",
    "scene": "kitchen_03",
    "split": "train",
    "seed": 1,
    "agent": [1.0, 1.0, 0.0],
    "target": [2.0, 2.0],
    "objects": [["Box", 1, 1.5, 1.5, 0.0]],
    "target_object": 0,  # ObjPlace: the object to move (an index into objects)
}


@pytest.mark.parametrize(
    "line, says",
    [
        ('{"task": "objplace",', "not JSON (Expecting property name enclosed in double quotes at column 21)"),
        ("[1, 2]", "an episode is a JSON object, not list"),
        (json.dumps({k: v for k, v in GOOD.items() if k != "seed"}), "missing seed (an episode has task, "),
        (json.dumps(GOOD | {"colour": 1}), "unknown colour (an episode has task, "),
        (json.dumps(GOOD | {"task": "obsnav"}), "an episode of task obsnav, not objplace"),
        (json.dumps(GOOD | {"agent": [1.0, 1.0]}), "agent must be 3 numbers, not [1.0, 1.0]"),
        (json.dumps(GOOD | {"objects": [["Box", 1]]}), "objects[0] must be [category, variant, x, y, yaw], not"),
    ],
)
def test_a_broken_episodes_file_is_named_with_its_line(tmp_path, line, says):
    path = write(tmp_path, "train", [], {})
    path.write_text(json.dumps(GOOD) + "\n\n" + line + "\n")  # a blank line 2: the broken one is line 3
    with pytest.raises(ValueError) as err:
        load_episodes(path, "objplace")
    assert str(err.value).startswith(f"{path}:3: {says}") and "\n" not in str(err.value)


def test_train_refuses_a_broken_episodes_file(tmp_path):
    path = write(tmp_path, "train", [], {})
    path.write_text(json.dumps(GOOD) + "\n" + json.dumps(GOOD | {"target": [2.0]}) + "\n")
    line = refused(rl_train.train, train_config(path, tmp_path / "run"))
    assert line == f"error: {path}:2: target must be 2 numbers, not [2.0]"
    assert not (tmp_path / "run").exists()


def eval_config(*overrides):
    return OmegaConf.to_container(compose("rl_eval", list(overrides)), resolve=True)


def test_eval_refuses_an_unknown_run_naming_the_valid_ones(tmp_path):
    out = tmp_path / "random"
    (tmp_path / "obsnav-rgbd").mkdir()
    (tmp_path / "obsnav-rgbd" / "policy.pt").touch()
    line = refused(rl_eval.run_eval, eval_config(f"run={tmp_path / 'obsnav-rgb'}"))
    assert line == (
        f"error: run={tmp_path / 'obsnav-rgb'}: no policy.pt or checkpoint.pt there; "
        f"valid runs: {tmp_path / 'obsnav-rgbd'}, random, planner"
    )
    refused(rl_eval.run_eval, eval_config("run=random", f"out={out}", f"episodes={tmp_path / 'none.jsonl'}"))
    line = refused(rl_eval.run_eval, eval_config("run=random", f"out={out}", "device=cuda:x"))
    assert line == "error: device='cuda:x'; valid: cpu, cuda, cuda:N"
    assert not out.exists()

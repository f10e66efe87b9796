"""rl.train and rl.eval refuse settings that cannot work: exit code 2, one line on stderr naming the
valid choices, and nothing written to out."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from cli import compose
from rl import eval as rl_eval
from rl import train as rl_train
from rl.episodes import load_episodes, write
from rl.tasks import GenerationConfig, generate_objplace
from sim.config import WorldConfig
from sim.world import World

ROOT = Path(__file__).resolve().parents[1]
RES = 40


@pytest.fixture(scope="module")
def episodes_file(tmp_path_factory):
    cfg = WorldConfig()
    cfg.camera.resolution = RES
    with World(cfg) as w:
        eps = [e for e in (generate_objplace(w, "kitchen_03", 2000 + i, i, GenerationConfig()) for i in range(2)) if e]
    return write(tmp_path_factory.mktemp("eps"), "train", eps, {})


def train_config(episodes_file, out, *extra):
    args = [f"episodes={episodes_file}", f"out={out}", f"resolution={RES}", "task=objplace", "vector=sync"]
    args += ["num_envs=2", "ppo.rollout=10", "ppo.epochs=1", "max_episode_steps=15", "progress=false"]
    return OmegaConf.to_container(compose("rl_train", [*args, "torch_threads=1", *extra]), resolve=True)


def refused(cli, cfg, capsys) -> str:
    """The one line ``cli`` printed on stderr as it exited with code 2."""
    with pytest.raises(SystemExit) as exit_:
        cli(cfg)
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and err.startswith("error: ") and err.count("\n") == 1, err
    return err.strip()


def snapshot(folder: Path) -> dict:
    return {p.name: p.stat().st_mtime_ns for p in folder.rglob("*")}


def test_the_cli_refuses_an_unknown_vector_mode_in_one_line(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "rl.train", "vector=foo", f"out={out}"]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr == "error: vector='foo'; valid: sync, async\n"  # no traceback, no banner
    assert not out.exists()


@pytest.mark.parametrize(
    "override, says",
    [
        ("task=foo", "task='foo'; valid: obsnav, objplace"),
        ("model=foo", "model='foo'; valid: rgbd, rgbd_s, rgbd_k, cpca, nie, nie_no_vo, nie_alpha1, nie_alpha10"),
        ("num_envs=0", "num_envs=0; must be an integer >= 1"),
        ("checkpoint_every_s=0", "checkpoint_every_s=0; must be a number of seconds > 0"),
    ],
)
def test_train_refuses_unknown_choices(tmp_path, episodes_file, capsys, override, says):
    out = tmp_path / "run"
    assert refused(rl_train.cli, train_config(episodes_file, out, override), capsys) == f"error: {says}"
    assert not out.exists()


def test_train_refuses_a_folder_of_another_run_and_fewer_steps_than_it_holds(tmp_path, episodes_file, capsys):
    out = tmp_path / "run"
    rl_train.cli(train_config(episodes_file, out, "total_steps=40"))  # 2 updates of model rgbd
    capsys.readouterr()
    before = snapshot(out)
    line = refused(rl_train.cli, train_config(episodes_file, out, "total_steps=40", "model=cpca"), capsys)
    assert line == (
        f"error: out={out} holds a run of model=rgbd task=objplace resolution={RES}, "
        f"not model=cpca task=objplace resolution={RES}: use another out= or delete that folder"
    )
    line = refused(rl_train.cli, train_config(episodes_file, out, "total_steps=20"), capsys)
    assert line == (
        f"error: out={out} already holds 2 updates (40 steps), beyond total_steps=20: "
        "ask for total_steps>=40 to go on, or use another out="
    )
    assert snapshot(out) == before  # refused before anything was written
    rl_train.cli(train_config(episodes_file, out, "total_steps=40"))  # the same command again: already done
    assert "at update 2/2 (all of them: nothing left to train)" in capsys.readouterr().out
    assert [r["update"] for r in csv.DictReader(open(out / "metrics.csv"))] == ["1", "2"]


GOOD = {
    "task": "objplace",
    "episode_id": "e",
    "scene": "kitchen_03",
    "split": "train",
    "seed": 1,
    "agent": [1.0, 1.0, 0.0],
    "target": [2.0, 2.0],
    "objects": [["Box", 1, 1.5, 1.5, 0.0]],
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


def test_train_refuses_a_broken_episodes_file(tmp_path, capsys):
    path = write(tmp_path, "train", [], {})
    path.write_text(json.dumps(GOOD) + "\n" + json.dumps(GOOD | {"target": [2.0]}) + "\n")
    line = refused(rl_train.cli, train_config(path, tmp_path / "run"), capsys)
    assert line == f"error: {path}:2: target must be 2 numbers, not [2.0]"
    assert not (tmp_path / "run").exists()


def eval_config(*overrides):
    return OmegaConf.to_container(compose("rl_eval", list(overrides)), resolve=True)


def test_eval_refuses_an_unknown_task_or_run_naming_the_valid_ones(tmp_path, capsys):
    out = tmp_path / "random"
    line = refused(rl_eval.cli, eval_config("run=random", "task=foo", f"out={out}"), capsys)
    assert line == "error: task='foo'; valid: obsnav, objplace"
    (tmp_path / "obsnav-rgbd").mkdir()
    (tmp_path / "obsnav-rgbd" / "policy.pt").touch()
    line = refused(rl_eval.cli, eval_config(f"run={tmp_path / 'obsnav-rgb'}"), capsys)
    assert line == (
        f"error: run={tmp_path / 'obsnav-rgb'}: no policy.pt or checkpoint.pt there; "
        f"valid runs: {tmp_path / 'obsnav-rgbd'}, random"
    )
    refused(rl_eval.cli, eval_config("run=random", f"out={out}", f"episodes={tmp_path / 'none.jsonl'}"), capsys)
    assert not out.exists()

"""rl.train stopped and rerun: checkpoints come early and often enough, and metrics.csv and the
TensorBoard events hold each update exactly once."""

import csv

import pytest
import torch
from omegaconf import OmegaConf

import rl.train
from cli import compose
from rl.run_log import METRICS_COLUMNS, open_metrics
from rl.train import train

RES = 40


def config(episodes_file, out, **overrides):
    """Updates of 20 steps (2 envs x 10) at 40 px."""
    args = [f"episodes={episodes_file}", f"out={out}", f"resolution={RES}", "task=objplace", "vector=sync"]
    args += ["num_envs=2", "ppo.rollout=10", "ppo.epochs=1", "max_episode_steps=15", "progress=false"]
    args += ["torch_threads=1"] + [f"{k}={v}" for k, v in overrides.items()]
    return OmegaConf.to_container(compose("rl_train", args), resolve=True)


def updates(out):
    return [int(r["update"]) for r in csv.DictReader(open(out / "metrics.csv"))]


def stop_in_update(monkeypatch, k):
    """Make the k-th PPO update of this process raise, as a kill would stop the run there."""
    calls, real = [], rl.train.update

    def update(*args):
        calls.append(1)
        if len(calls) == k:
            raise KeyboardInterrupt
        return real(*args)

    monkeypatch.setattr(rl.train, "update", update)


@pytest.mark.parametrize(
    "every, every_s, saved",
    [(2, 3600, 2), (20, 3600, 1), (20, 1e-6, 3)],
    ids=["every-2-updates", "early-one-of-a-short-run", "by-wall-time"],
)
def test_a_stopped_run_resumes_with_each_update_once(
    tmp_path, episodes_file, monkeypatch, capsys, every, every_s, saved
):
    out = tmp_path / "run"
    cfg = config(episodes_file, out, total_steps=80, checkpoint_every=every, checkpoint_every_s=every_s)
    stop_in_update(monkeypatch, 4)
    with pytest.raises(KeyboardInterrupt):
        train(cfg)
    assert torch.load(out / "checkpoint.pt", weights_only=False)["training"]["update"] == saved
    assert updates(out) == [1, 2, 3]  # update 3 logged, maybe after the checkpoint
    monkeypatch.undo()
    train(cfg)
    assert f"resumed {out} at update {saved}/4" in capsys.readouterr().out
    assert updates(out) == [1, 2, 3, 4]
    assert [int(r["global_step"]) for r in csv.DictReader(open(out / "metrics.csv"))] == [20, 40, 60, 80]
    if every == 2:  # TensorBoard hides what the stopped run logged after its checkpoint
        from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

        events = EventAccumulator(str(out / "tensorboard"))
        events.Reload()
        assert [e.step for e in events.Scalars("train/success")] == [20, 40, 60, 80]


def test_without_a_checkpoint_old_metrics_are_kept_aside_not_appended_to(tmp_path, episodes_file, capsys):
    out = tmp_path / "run"
    out.mkdir()
    old = ",".join(METRICS_COLUMNS) + "\n" + "1,20" + ",0" * (len(METRICS_COLUMNS) - 2) + "\n"
    (out / "metrics.csv").write_text(old)  # a run stopped before its first checkpoint
    train(config(episodes_file, out, total_steps=20))
    assert "no checkpoint to resume from" in capsys.readouterr().out
    assert (out / "metrics.before-restart.csv").read_text() == old
    assert updates(out) == [1]


def test_resuming_drops_rows_past_the_checkpoint_and_repeats(tmp_path):
    path = tmp_path / "metrics.csv"
    row = ["0"] * (len(METRICS_COLUMNS) - 1)
    with open(path, "w", newline="") as f:  # an older rl.train appended 2-3 again after resuming at 1
        csv.writer(f).writerows([METRICS_COLUMNS, *[[str(u), *row] for u in (1, 2, 3, 2, 3)], ["4", "80"]])
    f, writer = open_metrics(path, resumed_at=3)
    writer.writerow([4, *row])
    f.close()
    assert updates(tmp_path) == [1, 2, 3, 4]

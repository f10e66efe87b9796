"""The End term (ppo.end_imitation): the paper's code's YesNoImitation, a per-step binary cross-entropy
on p(End) against whether End would succeed there; by hand, in the env, and off changes nothing."""

import math

import numpy as np
import pytest
import torch
from test_rl_recipe import train_config

from cli import compose
from rl.env import InteractiveNavEnv
from rl.ppo import PPOConfig, end_imitation_loss
from rl.train import setup, train
from sim.actions import Action


def test_the_end_term_on_a_hand_made_batch():
    logits = torch.zeros(3, 10)
    logits[0, Action.End] = math.log(9.0)  # p(End) = 9 / (9 + 9) = 0.5
    logits[1, Action.End] = math.log(27.0)  # p(End) = 27 / 36 = 0.75
    logits[2, Action.MoveAhead] = math.log(10.0)  # p(End) = 1 / 19
    target = torch.tensor([1.0, 0.0, 0.0])
    want = -(math.log(0.5) + math.log(0.25) + math.log(18 / 19)) / 3
    assert end_imitation_loss(logits, target).item() == pytest.approx(want, rel=1e-6)
    # one step, End succeeding there: -log p(End)
    assert end_imitation_loss(logits[1:2], torch.ones(1)).item() == pytest.approx(-math.log(0.75), rel=1e-6)


def test_the_end_term_is_finite_where_p_end_rounds_to_0_or_1():
    logits = torch.zeros(2, 10)
    logits[0, Action.End], logits[1, Action.End] = 200.0, -200.0
    loss = end_imitation_loss(logits, torch.tensor([0.0, 1.0]))
    assert loss.item() == pytest.approx(200.0, rel=1e-4)  # (200 - log 9 + 200 + log 9) / 2
    assert torch.isfinite(loss)


def test_ppo_paper_turns_it_on_for_objplace_only_and_the_run_records_the_weight(tmp_path, episodes_file):
    assert compose("rl_train", ["ppo=paper"]).ppo.end_imitation is None  # the task's choice, resolved by the run
    assert compose("rl_train", []).ppo.end_imitation == 0.0
    run = setup(train_config(episodes_file, tmp_path / "run", "ppo=paper"))
    assert run.cfg.ppo.end_imitation == 1.0  # ObjPlace: the paper's code adds YesNoImitation, weight 1
    obsnav = compose("rl_train", ["ppo=paper", "task=obsnav"])
    from rl.config import as_train_config, check_train_config

    cfg = as_train_config(obsnav)
    check_train_config(cfg)
    assert cfg.ppo.end_imitation == 0.0  # and none of its ObsNav configs


def test_a_negative_weight_is_refused():
    with pytest.raises(ValueError, match="ppo.end_imitation=-1; must be a weight >= 0"):
        PPOConfig(end_imitation=-1)


def test_the_env_says_where_end_would_succeed(episodes_file):
    env = InteractiveNavEnv("objplace", episodes_file, {"camera": {"resolution": 40}}, end_succeeds=True, shuffle=False)
    try:
        obs, _ = env.reset(options={"episode": 0})
        assert env.observation_space.contains(obs)
        far = env.tracker.euclidean_to_target() > 0.2
        assert obs["end_succeeds"] == int(not far)
        # put the object on its target: End would succeed there
        world, spec = env.world, env.spec_now
        pose = world.object_poses()[spec.target_object]
        import pybullet as pb

        body = world.objects[spec.target_object].body
        pb.resetBasePositionAndOrientation(
            body, [spec.target[0], spec.target[1], pose[2]], pose[3:].tolist(), physicsClientId=world.client
        )
        world._objects_changed()
        obs, *_ = env.step(Action.LookUp)
        assert obs["end_succeeds"] == 1
    finally:
        env.close()


def weights(out):
    return torch.load(out / "policy.pt", weights_only=False)["policy"]


def test_off_learns_what_it_learnt_before_and_on_learns_otherwise(tmp_path, episodes_file):
    """Weight 0 is the recipe before the term: the same weights whether or not the envs also report
    end_succeeds (the off path never reads it); weight 1 changes what is learnt, and logs its loss."""
    off = train_config(episodes_file, tmp_path / "off", "total_steps=40", "ppo.end_imitation=0")
    train(off)
    on = train_config(episodes_file, tmp_path / "on", "total_steps=40", "ppo.end_imitation=1")
    train(on)
    a, b = weights(tmp_path / "off"), weights(tmp_path / "on")
    assert any(not torch.equal(a[k], b[k]) for k in a)
    import csv

    rows = list(csv.DictReader(open(tmp_path / "on" / "metrics.csv")))
    assert all(float(r["end_loss"]) > 0 for r in rows)
    assert all(r["end_loss"] == "" for r in csv.DictReader(open(tmp_path / "off" / "metrics.csv")))


def test_with_weight_0_the_end_succeeds_observation_changes_nothing(tmp_path, episodes_file, monkeypatch):
    import rl.train as rl_train

    cfg = train_config(episodes_file, tmp_path / "plain", "total_steps=40")
    train(cfg)
    seen = []

    class Flagged(InteractiveNavEnv):  # the envs also report end_succeeds
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **(kwargs | {"end_succeeds": True}))

        def _observation(self, visible=None):
            obs = super()._observation(visible)
            seen.append(obs["end_succeeds"])
            return obs

    monkeypatch.setattr(rl_train, "InteractiveNavEnv", Flagged)
    train(train_config(episodes_file, tmp_path / "flag", "total_steps=40"))
    assert len(seen) >= 40
    a, b = weights(tmp_path / "plain"), weights(tmp_path / "flag")
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert np.isfinite(float(next(iter(a.values())).float().sum()))

"""ppo=paper, each departure from the old recipe a setting of its own, by hand; a fixed lr horizon makes
a long run's first updates a short run's; eval_at keeps the policy at each rung, rl.eval tests it."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import RL_RES
from omegaconf import OmegaConf

from cli import compose
from nie_models import zoo
from nie_models.nie import nie_loss
from rl.eval import run_eval
from rl.ppo import PPOConfig, advantages, value_loss
from rl.rollout import Rollout
from rl.suite import needed_inputs
from rl.train import setup, train
from sim.catalog import NUM_CATEGORIES


def train_config(episodes_file, out, *extra):
    args = [f"episodes={episodes_file}", f"out={out}", f"resolution={RL_RES}", "task=objplace", "vector=sync"]
    args += ["num_envs=2", "ppo.rollout=10", "ppo.epochs=1", "max_episode_steps=15", "progress=false"]
    return OmegaConf.to_container(compose("rl_train", [*args, "torch_threads=1", *extra]), resolve=True)


def test_ppo_paper_sets_the_papers_code_where_it_differs_and_default_keeps_the_old_recipe():
    paper = compose("rl_train", ["ppo=paper"]).ppo
    old = compose("rl_train", []).ppo
    assert (paper.adam_eps, paper.lr_horizon, paper.advantage_norm) == (1e-8, 10_000_000, "rollout")
    assert (paper.value_clip, paper.nie_average, paper.num_minibatches) == (0.1, "transition", 1)
    assert (old.adam_eps, old.lr_horizon, old.advantage_norm) == (1e-5, None, "minibatch")
    assert (old.value_clip, old.nie_average, old.num_minibatches) == (None, "slot", 2)
    for key in ("rollout", "epochs", "clip", "value_coef", "entropy_coef", "lr", "gamma", "gae_lambda"):
        assert paper[key] == old[key], key


def test_adam_eps_reaches_the_optimizer(tmp_path, episodes_file):
    run = setup(train_config(episodes_file, tmp_path / "run", "ppo=paper"))
    assert run.optimizer.param_groups[0]["eps"] == 1e-8


@pytest.mark.parametrize(
    "bad, says",
    [
        ({"advantage_norm": "batch"}, "ppo.advantage_norm='batch'; valid: minibatch, rollout"),
        ({"nie_average": "object"}, "ppo.nie_average='object'; valid: slot, transition"),
        ({"lr_horizon": 0}, "ppo.lr_horizon=0; must be a number of env steps >= 1"),
        ({"value_clip": 0.0}, "ppo.value_clip=0.0; must be > 0"),
    ],
)
def test_a_bad_recipe_setting_is_named(bad, says):
    with pytest.raises(ValueError, match=says.replace("(", r"\(").replace(")", r"\)")):
        PPOConfig(**bad)


def test_rollout_advantage_norm_normalises_over_the_whole_rollout_after_the_returns():
    rollout = Rollout(5, {"x": torch.zeros(3, 1)}, torch.zeros(1, 3, 2))
    torch.manual_seed(0)
    rollout.rewards, rollout.values = torch.randn(5, 3), torch.randn(5, 3)
    raw = Rollout(5, {"x": torch.zeros(3, 1)}, torch.zeros(1, 3, 2))
    raw.rewards, raw.values = rollout.rewards, rollout.values
    advantages(raw, PPOConfig())
    advantages(rollout, PPOConfig(advantage_norm="rollout"))
    torch.testing.assert_close(rollout.returns, raw.returns)  # from the raw advantages
    torch.testing.assert_close(rollout.adv, (raw.adv - raw.adv.mean()) / (raw.adv.std() + 1e-8))
    assert float(rollout.adv.mean()) == pytest.approx(0, abs=1e-6) and float(rollout.adv.std()) == pytest.approx(1)


def test_clipped_value_loss_by_hand():
    values, old, returns = torch.tensor([1.0, 0.0, 2.0]), torch.tensor([0.5, 0.5, 2.0]), torch.tensor([3.0, 0.4, 1.0])
    # unclipped: 0.5 * mean(4, 0.16, 1)
    assert float(value_loss(values, old, returns, None)) == pytest.approx(0.5 * (4 + 0.16 + 1) / 3)
    # clip 0.1: the values moved at most 0.1 from the rollout's: 0.6, 0.4, 2.0; the larger squared error of
    # each: max(4, (0.6 - 3)^2 = 5.76), max(0.16, 0), max(1, 1): a value moved far gains nothing
    assert float(value_loss(values, old, returns, 0.1)) == pytest.approx(0.5 * (5.76 + 0.16 + 1) / 3)


def test_nie_average_per_transition_counts_transitions_without_objects_as_zero():
    b, k = 2, 8
    predicted = torch.zeros(b, NUM_CATEGORIES, 10, k, 3)
    target = torch.zeros(b, NUM_CATEGORIES, k, 3)
    target[0, 0] = 1.0  # transition 0: slot 0 off by 1 per coordinate, slot 1 exact
    target[0, 1] = 0.0
    mask = torch.zeros(b, NUM_CATEGORIES)
    mask[0, :2] = 1  # transition 1 observes no object
    action = torch.zeros(b, dtype=torch.long)  # MoveAhead: every observed slot counts
    pushed = torch.full((b,), -1)
    slot, n = nie_loss(predicted, target, mask, action, pushed)
    per_transition, _ = nie_loss(predicted, target, mask, action, pushed, average="transition")
    assert int(n) == 2
    assert float(slot) == pytest.approx(0.5)  # (1 + 0) / 2 slots
    assert float(per_transition) == pytest.approx(0.25)  # transition 0: 0.5, transition 1: 0


def metrics(out):
    return [
        {k: r[k] for k in ("lr", "policy_loss", "value_loss", "entropy")}
        for r in csv.DictReader(open(out / "metrics.csv"))
    ]


def test_a_fixed_lr_horizon_makes_a_long_runs_first_updates_a_short_runs(tmp_path, episodes_file):
    for steps in (40, 80):
        train(train_config(episodes_file, tmp_path / f"paper{steps}", "ppo=paper", f"total_steps={steps}"))
        train(train_config(episodes_file, tmp_path / f"old{steps}", f"total_steps={steps}"))
    assert metrics(tmp_path / "paper80")[:2] == metrics(tmp_path / "paper40")
    assert float(metrics(tmp_path / "paper80")[1]["lr"]) == pytest.approx(3e-4 * (1 - 20 / 10_000_000))
    # the old recipe decays over each run's own length: the same updates get other learning rates
    assert metrics(tmp_path / "old80")[1]["lr"] != metrics(tmp_path / "old40")[1]["lr"]


def test_eval_at_keeps_the_policy_of_each_rung_and_rl_eval_tests_it(tmp_path, episodes_file):
    out = tmp_path / "run"
    train(train_config(episodes_file, out, "total_steps=80", "eval_at=[20,50]"))  # updates of 20 steps
    kept = {r: torch.load(out / "rungs" / f"step{r}.pt", weights_only=False) for r in (20, 50)}
    assert [kept[r]["training"]["global_step"] for r in (20, 50)] == [20, 60]  # the first update reaching it
    final_blob = torch.load(out / "policy.pt", weights_only=False)
    final = final_blob["policy"]
    # each kept policy says how long the training took to reach it
    assert 0 < kept[20]["wall"]["train_s"] < kept[50]["wall"]["train_s"] <= final_blob["wall"]["train_s"]
    assert any(not torch.equal(kept[20]["policy"][k], v) for k, v in final.items())
    test = Path(episodes_file).with_name("test.jsonl")
    cfg = OmegaConf.to_container(compose("rl_eval", [f"run={out}", f"episodes={test}", "count=2"]))
    cfg |= {"videos": 0, "max_episode_steps": 15, "rung": 50}
    result, path = run_eval(cfg)
    assert path == out / "eval_test_step50.json" and json.loads(path.read_text())["rung"] == 50
    with pytest.raises(FileNotFoundError, match=r"rung=30: .* kept no policy at 30 steps \(kept: \[20, 50\]\)"):
        run_eval(cfg | {"rung": 30})
    with pytest.raises(ValueError, match=r"eval_at=\[100\]; must be env steps in 1..total_steps=80"):
        setup(train_config(episodes_file, tmp_path / "other", "total_steps=80", "eval_at=[100]"))


def test_a_suite_part_prepares_only_the_inputs_its_runs_name():
    suite = {
        "train": ["episodes=e/train.jsonl"],
        "eval": ["episodes=e/test.jsonl"],
        "methods": {"rgbd": [], "nie": ["+nie=pretrained", "nie.checkpoint=ck/nie.pt"], "seg": []},
        "learned_seg": ["seg"],
        "segmenter": "ck/seg.pt",
        "prepare": {p: [] for p in ("e/train.jsonl", "e/test.jsonl", "ck/nie.pt", "ck/seg.pt", "unused.pt")},
    }
    assert needed_inputs(suite, [("rgbd", 0)]) == ["e/train.jsonl", "e/test.jsonl"]
    assert needed_inputs(suite, [("nie", 1), ("seg", 0)]) == ["e/train.jsonl", "e/test.jsonl", "ck/nie.pt", "ck/seg.pt"]
    assert np.all([p in suite["prepare"] for p in needed_inputs(suite, [("random", 0)])])


def test_diagnostics_are_logged_and_drawn_without_changing_what_is_learnt(tmp_path, episodes_file):
    for every in (1, 0):
        cfg = train_config(episodes_file, tmp_path / f"d{every}", "+nie=scratch", "total_steps=60")
        train(cfg | {"diagnostics_every": every})
    rows = list(csv.DictReader(open(tmp_path / "d1" / "metrics.csv")))
    for column in ("ppo_grad_encoder", "nie_grad_encoder", "ppo_grad_engine", "nie_grad_engine", "adam_eps_share"):
        assert all(float(r[column]) >= 0 for r in rows), column
    assert all(-1 <= float(r["grad_cosine_encoder"]) <= 1 for r in rows)
    assert all(0 < float(r["clip_factor"]) <= 1 and float(r["grad_norm"]) > 0 for r in rows)
    assert all(0 <= float(r["object_share"]) <= 1 for r in rows)
    # diagnostics_every=0: the per-term gradients are never computed, and the weights are the same
    assert all(r["ppo_grad_encoder"] == "" for r in csv.DictReader(open(tmp_path / "d0" / "metrics.csv")))
    a = torch.load(tmp_path / "d1" / "policy.pt", weights_only=False)["policy"]
    b = torch.load(tmp_path / "d0" / "policy.pt", weights_only=False)["policy"]
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert (tmp_path / "d1" / "diagnostics.png").stat().st_size > 10_000


def test_a_record_with_a_nan_is_refused_naming_the_field(tmp_path):
    from data.atomic import write_json_atomic

    with pytest.raises(ValueError, match=r"r.json: test.overall.fdt is nan, not a finite number; nothing was written"):
        write_json_atomic(tmp_path / "r.json", {"test": {"overall": {"fdt": float("nan")}}})
    assert not (tmp_path / "r.json").exists()


def test_a_detached_summary_lets_only_l_nie_train_the_engine():
    torch.manual_seed(0)
    for model, reaches in (("nie", True), ("nie_detached", False)):
        policy = zoo.build(model, "objplace", RL_RES)
        obs = fake_obs(policy, 3)
        logits, value, _, _ = policy(obs, policy.initial_state(3), torch.ones(1, 3))
        (logits.sum() + value.sum()).backward()  # the PPO side only
        grads = [p.grad for p in policy.nie.parameters() if p.grad is not None and p.grad.abs().sum() > 0]
        assert bool(grads) == reaches, model


def test_an_own_encoder_keeps_l_nie_off_the_policys_encoder():
    torch.manual_seed(0)
    policy = zoo.build("nie_own_encoder", "objplace", RL_RES)
    assert policy.nie_encoder is not None
    with torch.no_grad():  # off the identity init, whose zero last layer passes no gradient back yet
        for p in policy.nie.parameters():
            p.add_(0.01 * torch.randn_like(p))
    obs = fake_obs(policy, 3)
    _, _, _, aux = policy(obs, policy.initial_state(3), torch.ones(1, 3))
    aux["nie_predicted"].abs().sum().backward()  # what L_NIE differentiates
    assert all(p.grad is None or not p.grad.any() for p in policy.encoder.parameters())
    assert any(p.grad is not None and p.grad.any() for p in policy.nie_encoder.parameters())


def fake_obs(policy, b):
    from nie_models.keypoints import NUM_KEYPOINTS

    g = torch.Generator().manual_seed(1)
    obs = {
        "rgb": torch.randint(0, 255, (b, RL_RES, RL_RES, 3), generator=g, dtype=torch.uint8),
        "depth": torch.rand(b, RL_RES, RL_RES, 1, generator=g),
        "goal": torch.rand(b, 2, generator=g),
        "category": torch.ones(b, dtype=torch.long),
        "keypoints": torch.rand(b, NUM_CATEGORIES, NUM_KEYPOINTS, 3, generator=g),
        "keypoint_mask": torch.ones(b, NUM_CATEGORIES, dtype=torch.bool),
    }
    return {k: v for k, v in obs.items() if k in policy.input_keys}


def test_a_thawed_engine_is_frozen_until_unfreeze_at_then_trained_and_resumes_exactly(tmp_path, episodes_file):
    from train_nie.module import NIEPretraining

    engine = tmp_path / "nie.pt"
    torch.manual_seed(0)
    torch.save(NIEPretraining(RL_RES).export(), engine)
    extra = ["ppo=paper", "+nie=thawed", f"nie.checkpoint={engine}", "nie.unfreeze_at=40"]
    extra += ["total_steps=80", "checkpoint_every=1"]  # a fixed lr horizon: the short run is its start
    train(train_config(episodes_file, tmp_path / "run", *extra))
    loaded = torch.load(engine, weights_only=False)
    final = torch.load(tmp_path / "run" / "policy.pt", weights_only=False)["policy"]
    engine_keys = [k for k in final if k.startswith("nie.")]
    assert any(not torch.equal(final[k], loaded["nie"][k[4:]]) for k in engine_keys)  # trained after 40
    nie_loss = [r["nie_loss"] for r in csv.DictReader(open(tmp_path / "run" / "metrics.csv"))]
    assert nie_loss[:2] == ["", ""] and all(v != "" for v in nie_loss[2:])  # L_NIE from update 3 (40 steps) on
    rung = train_config(episodes_file, tmp_path / "short", *extra[:-2], "total_steps=40", "checkpoint_every=1")
    train(rung)  # frozen all along: the engine is the loaded one
    short = torch.load(tmp_path / "short" / "policy.pt", weights_only=False)["policy"]
    assert all(torch.equal(short[k], loaded["nie"][k[4:]]) for k in engine_keys)
    again = train_config(episodes_file, tmp_path / "short", *extra)  # resumed past the thaw: the same run
    train(again)
    resumed = torch.load(tmp_path / "short" / "policy.pt", weights_only=False)["policy"]
    assert all(torch.equal(resumed[k], final[k]) for k in final)


def test_init_from_starts_a_run_from_another_runs_weights(tmp_path, episodes_file):
    first = tmp_path / "first"
    train(train_config(episodes_file, first, "total_steps=20"))
    run = setup(train_config(episodes_file, tmp_path / "next", "total_steps=20", f"init_from={first / 'policy.pt'}"))
    held = torch.load(first / "policy.pt", weights_only=False)["policy"]
    assert all(torch.equal(v, held[k]) for k, v in run.policy.state_dict().items())
    from cli import UsageError

    with pytest.raises(UsageError, match=r"init_from=.* holds another model \(.*nie=False there, True here"):
        setup(train_config(episodes_file, tmp_path / "n2", "+nie=scratch", f"init_from={first / 'policy.pt'}"))

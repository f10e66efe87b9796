"""PPO's numbers: GAE by hand (a truncated and a terminated step), the update's losses on a fixed
batch as the code before the refactor of issue 10 gave them, and bf16 autocast."""

import numpy as np
import pytest
import torch

from nie_models import zoo
from rl.ppo import PPOConfig, advantages, gae, update
from rl.rollout import Rollout
from sim.actions import PUSH_DIRECTIONS

RES, T, N = 40, 6, 4


def test_gae_by_hand_with_a_truncated_and_a_terminated_step():
    """One env, 4 steps: the episode is truncated at t=1 (a new one starts at t=2), terminated at t=3."""
    gamma, lam = 0.9, 0.5
    rewards = torch.tensor([[1.0], [2.0], [0.5], [3.0]])
    values = torch.tensor([[0.5], [1.0], [2.0], [1.5]])
    dones = torch.tensor([[0.0], [1.0], [0.0], [1.0]])
    final_values = torch.tensor([[0.0], [4.0], [0.0], [0.0]])  # V(final obs) at the truncation only
    next_value = torch.tensor([7.0])  # after a termination: never used
    adv, returns = gae(rewards, values, dones, final_values, next_value, gamma, lam)
    # t=3 terminated: delta = r - V = 3 - 1.5 (no bootstrap)
    d3 = 1.5
    # t=2 goes on to t=3 of the same episode: delta = 0.5 + 0.9 * 1.5 - 2 = -0.15; A = d2 + 0.9 * 0.5 * A3
    d2 = -0.15
    a2 = d2 + 0.45 * d3
    # t=1 truncated: bootstrap from V(final obs) = 4, not from V(t=2) of the next episode, and A(t=2) not carried
    d1 = 2.0 + 0.9 * 4.0 - 1.0
    # t=0: delta = 1 + 0.9 * 1 - 0.5; A = d0 + 0.45 * A1
    d0 = 1.0 + 0.9 * 1.0 - 0.5
    a0 = d0 + 0.45 * d1
    expected = torch.tensor([[a0], [d1], [a2], [d3]])
    torch.testing.assert_close(adv, expected, rtol=0, atol=1e-6)
    torch.testing.assert_close(returns, expected + values, rtol=0, atol=1e-6)
    # the bug this replaces: a truncation bootstrapped like a termination (from nothing)
    as_terminated, _ = gae(rewards, values, dones, torch.zeros_like(final_values), next_value, gamma, lam)
    assert as_terminated[1, 0] == pytest.approx(1.0) and adv[1, 0] == pytest.approx(4.6)


def raw_batch(task: str, seed: int = 0) -> dict:
    """A seeded batch of T steps of N envs, made without rl code (so it is the same before and after)."""
    g = torch.Generator().manual_seed(seed)
    obs = {
        "rgb": torch.randint(0, 256, (T, N, RES, RES, 3), generator=g, dtype=torch.uint8),
        "depth": torch.rand(T, N, RES, RES, 1, generator=g) * 5,
        "goal": torch.rand(T, N, 2, generator=g),
        "segmentation": torch.randint(0, 21, (T, N, RES, RES), generator=g, dtype=torch.uint8),
        "keypoints": torch.randn(T, N, 20, 8, 3, generator=g),
        "keypoint_mask": (torch.rand(T, N, 20, generator=g) > 0.6).to(torch.int8),
    }
    if task == "objplace":
        obs["category"] = torch.randint(1, 21, (T, N), generator=g)
    starts = torch.zeros(T, N)
    starts[0] = 1.0
    starts[3, 1] = starts[2, 2] = 1.0
    actions = torch.randint(0, 10, (T, N), generator=g)
    actions[1] = torch.tensor([int(a) for a in PUSH_DIRECTIONS])
    is_push = torch.isin(actions, torch.tensor([int(a) for a in PUSH_DIRECTIONS]))
    pushed = torch.where(is_push, torch.randint(-1, 20, (T, N), generator=g), -1)
    return {
        "obs": obs,
        "starts": starts,
        "actions": actions,
        "logprobs": torch.log(torch.tensor(0.1)) + 0.1 * torch.randn(T, N, generator=g),
        "values": torch.randn(T, N, generator=g),
        "rewards": torch.randn(T, N, generator=g),
        "next_value": torch.randn(N, generator=g),
        "next_start": torch.tensor([0.0, 1.0, 0.0, 0.0]),
        "h0": torch.randn(1, N, 512, generator=g) * 0.1,
        "nie_target": torch.randn(T, N, 20, 8, 3, generator=g),
        "nie_pushed": pushed,
    }


def fixed_rollout(policy, task: str) -> Rollout:
    b = raw_batch(task)
    frozen = policy.nie_frozen
    roll = Rollout(T, {k: v[0] for k, v in b["obs"].items()}, b["h0"], policy.nie.out_dim if frozen else 0, True)
    roll.obs = {k: v.clone() for k, v in b["obs"].items()}
    roll.starts, roll.actions, roll.logprobs = b["starts"], b["actions"], b["logprobs"]
    roll.values, roll.rewards, roll.next_value = b["values"], b["rewards"], b["next_value"]
    roll.dones = torch.cat([b["starts"][1:], b["next_start"][None]])  # ended at t = a start at t + 1
    roll.nie_target, roll.nie_pushed = b["nie_target"], b["nie_pushed"]
    if frozen:  # the frozen engine's features, as collect_rollout keeps them
        with torch.no_grad():
            _, aux = policy.features({k: v.reshape(T * N, *v.shape[2:]) for k, v in roll.obs.items()})
        roll.nie_features = aux["nie_summary"].reshape(T, N, -1)
    return roll


# update()'s mean losses on the fixed batch, recorded with the code before the refactor (commit 0fe6fe7):
# PPOConfig(epochs=2, num_minibatches=2), Adam(lr=3e-4, eps=1e-5), rng default_rng(0), no truncation.
BEFORE = {
    ("rgbd", "obsnav", False): {
        "adv_sum": 14.580970764160156,
        "returns_sum": 19.186054229736328,
        "policy": -0.032693559769541025,
        "value": 0.6729009225964546,
        "entropy": 2.302557587623596,
        "total": 0.28073133155703545,
        "clipfrac": 0.3541666604578495,
        "approx_kl": 0.004536469525191933,
    },
    ("rgbd_s", "objplace", False): {
        "adv_sum": 20.413753509521484,
        "returns_sum": 26.08113670349121,
        "policy": -0.022343903314322233,
        "value": 1.1500484123826027,
        "entropy": 2.302543878555298,
        "total": 0.5296548679471016,
        "clipfrac": 0.3333333358168602,
        "approx_kl": 0.003797596145886928,
    },
    ("cpca", "obsnav", False): {
        "adv_sum": 14.580970764160156,
        "returns_sum": 19.186054229736328,
        "policy": -0.03269391180947423,
        "value": 0.6729887947440147,
        "entropy": 2.3025577068328857,
        "cpca": 2.1971983909606934,
        "total": 2.4779732823371887,
        "clipfrac": 0.3541666604578495,
        "approx_kl": 0.004536501714028418,
    },
    ("nie", "obsnav", False): {
        "adv_sum": 14.580970764160156,
        "returns_sum": 19.186054229736328,
        "policy": -0.03322694217786193,
        "value": 0.5694616809487343,
        "entropy": 2.302543878555298,
        "nie": 1.1279851496219635,
        "total": 3.612433910369873,
        "clipfrac": 0.3541666604578495,
        "approx_kl": 0.004582509689498693,
    },
    ("nie_no_vo", "objplace", False): {
        "adv_sum": 20.413753509521484,
        "returns_sum": 26.08113670349121,
        "policy": -0.02233745763078332,
        "value": 1.1314555630087852,
        "entropy": 2.3025456070899963,
        "nie": 1.0948748290538788,
        "total": 3.804989457130432,
        "clipfrac": 0.3333333358168602,
        "approx_kl": 0.003781876672292128,
    },
    ("nie", "objplace", True): {
        "adv_sum": 20.413753509521484,
        "returns_sum": 26.08113670349121,
        "policy": -0.022361529525369406,
        "value": 1.0906402245163918,
        "entropy": 2.3025447130203247,
        "total": 0.4999331459403038,
        "clipfrac": 0.3333333358168602,
        "approx_kl": 0.0037612082378473133,
    },
}


def policy_for(model: str, task: str, frozen: bool):
    torch.manual_seed(0)
    policy = zoo.build(model, task, RES)
    if frozen:
        policy.nie.requires_grad_(False)
    return policy


@pytest.mark.parametrize("model, task, frozen", list(BEFORE), ids=["-".join(map(str, k)) for k in BEFORE])
def test_the_update_gives_the_losses_it_gave_before_the_refactor(model, task, frozen):
    policy = policy_for(model, task, frozen)
    roll = fixed_rollout(policy, task)
    cfg = PPOConfig(epochs=2, num_minibatches=2)
    advantages(roll, cfg)
    optimizer = torch.optim.Adam([p for p in policy.parameters() if p.requires_grad], lr=cfg.lr, eps=1e-5)
    stats = update(policy, optimizer, roll, cfg, np.random.default_rng(0))
    before = BEFORE[(model, task, frozen)]
    assert float(roll.adv.sum()) == pytest.approx(before["adv_sum"], rel=1e-6)
    assert float(roll.returns.sum()) == pytest.approx(before["returns_sum"], rel=1e-6)
    assert set(stats) == set(before) - {"adv_sum", "returns_sum"} | {"grad_norm", "clip_factor"}
    for key, value in before.items():
        if key in stats:
            assert stats[key] == pytest.approx(value, abs=1e-6), key


def test_bf16_autocast_runs_the_update_close_to_float32():
    """amp=bf16 changes the numbers a little (bfloat16 keeps 8 bits of mantissa), not the outcome."""
    results = {}
    for amp in ("none", "bf16"):
        policy = policy_for("nie", "objplace", False)
        roll = fixed_rollout(policy, "objplace")
        cfg = PPOConfig(epochs=1, num_minibatches=2)
        advantages(roll, cfg)
        optimizer = torch.optim.Adam(policy.parameters(), lr=cfg.lr, eps=1e-5)
        results[amp] = update(policy, optimizer, roll, cfg, np.random.default_rng(0), amp=amp)
        assert all(p.dtype == torch.float32 for p in policy.parameters())  # the weights stay float32
    for key in ("value", "entropy", "nie"):
        assert results["bf16"][key] == pytest.approx(results["none"][key], rel=0.05), key
    assert results["bf16"]["value"] != results["none"]["value"]  # it did run in bfloat16

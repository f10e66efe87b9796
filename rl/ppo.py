"""Recurrent PPO, CleanRL-style: a rollout buffer, GAE, and the update.

Sequences stay whole: a minibatch is a group of environments with all their
T steps, replayed through the GRU from the state it had at the start of the
rollout, with the memory reset wherever an episode started. The NIE loss
(alpha * L_NIE) and the CPC|A loss join the PPO loss when the model has them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.distributed as dist
from torch.distributions import Categorical

from nie_models.nie import nie_loss
from nie_models.policy import ActorCritic


@dataclass
class PPOConfig:
    rollout: int = 30
    epochs: int = 3
    num_minibatches: int = 2
    clip: float = 0.1
    value_coef: float = 0.5
    entropy_coef: float = 0.01
    lr: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    max_grad_norm: float = 0.5


def to_tensors(obs: dict) -> dict:
    return {k: torch.as_tensor(np.asarray(v)) for k, v in obs.items()}


class Rollout:
    """T steps of N environments."""

    def __init__(self, T: int, N: int, obs: dict, hidden: int):
        self.T, self.N = T, N
        self.obs = {k: torch.zeros((T, N, *v.shape[1:]), dtype=v.dtype) for k, v in obs.items()}
        self.actions = torch.zeros(T, N, dtype=torch.long)
        self.logprobs = torch.zeros(T, N)
        self.rewards = torch.zeros(T, N)
        self.starts = torch.zeros(T, N)
        self.values = torch.zeros(T, N)
        self.nie_target = None
        self.h0 = torch.zeros(1, N, hidden)

    def add(self, t: int, obs: dict, start, action, logprob, value, reward) -> None:
        for k, v in obs.items():
            self.obs[k][t] = v
        self.starts[t] = start
        self.actions[t], self.logprobs[t], self.values[t], self.rewards[t] = action, logprob, value, reward

    def add_nie(self, t: int, target: np.ndarray, pushed: np.ndarray) -> None:
        if self.nie_target is None:
            self.nie_target = torch.zeros(self.T, self.N, *target.shape[1:])
            self.nie_pushed = torch.full((self.T, self.N), -1, dtype=torch.long)
        self.nie_target[t] = torch.as_tensor(target)
        self.nie_pushed[t] = torch.as_tensor(pushed)

    def advantages(self, next_value: torch.Tensor, next_start: torch.Tensor, gamma: float, lam: float):
        """GAE; an episode start at t+1 cuts the bootstrap from t."""
        adv = torch.zeros(self.T, self.N)
        last = torch.zeros(self.N)
        for t in reversed(range(self.T)):
            nonterminal = 1.0 - (next_start if t == self.T - 1 else self.starts[t + 1])
            next_v = next_value if t == self.T - 1 else self.values[t + 1]
            delta = self.rewards[t] + gamma * next_v * nonterminal - self.values[t]
            last = delta + gamma * lam * nonterminal * last
            adv[t] = last
        self.adv, self.returns = adv, adv + self.values
        return adv


def minibatch(rollout: Rollout, envs: torch.Tensor) -> dict:
    """The whole sequences of some environments, flattened time-major to (T*b, ...)."""

    def flat(x):
        return x[:, envs].reshape(-1, *x.shape[2:])

    mb = {
        "obs": {k: flat(v) for k, v in rollout.obs.items()},
        "starts": rollout.starts[:, envs],
        "h0": rollout.h0[:, envs],
        "actions": flat(rollout.actions),
        "logprobs": flat(rollout.logprobs),
        "adv": flat(rollout.adv),
        "returns": flat(rollout.returns),
    }
    if rollout.nie_target is not None:
        mb["nie_target"], mb["nie_pushed"] = flat(rollout.nie_target), flat(rollout.nie_pushed)
    return mb


def losses(model: ActorCritic, mb: dict, cfg: PPOConfig) -> dict:
    logits, values, _, aux = model(mb["obs"], mb["h0"], mb["starts"])
    dist_ = Categorical(logits=logits)
    logprob = dist_.log_prob(mb["actions"])
    ratio = (logprob - mb["logprobs"]).exp()
    adv = mb["adv"]
    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    policy = torch.max(-adv * ratio, -adv * ratio.clamp(1 - cfg.clip, 1 + cfg.clip)).mean()
    value = 0.5 * (values - mb["returns"]).pow(2).mean()
    entropy = dist_.entropy().mean()
    out = {"policy": policy, "value": value, "entropy": entropy}
    total = policy + cfg.value_coef * value - cfg.entropy_coef * entropy
    alpha = model.config.nie_alpha
    if (
        alpha > 0
        and "nie_predicted" in aux
        and "nie_target" in mb
        and any(p.requires_grad for p in model.nie.parameters())
    ):
        l_nie, _ = nie_loss(
            aux["nie_predicted"], mb["nie_target"], mb["obs"]["keypoint_mask"], mb["actions"], mb["nie_pushed"]
        )
        out["nie"] = l_nie
        total = total + alpha * l_nie
    if model.config.cpca:
        out["cpca"] = model.cpca_loss(aux, mb["actions"], mb["starts"])
        total = total + model.config.cpca_weight * out["cpca"]
    out["total"] = total
    with torch.no_grad():
        out["clipfrac"] = ((ratio - 1).abs() > cfg.clip).float().mean()
        out["approx_kl"] = ((ratio - 1) - (ratio.log())).mean()
    return out


def update(
    model: ActorCritic, optimizer: torch.optim.Optimizer, rollout: Rollout, cfg: PPOConfig, rng: np.random.Generator
) -> dict:
    """Epochs of minibatch updates over whole sequences; returns mean losses."""
    n_mb = max(1, min(cfg.num_minibatches, rollout.N))
    stats: dict[str, list] = {}
    params = [p for p in model.parameters() if p.requires_grad]
    for _ in range(cfg.epochs):
        for envs in np.array_split(rng.permutation(rollout.N), n_mb):
            out = losses(model, minibatch(rollout, torch.as_tensor(envs)), cfg)
            optimizer.zero_grad()
            out["total"].backward()
            if dist.is_available() and dist.is_initialized():  # decentralised PPO: average gradients
                for p in params:
                    if p.grad is not None:
                        dist.all_reduce(p.grad)
                        p.grad /= dist.get_world_size()
            torch.nn.utils.clip_grad_norm_(params, cfg.max_grad_norm)
            optimizer.step()
            for k, v in out.items():
                stats.setdefault(k, []).append(float(v.detach()))
    return {k: float(np.mean(v)) for k, v in stats.items()}

"""Collecting a rollout: T steps of N environments into a buffer on the learner's device.

Vector envs run in ``AutoresetMode.SAME_STEP``: where an episode ended, the
observation returned is the next episode's first and the ended one's last is
in ``infos["final_obs"]``. That final observation is what the NIE's ground
truth of the step is computed from, and, for an episode cut by the step limit
(truncated, not terminated), what GAE bootstraps from: V(final observation).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch
from torch.distributions import Categorical

from nie_models.keypoints import NUM_KEYPOINTS
from nie_models.policy import ActorCritic
from rl.nie_inputs import add_keypoints, nie_targets, pushed_slots
from sim.catalog import NUM_CATEGORIES


def to_tensors(obs: dict, device: torch.device | str = "cpu") -> dict:
    return {k: torch.as_tensor(np.asarray(v), device=device) for k, v in obs.items()}


def observe(obs: dict, device: torch.device, keypoints: bool) -> dict:
    """A batch of env observations as tensors on ``device``, with the NIE's keypoints when it has one."""
    tensors = to_tensors(obs, device)
    return add_keypoints(tensors) if keypoints else tensors


@dataclass
class Carry:
    """What one rollout hands the next."""

    obs: dict  # the envs' current observations, tensors on the learner's device
    state: torch.Tensor  # the GRU state (1, N, H)
    starts: torch.Tensor  # (N,) 1 where obs is the first of an episode


def reset(envs: gym.vector.VectorEnv, seed: int, policy: ActorCritic, device: torch.device) -> Carry:
    obs, _ = envs.reset(seed=seed)
    n = envs.num_envs
    return Carry(observe(obs, device, policy.nie is not None), policy.initial_state(n), torch.ones(n, device=device))


class Rollout:
    """T steps of N environments: what the PPO update reads, on the learner's device."""

    def __init__(
        self,
        steps: int,
        obs: dict,
        state: torch.Tensor,
        nie_features: int = 0,
        nie_targets: bool = False,
        end_targets: bool = False,
    ):
        """``obs``: one step of the observations to keep (N, ...); ``state``: the GRU state before the first
        step; ``nie_features``: the size of a frozen engine's output to keep (0: none); ``nie_targets``:
        keep the NIE's ground truth; ``end_targets``: keep whether End would have succeeded at each step
        (the End term's target, the env's ``end_succeeds`` observation)."""
        T, N, device = steps, state.shape[1], state.device
        self.T, self.N = T, N
        self.obs = {k: torch.zeros((T, N, *v.shape[1:]), dtype=v.dtype, device=device) for k, v in obs.items()}
        self.actions = torch.zeros(T, N, dtype=torch.long, device=device)
        self.logprobs, self.rewards, self.values = (torch.zeros(T, N, device=device) for _ in range(3))
        self.starts = torch.zeros(T, N, device=device)  # 1 where obs[t] is the first of an episode
        self.dones = torch.zeros(T, N, device=device)  # 1 where the episode ended at step t
        self.final_values = torch.zeros(T, N, device=device)  # V(final obs) where it was truncated at t
        self.h0 = state.clone()
        self.next_value = torch.zeros(N, device=device)  # V of the observation after the last step
        self.nie_features = torch.zeros(T, N, nie_features, device=device) if nie_features else None
        self.nie_target = self.nie_pushed = None
        if nie_targets:
            self.nie_target = torch.zeros(T, N, NUM_CATEGORIES, NUM_KEYPOINTS, 3, device=device)
            self.nie_pushed = torch.full((T, N), -1, dtype=torch.long, device=device)
        self.end_target = torch.zeros(T, N, device=device) if end_targets else None
        self.adv = self.returns = None  # from rl.ppo.advantages

    def add(self, t: int, obs: dict, starts, action, logprob, value, reward: np.ndarray, done: np.ndarray) -> None:
        for k, buffer in self.obs.items():
            buffer[t] = obs[k]
        self.starts[t], self.actions[t], self.logprobs[t], self.values[t] = starts, action, logprob, value
        self.rewards[t] = torch.as_tensor(reward, dtype=torch.float32)
        self.dones[t] = torch.as_tensor(done, dtype=torch.float32)


def collect_rollout(
    policy: ActorCritic, envs: gym.vector.VectorEnv, carry: Carry, steps: int, end_targets: bool = False
) -> tuple[Rollout, Carry, list[dict], float]:
    """``steps`` steps of every env, actions sampled from ``policy``; with ``end_targets``, also the
    envs' ``end_succeeds`` of each step (the End term's target).

    Returns the rollout, the carry for the next one, the metrics of the episodes
    that ended, and the seconds spent waiting on the envs.
    """
    n, device, with_nie = envs.num_envs, carry.state.device, policy.nie is not None
    kept = {k: carry.obs[k] for k in policy.input_keys}
    # the NIE's ground truth only where L_NIE trains it (not for a frozen engine, nor RGB-D-K)
    frozen_features = policy.nie.out_dim if policy.nie_frozen else 0
    rollout = Rollout(steps, kept, carry.state, frozen_features, policy.learns_nie, end_targets)
    obs, state, starts = carry.obs, carry.state, carry.starts
    ended, env_s = [], 0.0
    for t in range(steps):
        with torch.no_grad():
            logits, value, state, aux = policy(obs, state, starts[None])
        dist = Categorical(logits=logits)
        action = dist.sample()
        t_env = time.perf_counter()
        next_obs, reward, term, trunc, infos = envs.step(action.cpu().numpy())
        env_s += time.perf_counter() - t_env
        done = np.logical_or(term, trunc)
        rollout.add(t, obs, starts, action, dist.log_prob(action), value, reward, done)
        if rollout.end_target is not None:  # whether End at obs (before this action) would have succeeded
            rollout.end_target[t] = obs["end_succeeds"]
        if rollout.nie_features is not None:  # a frozen engine: the update reuses its output
            rollout.nie_features[t] = aux["nie_summary"]
        next_t = observe(next_obs, device, with_nie)
        if done.any():  # keypoints of a final observation only for V(final obs): targets need its poses
            after = observe(final_observations(next_obs, infos, done), device, with_nie and trunc.any())
        else:
            after = next_t
        if rollout.nie_target is not None:
            rollout.nie_target[t] = nie_targets(obs, after)
            rollout.nie_pushed[t] = pushed_slots(step_info(infos, "pushed_category", n), device)
        if trunc.any():
            rollout.final_values[t] = truncated_values(policy, after, state, trunc)
        ended += [m for m in step_info(infos, "metrics", n) if m is not None]
        obs, starts = next_t, torch.as_tensor(done, dtype=torch.float32, device=device)
    with torch.no_grad():
        rollout.next_value = policy(obs, state, starts[None])[1]
    return rollout, Carry(obs, state, starts), ended, env_s


def final_observations(next_obs: dict, infos: dict, done: np.ndarray) -> dict:
    """What each env saw right after its action: ``next_obs``, or the final observation where the
    episode ended (``next_obs`` then holds the next episode's first)."""
    after = {k: np.array(v, copy=True) for k, v in next_obs.items()}
    for i in np.flatnonzero(done):
        for k in after:
            after[k][i] = infos["final_obs"][i][k]
    return after


def truncated_values(policy: ActorCritic, after: dict, state: torch.Tensor, truncated: np.ndarray) -> torch.Tensor:
    """(N,) V(final observation) of the envs whose episode the step limit cut; 0 for the others."""
    device = state.device
    idx = torch.as_tensor(np.flatnonzero(truncated), device=device)
    final = {k: v[idx] for k, v in after.items()}
    with torch.no_grad():  # the episode goes on from the state after its last step
        _, value, _, _ = policy(final, state[:, idx], torch.zeros(1, len(idx), device=device))
    out = torch.zeros(len(truncated), device=device)
    out[idx] = value
    return out


def step_info(infos: dict, key: str, n: int) -> list:
    """Per-env values of an info key, taking ended envs' values from final_info."""
    final = infos.get("final_info", {})
    out = [None] * n
    for i in range(n):
        if final.get(f"_{key}", np.zeros(n, bool))[i]:
            out[i] = final[key][i] if not isinstance(final[key], dict) else {k: v[i] for k, v in final[key].items()}
        elif infos.get(f"_{key}", np.zeros(n, bool))[i]:
            out[i] = infos[key][i]
    return out

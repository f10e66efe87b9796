"""What a resumed ``rl.train`` needs, besides weights and optimizer, to be the run it would have been.

A checkpoint is taken between updates. The next update then depends on the
envs (each one's episode order, position in it, generator, and the physics
state of its current episode), the carry (the observations, the GRU state and
the episode starts the next rollout begins from), every random generator the
rollout and the update draw from (torch's, numpy's, Python's; the minibatch
generator is the checkpoint's own ``rng``) and the train metrics' window of
recent episodes. :func:`capture` takes them, :func:`restore` puts them back.

An env's physics state is not saved: it is rebuilt by a fresh build of its
episode replayed with the actions taken since the reset
(``InteractiveNavEnv.replay_state``), checked by a digest of the observation.
Only rank 0's is kept: under torchrun the other ranks resume with fresh envs.
"""

from __future__ import annotations

import random

import gymnasium as gym
import numpy as np
import torch

from cli import UsageError
from rl.rollout import Carry


def capture(envs: gym.vector.VectorEnv, carry: Carry, log) -> dict:
    return {
        "envs": list(envs.get_attr("replay_state")),
        "carry": {
            "obs": {k: v.cpu() for k, v in carry.obs.items()},
            "state": carry.state.cpu(),
            "starts": carry.starts.cpu(),
        },
        "recent": list(log.recent) if log is not None else [],
        "random": {
            "torch": torch.get_rng_state(),
            "numpy": np.random.get_state(),  # noqa: NPY002 (the legacy global: whatever draws from it)
            "python": random.getstate(),
        },
    }


def restore(point: dict, envs: gym.vector.VectorEnv, log, device: torch.device) -> Carry:
    """Put the envs, the log's window and the generators back as ``capture`` found them; the carry."""
    states = point["envs"]
    if len(states) != envs.num_envs:
        raise UsageError(f"the checkpoint holds {len(states)} envs, this run has num_envs={envs.num_envs}")
    envs.set_attr("replay_state", states)
    if log is not None:
        log.recent = list(point["recent"])
    rand = point["random"]
    torch.set_rng_state(rand["torch"])
    np.random.set_state(rand["numpy"])  # noqa: NPY002
    random.setstate(rand["python"])
    c = point["carry"]
    obs = {k: v.to(device) for k, v in c["obs"].items()}
    return Carry(obs, c["state"].to(device), c["starts"].to(device))

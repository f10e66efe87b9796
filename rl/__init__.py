"""ObsNav and ObjPlace tasks, the gymnasium env, PPO, evaluation and suites.

Importing ``rl`` (or anything under it) registers the envs with gymnasium, so
``gymnasium.make("pushnav/ObsNav-v0", episodes=..., resolution=64)`` works
(or ``gymnasium.make("rl:pushnav/ObsNav-v0", ...)``, which imports ``rl``
first). The env module itself is imported only when an env is made; see
:mod:`rl.env` for the keyword arguments.

Modules: ``tasks`` (a task's settings and rewards; episodes: specs, generation),
``episode_file`` (the episode file format, read without torch), ``episodes`` (the
``rl.episodes`` command), ``env`` (the gymnasium env; it imports no torch),
``metrics`` (rewards, SR, FDT, SPL), ``nie_inputs`` (the NIE's keypoints and
ground truth from env observations, on the learner's device), ``rollout``
(the rollout buffer and ``collect_rollout``), ``ppo`` (GAE, losses, the
update), ``checkpoint`` (the one policy file format), ``run_log``
(``metrics.csv``, TensorBoard), ``plots`` (a run's figures), ``train`` / ``eval`` /
``suite`` (the commands), ``config`` (every setting's one default, devices). The
tables made of a suite's records are the report layer's (``python -m report``).
"""

import gymnasium as gym

ENV_IDS = {"obsnav": "pushnav/ObsNav-v0", "objplace": "pushnav/ObjPlace-v0"}

for _task, _id in ENV_IDS.items():
    # no TimeLimit wrapper: the env truncates at its own max_steps (500 by default)
    gym.register(
        _id, entry_point="rl.env:InteractiveNavEnv", kwargs={"task": _task, "episodes": f"episodes/{_task}/train.jsonl"}
    )

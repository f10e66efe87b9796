"""The envs through gymnasium: registration, the checkers, and the per-step info in vector envs."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from conftest import block, room
from gymnasium.utils.env_checker import check_env

from rl import ENV_IDS
from rl.env import InteractiveNavEnv
from rl.rollout import step_info
from rl.tasks import EpisodeSpec, GenerationConfig, generate_objplace, generate_obsnav
from sim.actions import Action
from sim.config import WorldConfig
from sim.world import World

RES = 40
OUTCOME = {"action_success", "action_message", "pushed_object", "pushed_category", "anomalies"}


@pytest.fixture(scope="module")
def episodes():
    cfg = WorldConfig()
    cfg.camera.resolution = RES
    with World(cfg) as w:
        obsnav = [generate_obsnav(w, "bedroom_02", 1000 + i, i, GenerationConfig()) for i in range(2)]
        objplace = [generate_objplace(w, "kitchen_03", 2000 + i, i, GenerationConfig()) for i in range(2)]
    return {"obsnav": [e for e in obsnav if e], "objplace": [e for e in objplace if e]}


@pytest.mark.parametrize("task", ["obsnav", "objplace"])
def test_registered_envs_pass_the_checkers_through_make(task, episodes):
    assert gym.spec(ENV_IDS[task]).entry_point == "rl.env:InteractiveNavEnv"
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)  # gymnasium's checkers warn: any warning fails the test
        env = gym.make(ENV_IDS[task], episodes=episodes[task], resolution=RES, render_mode="rgb_array")
        obs, _ = env.reset(seed=0)  # the passive checker checks the first reset, step and render
        env.step(env.action_space.sample())
        frame = env.render()
        check_env(env.unwrapped)  # also remakes the env from its spec for each render mode and for close
        env.close()
    assert obs["rgb"].shape == frame.shape == (RES, RES, 3)
    assert env.unwrapped.task == task


def test_make_reads_an_episodes_file(tmp_path, episodes):
    from rl.episode_file import write

    path = write(tmp_path, "val", episodes["objplace"], {})
    env = gym.make(ENV_IDS["objplace"], episodes=str(path), resolution=RES, shuffle=False)
    env.reset(seed=0)
    assert env.unwrapped.spec_now == episodes["objplace"][0]
    env.close()
    with pytest.raises(ValueError, match="render_mode='human'; valid: None, rgb_array"):
        InteractiveNavEnv("objplace", episodes["objplace"], render_mode="human")


# a corridor with a box straight ahead of the agent (as in test_rl.py)
CORRIDOR = room("corridor", width=4.0, depth=2.0, furniture=[block(1.5, 0.0, 2.0, 1.25)])
BOX_AHEAD = EpisodeSpec(
    "obsnav", "corridor-box", CORRIDOR, "train", 0, (0.625, 1.625, 0.0), (3.625, 0.375), (("Box", 1, 1.75, 1.625, 0),)
)


def corridor_env():
    return InteractiveNavEnv("obsnav", [BOX_AHEAD], resolution=RES)


def test_step_info_says_what_the_action_did():
    env = corridor_env()
    env.reset(seed=0)
    _, _, _, _, info = env.step(Action.PushAhead)
    assert OUTCOME <= set(info)
    assert info["action_success"] is True and info["action_message"] == "" and info["anomalies"] == ()
    assert info["pushed_object"] == 1 and info["pushed_category"] == "Box"
    opened = bool(info.get("path_opened"))
    for _ in range(10):  # follow the box down the corridor: the tracker's keys come along with the outcome
        while env.step(Action.MoveAhead)[4]["action_success"]:
            pass
        _, _, _, _, info = env.step(Action.PushAhead)
        opened |= bool(info.get("path_opened"))
    assert opened
    env.step(Action.RotateRight)
    env.step(Action.RotateRight)  # facing back down the empty corridor
    _, _, _, _, info = env.step(Action.PushAhead)
    assert info["action_success"] is False and info["action_message"] == "no visible object within reach"
    assert info["pushed_object"] == -1 and info["pushed_category"] == ""
    env.close()


@pytest.mark.parametrize("vector", [gym.vector.SyncVectorEnv, gym.vector.AsyncVectorEnv])
def test_step_info_stacks_in_vector_envs(vector):
    kwargs = {"context": "fork"} if vector is gym.vector.AsyncVectorEnv else {}
    envs = vector([corridor_env] * 2, autoreset_mode=gym.vector.AutoresetMode.SAME_STEP, **kwargs)
    envs.reset(seed=0)
    _, _, _, _, infos = envs.step(np.array([Action.PushAhead, Action.LookDown]))
    assert infos["action_success"].dtype == bool and infos["action_success"].tolist() == [True, True]
    assert infos["pushed_object"].tolist() == [1, -1]
    assert infos["pushed_category"].dtype == object and infos["pushed_category"].tolist() == ["Box", ""]
    _, _, _, _, infos = envs.step(np.array([Action.End, Action.LookDown]))  # env 0 ends; env 1 cannot look further down
    assert step_info(infos, "action_success", 2) == [True, False]  # env 0's from final_info, before its reset
    assert step_info(infos, "action_message", 2) == ["", "camera pitch limit reached"]
    assert [m is not None for m in step_info(infos, "metrics", 2)] == [True, False]
    envs.close()

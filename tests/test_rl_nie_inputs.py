"""The NIE's keypoints and ground truth, computed by the learner from what the env sends, equal what
the env computed itself before issue 10 (straight from the world), in a vector env as well."""

import gymnasium as gym
import numpy as np
import torch
from conftest import block, room

from nie_models.keypoints import extract_keypoints, target_keypoints
from rl.env import InteractiveNavEnv
from rl.nie_inputs import add_keypoints, nie_targets, pushed_slots
from rl.rollout import final_observations, step_info, to_tensors
from rl.tasks import EpisodeSpec
from sim.actions import Action
from sim.catalog import CATEGORIES

RES = 40
CORRIDOR = room("corridor", width=4.0, depth=2.0, furniture=[block(1.5, 0.0, 2.0, 1.25)])
BOX_AHEAD = EpisodeSpec(
    "obsnav", "corridor-box", CORRIDOR, "train", 0, (0.625, 1.625, 0.0), (3.625, 0.375), (("Box", 1, 1.75, 1.625, 0),)
)


def env_keypoints(world):
    """The env's own computation before issue 10: one view, straight from the world."""
    o, n, K = world.observe(), len(world.objects), world.intrinsics
    batch = {
        "segmentation": torch.from_numpy(o.segmentation.astype(np.int64))[None],
        "depth": torch.from_numpy(o.depth)[None, None],
        "intrinsics": torch.tensor([[K.fx, K.fy, K.cx, K.cy]], dtype=torch.float64),
        "object_id": torch.arange(1, n + 1)[None],
        "object_category": torch.tensor([[CATEGORIES.index(x.category) for x in world.objects]]),
        "object_mask": torch.ones(1, n, dtype=torch.bool),
        "visible_before": torch.from_numpy(world.visible_objects(o))[None],
        "camera_before": torch.from_numpy(world.camera_pose)[None],
        "pose_before": torch.from_numpy(world.object_poses())[None],
    }
    return extract_keypoints(batch), batch


def batch_of_one(obs: dict) -> dict:
    return to_tensors({k: np.asarray(v)[None] for k, v in obs.items()})


def test_keypoints_and_targets_equal_the_envs_own_computation():
    env = InteractiveNavEnv("obsnav", [BOX_AHEAD], resolution=RES, keypoints=True)
    obs, _ = env.reset(seed=0)
    seen = moved = False
    for action in (Action.PushAhead, Action.LookDown, Action.MoveAhead, Action.PushAhead, Action.RotateLeft):
        reference, batch = env_keypoints(env.world)
        before = add_keypoints(batch_of_one(obs))
        torch.testing.assert_close(before["keypoints"], reference["points"], rtol=0, atol=0)
        assert torch.equal(before["keypoint_mask"], reference["mask"])
        seen |= bool(reference["mask"].any())
        obs, _, _, _, info = env.step(action)
        truth = target_keypoints(
            batch
            | {
                "camera_after": torch.from_numpy(env.world.camera_pose)[None],
                "pose_after": torch.from_numpy(env.world.object_poses())[None],
            },
            reference,
        )
        torch.testing.assert_close(nie_targets(before, batch_of_one(obs)), truth, rtol=0, atol=1e-6)
        if action == Action.PushAhead and info["action_success"]:
            assert pushed_slots([info["pushed_category"]], "cpu").tolist() == [CATEGORIES.index("Box")]
            slot = CATEGORIES.index("Box")
            moved |= bool((truth[0, slot] - reference["points"][0, slot]).abs().max() > 0.05)
    assert seen and moved  # the box was seen, and a push moved it
    env.close()


def test_a_steps_ground_truth_comes_from_the_final_observation_where_the_episode_ended():
    envs = gym.vector.SyncVectorEnv(
        [lambda: InteractiveNavEnv("obsnav", [BOX_AHEAD], resolution=RES, keypoints=True)] * 2,
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
    )
    envs.reset(seed=0)
    obs, _, _, _, _ = envs.step(np.array([Action.LookDown, Action.LookDown]))
    before = add_keypoints(to_tensors(obs))
    next_obs, _, term, _, infos = envs.step(np.array([Action.RotateLeft, Action.End]))  # env 1's episode ends
    assert term.tolist() == [False, True] and step_info(infos, "pushed_category", 2) == ["", ""]
    after = to_tensors(final_observations(next_obs, infos, term))
    torch.testing.assert_close(after["camera_pose"][0], to_tensors(next_obs)["camera_pose"][0], rtol=0, atol=0)
    targets = nie_targets(before, after)
    assert before["keypoint_mask"][1].any()
    # End moves nothing: env 1's truth is where its keypoints were, seen from its final view ...
    torch.testing.assert_close(targets[1], before["keypoints"][1], rtol=0, atol=1e-5)
    # ... not from the next episode's first view, whose camera is back at the start pitch
    wrong = nie_targets(before, to_tensors(next_obs))[1]
    assert (wrong - before["keypoints"][1]).abs().max() > 0.05
    envs.close()

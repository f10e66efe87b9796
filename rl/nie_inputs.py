"""The NIE's keypoints and their ground truth from env observations, batched, on the learner's device.

The env sends what keypoints are computed from (``object_ids``, ``depth``,
``intrinsics``, object slots and poses, the camera pose; see :mod:`rl.env`);
computing them here, for all environments at once and on the policy's device,
keeps that work out of the env processes (it was most of an env step) and on
the GPU when there is one. The ground truth of a step needs the observation
after it, of the same episode: the env's final observation where one ended.
"""

from __future__ import annotations

import numpy as np
import torch

from nie_models.ego import depth_points
from nie_models.keypoints import extract_keypoints, target_keypoints
from sim.catalog import CATEGORIES

KEYPOINT_INPUTS = ("object_ids", "object_category", "object_poses", "camera_pose", "intrinsics")


def add_keypoints(obs: dict) -> dict:
    """Adds ``keypoints`` (B,20,8,3), ``keypoint_mask`` (B,20) and ``keypoint_owner`` to a batch of tensors."""
    category = obs["object_category"].long()
    b, m = category.shape
    present = category >= 0  # object_ids holds the visible objects only: present ones are all candidates
    kp = extract_keypoints(
        {
            "segmentation": obs["object_ids"],
            "depth": obs["depth"][..., 0],
            "intrinsics": obs["intrinsics"],
            "object_id": torch.arange(1, m + 1, device=category.device).expand(b, m),
            "object_category": category.clamp_min(0),
            "object_mask": present,
            "visible_before": present,
        }
    )
    obs["keypoints"], obs["keypoint_mask"], obs["keypoint_owner"] = kp["points"], kp["mask"], kp["owner"]
    return obs


def nie_targets(before: dict, after: dict) -> torch.Tensor:
    """(B,20,8,3): where the keypoints of ``before`` (with :func:`add_keypoints`) are seen in ``after``."""
    poses = {
        "camera_before": before["camera_pose"],
        "pose_before": before["object_poses"],
        "camera_after": after["camera_pose"],
        "pose_after": after["object_poses"],
    }
    kp = {"points": before["keypoints"], "mask": before["keypoint_mask"], "owner": before["keypoint_owner"]}
    return target_keypoints(poses, kp)


def pushed_slots(pushed_categories, device) -> torch.Tensor:
    """(B,) the category slot of each env's pushed object, -1 where nothing was pushed."""
    slots = [CATEGORIES.index(c) if c else -1 for c in pushed_categories]
    return torch.as_tensor(np.array(slots, dtype=np.int64), device=device)


def engine_inputs(obs: dict, encoder=None) -> dict:
    """What an engine's ``predict`` takes, from a batch of env observations as tensors (``rl.rollout.observe``
    with keypoints, or raw with the keypoint inputs): ``keypoints`` (B,20,8,3), ``mask`` (B,20), ``visual``
    (``encoder(rgb, depth)``, the engine's visual encoder; None without one) and ``camera_pose`` (B,4,4)
    world-from-camera and ``scene_points`` (B,N,3), the depth image's points in the camera frame. For a
    planner: ``nie_models.imagine.predict_after(engine, **engine_inputs(obs, enc), action=...)``."""
    if "keypoints" not in obs:
        obs = add_keypoints(dict(obs))
    visual = None
    if encoder is not None:
        visual = encoder(obs["rgb"].permute(0, 3, 1, 2), obs["depth"].permute(0, 3, 1, 2))
    return {
        "keypoints": obs["keypoints"].float(),
        "mask": obs["keypoint_mask"].bool(),
        "visual": visual,
        "camera_pose": obs["camera_pose"],
        "scene_points": depth_points(obs["depth"][..., 0], obs["intrinsics"]),
    }

"""What a policy sees of the objects at test time: ground-truth masks, or a learned segmenter's.

The paper trains with ground-truth segmentation and tests with a learned
segmenter. With ``rl.eval segmentation=learned`` the masks of every
observation come from :mod:`nie_models.segmenter` instead of the simulator:
RGB-D-S's ``segmentation`` stream, and the NIE's keypoint inputs, where each
predicted category stands for one object (the keypoints take the union mask
of a category's instances anyway). Reach, which the simulator decides per
object, is decided per pixel from depth: a pixel counts when the point it
sees is within ``reach_m`` of the agent, horizontally. The ground-truth keys
are dropped from the observation, so nothing of the simulator's objects
leaks into what the policy sees.
"""

from __future__ import annotations

import numpy as np
import torch

from nie_models.segmenter import load_segmenter, predict_categories
from sim.camera import backproject
from sim.catalog import NUM_CATEGORIES

MODES = ("ground_truth", "learned")
GROUND_TRUTH_KEYS = ("object_ids", "object_category", "object_poses")


class LearnedMasks:
    """Replaces the simulator's masks in an observation by the segmenter's, within reach."""

    def __init__(self, path: str, reach_m: float, device: torch.device):
        self.model, self.meta = load_segmenter(path, map_location=device)
        self.model.to(device)
        self.reach_m, self.device = reach_m, device

    @torch.no_grad()
    def categories(self, obs: dict, intrinsics, camera_pose: np.ndarray) -> np.ndarray:
        """(H,W) int64: 0 background, k + 1 category k, for pixels within reach only."""
        return self.categories_batch([obs], [intrinsics], [camera_pose])[0]

    @torch.no_grad()
    def categories_batch(self, observations: list[dict], intrinsics: list, camera_poses: list) -> list[np.ndarray]:
        """:meth:`categories` of several observations, with one segmenter forward for all."""
        rgb = np.stack([o["rgb"].transpose(2, 0, 1) for o in observations])
        depth = np.stack([o["depth"][..., 0] for o in observations])[:, None]
        rgb, depth = torch.from_numpy(rgb).to(self.device), torch.from_numpy(depth).to(self.device)
        cats = predict_categories(self.model, rgb, depth).cpu().numpy()
        return [self._within_reach(c, o, k, p) for c, o, k, p in zip(cats, observations, intrinsics, camera_poses)]

    def _within_reach(self, cats: np.ndarray, obs: dict, intrinsics, camera_pose: np.ndarray) -> np.ndarray:
        v, u = np.indices(cats.shape)
        points = backproject(u, v, obs["depth"][..., 0], intrinsics) @ camera_pose[:3, :3].T + camera_pose[:3, 3]
        horizontal = np.hypot(points[..., 0] - camera_pose[0, 3], points[..., 1] - camera_pose[1, 3])
        return np.where(horizontal <= self.reach_m, cats, 0)

    def __call__(self, obs: dict, intrinsics, camera_pose: np.ndarray) -> dict:
        """A copy of ``obs`` whose masks are learned; its ground-truth object keys are gone."""
        return self.batch([obs], [intrinsics], [camera_pose])[0]

    def batch(self, observations: list[dict], intrinsics: list, camera_poses: list) -> list[dict]:
        """:meth:`__call__` of several observations, with one segmenter forward for all."""
        cats = self.categories_batch(observations, intrinsics, camera_poses)
        return [self._replace(o, c) for o, c in zip(observations, cats)]

    @staticmethod
    def _replace(obs: dict, cats: np.ndarray) -> dict:
        out = {k: v for k, v in obs.items() if k not in GROUND_TRUTH_KEYS}
        if "segmentation" in obs:
            out["segmentation"] = cats.astype(np.uint8)
        if "object_ids" in obs:  # the NIE's keypoint inputs: category k + 1 is "object" k + 1 in slot k
            out["object_ids"] = cats.astype(np.int16)
            out["object_category"] = np.arange(NUM_CATEGORIES, dtype=np.int8)
        return out

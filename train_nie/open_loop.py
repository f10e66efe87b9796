"""How keypoint error compounds: open-loop predictions over k = 1..K consecutive steps.

From each window of K consecutive transitions of one collected episode, the
keypoints observed at its first step are carried forward: the NIE is fed its
own prediction of the previous step (with that step's true image, camera pose and action),
"static" keeps them where they were, and "ego-motion only" applies the true
camera motion from the first step to step k. The truth after k steps moves each
keypoint with its object through all k steps (pose after step k ∘ pose before
step 1⁻¹, poses being continuous along an episode) and sees it from the camera
after step k. Every slot observed at the first step counts at every k (pushed
or not), over the same windows for every k, as mean absolute error per
coordinate in metres.
"""

from __future__ import annotations

import numpy as np
import torch

from data.dataset import TransitionDataset
from nie_models import ego
from nie_models.keypoints import egomotion_keypoints, extract_keypoints, target_keypoints
from train_nie.module import NIEPretraining

PREDICTORS = ("nie", "static", "egomotion")


def window_starts(dataset: TransitionDataset, steps: int) -> np.ndarray:
    """Indices i whose rows i..i+steps-1 are consecutive steps of one episode."""
    episode, step = [], []
    for start in range(0, len(dataset), 512):
        rows = dataset[list(range(start, min(start + 512, len(dataset))))]
        episode += rows["episode_id"]
        step += rows["step"].tolist()
    episode, step = np.array(episode), np.array(step)
    ok = np.ones(max(len(dataset) - steps + 1, 0), dtype=bool)
    for j in range(1, steps):
        ok &= (episode[j : len(ok) + j] == episode[: len(ok)]) & (step[j : len(ok) + j] == step[: len(ok)] + j)
    return np.flatnonzero(ok)


@torch.no_grad()
def rollout_errors(module: NIEPretraining, dataset: TransitionDataset, steps: int = 5, batch_size: int = 64) -> dict:
    """{k: {predictor: error}} for k = 1..steps, and 'windows' and 'slots' counted."""
    module.eval()
    starts = window_starts(dataset, steps)
    sums = {(k, p): 0.0 for k in range(1, steps + 1) for p in PREDICTORS}
    slots = 0
    for b in range(0, len(starts), batch_size):
        first = starts[b : b + batch_size]
        rows = [dataset[list(first + j)] for j in range(steps)]
        kp = extract_keypoints(rows[0])
        mask, n = kp["mask"], int(kp["mask"].sum())
        slots += n
        carried = kp["points"]
        for k in range(1, steps + 1):
            row = rows[k - 1]
            visual = module.encoder(row["rgb"], row["depth"]) if module.encoder is not None else None
            # the camera pose before step k and its depth image's points (the ego-exact engine takes them;
            # the others ignore them)
            scene = ego.depth_points(row["depth"], row["intrinsics"]) if module.nie.needs_camera else None
            predicted, _ = module.nie(carried, mask, visual, row["camera_before"], scene)
            carried = predicted[torch.arange(len(first)), :, row["action"]] * mask[..., None, None]
            window = rows[0] | {"pose_after": row["pose_after"], "camera_after": row["camera_after"]}
            target = target_keypoints(window, kp)
            preds = {"nie": carried, "static": kp["points"], "egomotion": egomotion_keypoints(window, kp)}
            for name, pred in preds.items():
                sums[(k, name)] += float(((pred - target).abs().sum(dim=(2, 3)) * mask).sum())
    per = max(slots, 1) * 8 * 3  # keypoints x coordinates per slot
    table = {k: {p: sums[(k, p)] / per for p in PREDICTORS} for k in range(1, steps + 1)}
    return table | {"windows": len(starts), "slots": slots}


def markdown(table: dict, split: str) -> str:
    steps = [k for k in table if isinstance(k, int)]
    lines = [
        f"Open-loop keypoint L1 (m, mean absolute error per coordinate) on the {split} split: {table['windows']} "
        f"windows of {len(steps)} consecutive steps, {table['slots']} slots observed at their first step",
        "",
        "| k | NIE | static | ego-motion only |",
        "|---|---|---|---|",
    ]
    for k in steps:
        lines.append(f"| {k} | {table[k]['nie']:.4f} | {table[k]['static']:.4f} | {table[k]['egomotion']:.4f} |")
    return "\n".join(lines) + "\n"

"""The pushed object's pose error, in centimetres and degrees, from predicted keypoints.

For each push that moved an object observed before it, the object's slot's
keypoints before the push, as predicted after it and as they really are after
it (``target_keypoints``: every keypoint moved with its object) give:

- translation error: the distance between the predicted and the true keypoint
  centroids, in cm;
- rotation error: the angle between the rotations that best map the keypoints
  before onto the predicted and onto the true ones (Kabsch), in degrees. A
  slot whose keypoints lie on a line (second singular value of the centred
  points < ``MIN_SPREAD_M``) fixes no rotation and counts for translation only.

Any keypoint predictor is scored alike, whether or not it moves the points
rigidly (an affine prediction is scored by its nearest rotation).
"""

from __future__ import annotations

import math

import torch

MIN_SPREAD_M = 0.01


def kabsch(source: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(N,K,3) centred point sets -> (N,3,3) rotations R minimising |R source - target|."""
    h = source.transpose(1, 2) @ target  # N,3,3
    u, _, vt = torch.linalg.svd(h)
    d = torch.sign(torch.linalg.det(vt.transpose(1, 2) @ u.transpose(1, 2)))
    fix = torch.diag_embed(torch.stack([torch.ones_like(d), torch.ones_like(d), d], dim=-1))
    return vt.transpose(1, 2) @ fix @ u.transpose(1, 2)


def pose_errors(before: torch.Tensor, predicted: torch.Tensor, truth: torch.Tensor) -> dict:
    """(N,K,3) keypoints each -> {"cm": (N,), "deg": (N,) NaN where no rotation is fixed}."""
    before, predicted, truth = before.double(), predicted.double(), truth.double()
    c_before, c_pred, c_true = (x.mean(dim=1, keepdim=True) for x in (before, predicted, truth))
    cm = 100 * (c_pred - c_true)[:, 0].norm(dim=-1)
    centred = before - c_before
    r_pred, r_true = kabsch(centred, predicted - c_pred), kabsch(centred, truth - c_true)
    cos = ((r_pred @ r_true.transpose(1, 2)).diagonal(dim1=1, dim2=2).sum(-1) - 1) / 2
    deg = torch.rad2deg(torch.arccos(cos.clamp(-1, 1)))
    spread = torch.linalg.svdvals(centred)[:, 1]
    deg = torch.where(spread >= MIN_SPREAD_M, deg, torch.full_like(deg, math.nan))
    return {"cm": cm.float(), "deg": deg.float()}

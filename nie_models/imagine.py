"""An engine's predictions for chosen actions, rolled out over imagined steps: what a planner calls.

:func:`predict_after` gives, for one action per row, where the observed slots' keypoints will be seen after
it (camera frame after the action) and, given the camera pose, the camera pose after it: as commanded
(``nie_models.ego.camera_after``), except where the ego-exact engine judges a MoveAhead refused, where the
camera stays. :func:`imagine` chains it over a sequence of actions: each imagined step starts from the
previous prediction, with the same slot mask and the same visual feature (no new image exists after an
imagined step; an engine without the image, ``use_visual=false``, takes ``visual=None``). The scene's
points (``ego.depth_points`` of the observation's depth), which the ego-exact engine reads the corridor
ahead from, are carried into each imagined camera frame (the room does not move).

Any engine works (``NeuralInteractionEngine`` of any predictor); only the ego-exact one needs the camera
pose, and only it can say that a MoveAhead will be refused. Shapes: B rows, C = 20 slots, K = 8 keypoints,
N scene points, H imagined steps.
"""

from __future__ import annotations

import torch

from nie_models import ego
from nie_models.keypoints import rigid_inverse
from nie_models.nie import NeuralInteractionEngine
from sim.actions import Action


@torch.no_grad()
def predict_after(
    engine: NeuralInteractionEngine,
    keypoints: torch.Tensor,
    mask: torch.Tensor,
    action: torch.Tensor,
    visual: torch.Tensor | None = None,
    camera_pose: torch.Tensor | None = None,
    scene_points: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor | None]:
    """keypoints (B,C,K,3) camera frame, mask (B,C), action (B,) -> (keypoints after (B,C,K,3) in the camera
    frame after the action, zero where unobserved; camera pose after (B,4,4) float64, None without
    ``camera_pose``). ``scene_points`` (B,N,3) camera frame: for the ego-exact engine's refusal head."""
    mask = mask.bool()
    rows = torch.arange(len(action), device=action.device)
    if engine.needs_camera:
        out = engine.ego_outputs(keypoints, mask, visual, camera_pose, scene_points)
        predicted = out["predicted"][rows, :, action]
        moved = ~((out["refusal_logit"] > 0) & (action == int(Action.MoveAhead)))
    else:
        predicted = engine.predict(keypoints, mask.to(keypoints.dtype), visual)[rows, :, action]
        moved = None
    after = None if camera_pose is None else ego.camera_after(camera_pose, action, moved)
    return predicted * mask[..., None, None], after


@torch.no_grad()
def imagine(
    engine: NeuralInteractionEngine,
    keypoints: torch.Tensor,
    mask: torch.Tensor,
    actions: torch.Tensor,
    visual: torch.Tensor | None = None,
    camera_pose: torch.Tensor | None = None,
    scene_points: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor | None]:
    """actions (B,H) -> (keypoints after each step (B,H,C,K,3), each in the camera frame after that step;
    camera poses after each step (B,H,4,4), None without ``camera_pose``)."""
    points, poses = [], []
    world = None
    if scene_points is not None and camera_pose is not None:
        world = ego.apply(camera_pose.double()[:, None], scene_points.double())  # B,N,3 in the world
    for t in range(actions.shape[1]):
        scene = None
        if world is not None:
            scene = ego.apply(rigid_inverse(camera_pose.double())[:, None], world).to(keypoints.dtype)
        keypoints, camera_pose = predict_after(engine, keypoints, mask, actions[:, t], visual, camera_pose, scene)
        points.append(keypoints)
        poses.append(camera_pose)
    return torch.stack(points, 1), None if camera_pose is None else torch.stack(poses, 1)

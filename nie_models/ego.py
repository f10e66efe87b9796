"""The camera's motion under each commanded action, analytically, in the camera frame.

The agent's camera (``sim.camera``: OpenCV frame, x right, y down, z forward) sits
on the agent's centre at a fixed height, with a yaw in steps of 90° and a pitch
("horizon", positive looking down) in steps of ``look_deg``. What each action
does to it (``sim.world.World.step``, ``sim.config.ActionConfig``):

- MoveAhead: ``move_m`` forward along the floor (unless the world refuses: blocked);
- RotateLeft / RotateRight: ±90° of yaw about the vertical through the camera;
- LookDown / LookUp: ±``look_deg`` of pitch, refused beyond [horizon_min, horizon_max];
- the pushes and End: the camera does not move.

A point still in the world, seen at X before the action, is seen at ``T_a X``
after it, with ``T_a = camera_after⁻¹ · camera_before``. That transform depends on
the pitch alone (not on the position or the yaw), so :func:`commanded_motion`
gives it from the pitch for every action at once. :func:`levelling` rotates the
camera frame into the levelled frame (the same camera with pitch 0: y along
gravity, z forward along the floor), where a push moves objects on the floor
plane whatever the pitch.

Everything here runs in float64 (poses, transforms) and batches over a leading dimension B.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from cli import UsageError
from nie_models.keypoints import NUM_KEYPOINTS
from sim.actions import Action
from sim.config import ActionConfig
from sim.vocab import NUM_CATEGORIES


@dataclass(frozen=True)
class EgoGeometry:
    """The world's action geometry (``sim.config.ActionConfig``'s, which every dataset so far uses)."""

    move_m: float = ActionConfig.move_m
    look_deg: float = ActionConfig.look_deg
    horizon_min_deg: float = ActionConfig.horizon_min_deg
    horizon_max_deg: float = ActionConfig.horizon_max_deg

    @classmethod
    def of(cls, actions: dict) -> EgoGeometry:
        """From a world config's ``actions`` section (a dataset manifest's)."""
        return cls(*(float(actions.get(k, getattr(cls, k))) for k in cls.__dataclass_fields__))


GEOMETRY = EgoGeometry()


def camera_rotation(yaw: torch.Tensor, horizon: torch.Tensor) -> torch.Tensor:
    """(...) yaw and pitch -> (..., 3, 3) world-from-camera rotations, as ``sim.camera.camera_rotation``."""
    cy, sy, ch, sh = yaw.cos(), yaw.sin(), horizon.cos(), horizon.sin()
    zero = torch.zeros_like(cy)
    rows = [sy, -sh * cy, cy * ch, -cy, -sh * sy, sy * ch, zero, -ch, -sh]
    return torch.stack(rows, dim=-1).unflatten(-1, (3, 3))


def horizon_of(camera_pose: torch.Tensor) -> torch.Tensor:
    """(B, 4, 4) world-from-camera -> (B,) pitch in radians (positive looking down), float64.

    The camera's forward axis (third column) is (cos yaw cos h, sin yaw cos h, -sin h) and its down
    axis (second column) has the vertical component -cos h."""
    r = camera_pose.double()[..., :3, :3]
    return torch.atan2(-r[..., 2, 2], -r[..., 2, 1])


def _rigid(rotation: torch.Tensor, translation: torch.Tensor | None = None) -> torch.Tensor:
    out = torch.zeros(*rotation.shape[:-2], 4, 4, dtype=rotation.dtype, device=rotation.device)
    out[..., :3, :3] = rotation
    if translation is not None:
        out[..., :3, 3] = translation
    out[..., 3, 3] = 1.0
    return out


def next_horizon(horizon: torch.Tensor, direction: int, geometry: EgoGeometry = GEOMETRY) -> torch.Tensor:
    """The pitch after a look of ``direction`` (+1 down, -1 up): unchanged where it would leave the limits."""
    look = math.radians(geometry.look_deg)
    new = horizon + direction * look
    lo, hi = math.radians(geometry.horizon_min_deg) - 1e-6, math.radians(geometry.horizon_max_deg) + 1e-6
    return torch.where((new >= lo) & (new <= hi), new, horizon)


def commanded_motion(horizon: torch.Tensor, geometry: EgoGeometry = GEOMETRY) -> torch.Tensor:
    """(B,) pitch -> (B, A, 4, 4) float64: camera-after-from-camera-before of every action as commanded.

    Computed for a camera at the origin with yaw 0 (the transform does not depend on either):
    ``T_a = inv(pose after a) @ pose before``. A look past the pitch limits is refused by the world
    whatever else holds, so it is the identity here too; a blocked MoveAhead is not known from the pitch
    (``refused_motion`` is what it does instead)."""
    h = horizon.double()
    zero = torch.zeros_like(h)
    before = camera_rotation(zero, h)  # B,3,3
    out = torch.eye(4, dtype=torch.float64, device=h.device).repeat(*h.shape, len(Action), 1, 1)
    # MoveAhead: the same rotation, the camera move_m along the world's +x (its heading at yaw 0)
    step = torch.stack([zero + geometry.move_m, zero, zero], dim=-1)  # B,3 world
    out[..., int(Action.MoveAhead), :3, 3] = -(before.transpose(-1, -2) @ step[..., None])[..., 0]
    for action, after in (
        (Action.RotateLeft, camera_rotation(zero + math.pi / 2, h)),
        (Action.RotateRight, camera_rotation(zero - math.pi / 2, h)),
        (Action.LookDown, camera_rotation(zero, next_horizon(h, +1, geometry))),
        (Action.LookUp, camera_rotation(zero, next_horizon(h, -1, geometry))),
    ):
        out[..., int(action), :3, :3] = after.transpose(-1, -2) @ before
    return out


def levelling(horizon: torch.Tensor) -> torch.Tensor:
    """(B,) pitch -> (B, 3, 3) float64: levelled-from-camera rotation (the camera pitched to 0, same yaw).

    In the levelled frame x is right, y points down along gravity and z forward along the floor, so the
    floor is the plane y = camera height whatever the pitch."""
    h = horizon.double()
    zero = torch.zeros_like(h)
    return camera_rotation(zero, zero).transpose(-1, -2) @ camera_rotation(zero, h)


def apply(transform: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """Rigid transforms (..., 4, 4) applied to points (..., 3) (broadcasting), in the points' dtype."""
    t = transform.to(points.dtype)
    return (t[..., :3, :3] @ points[..., None])[..., 0] + t[..., :3, 3]


def camera_after(camera_pose: torch.Tensor, action: torch.Tensor, moved: torch.Tensor | None = None) -> torch.Tensor:
    """(B, 4, 4) world-from-camera before, (B,) actions -> world-from-camera after them, float64.

    ``moved`` (B,) bool: False where the camera stays put (a MoveAhead the world refuses; default: every
    action does as commanded). For a planner that imagines several steps from one observation."""
    pose = camera_pose.double()
    motion = commanded_motion(horizon_of(pose))  # B,A,4,4 after-from-before
    chosen = motion[torch.arange(len(action), device=action.device), action]
    if moved is not None:
        chosen = torch.where(moved[:, None, None], chosen, torch.eye(4, dtype=chosen.dtype, device=chosen.device))
    r_t = chosen[:, :3, :3].transpose(-1, -2)  # inverse of a rigid transform: (R^T, -R^T t)
    inverse = _rigid(r_t, -(r_t @ chosen[:, :3, 3:])[..., 0])
    return pose @ inverse


# ------------------------------------------------------------------- the scene ahead, from depth
CORRIDOR_M = 0.3  # half-width of the corridor ahead (the agent's radius is 0.2 m)
FAR_M = 3.0  # distances are capped here; "nothing seen" reads as this far
AHEAD_FEATURES = 4
UNMEASURED = torch.tensor([FAR_M, FAR_M, 0.0, 1.0])  # no scene points given: nothing seen, and a flag


def depth_points(depth: torch.Tensor, intrinsics: torch.Tensor, stride: int = 2) -> torch.Tensor:
    """Depth (B,H,W) or (B,1,H,W) metres, intrinsics (B,4) fx, fy, cx, cy -> (B,N,3) camera-frame points of
    every ``stride``-th pixel in both directions (``nie_models.keypoints.backproject``'s convention)."""
    depth = depth.reshape(depth.shape[0], *depth.shape[-2:])[:, ::stride, ::stride].double()
    b, h, w = depth.shape
    v, u = torch.meshgrid(
        torch.arange(0, h * stride, stride, device=depth.device),
        torch.arange(0, w * stride, stride, device=depth.device),
        indexing="ij",
    )
    k = intrinsics.double().reshape(b, 1, 1, 4)
    x = (u - k[..., 2]) * depth / k[..., 0]
    y = (v - k[..., 3]) * depth / k[..., 1]
    return torch.stack([x, y, depth], -1).reshape(b, -1, 3).float()


def free_ahead(points: torch.Tensor, camera_pose: torch.Tensor) -> torch.Tensor:
    """(B,N,3) camera-frame scene points, (B,4,4) world-from-camera -> (B, AHEAD_FEATURES): in the corridor
    ahead of the agent (levelled frame, |x| < CORRIDOR_M), the forward distance of the nearest obstacle point
    (higher than 3 cm above the floor, below the camera), of the nearest floor point seen, the share of
    obstacle points among those within 0.5 m ahead, and 0 (measured; ``UNMEASURED`` has 1)."""
    horizon = horizon_of(camera_pose)
    lev = (levelling(horizon).to(points.dtype) @ points.transpose(1, 2)).transpose(1, 2)  # B,N,3
    height = camera_pose[:, None, 2, 3].to(points.dtype) - lev[..., 1]
    ahead = (lev[..., 0].abs() < CORRIDOR_M) & (lev[..., 2] > 0.0)
    obstacle = ahead & (height > 0.03) & (height < camera_pose[:, None, 2, 3].to(points.dtype) - 0.05)
    floor = ahead & (height.abs() <= 0.03)
    far = torch.full_like(lev[..., 2], FAR_M)
    nearest_obstacle = torch.where(obstacle, lev[..., 2], far).amin(1).clamp(max=FAR_M)
    nearest_floor = torch.where(floor, lev[..., 2], far).amin(1).clamp(max=FAR_M)
    near = ahead & (lev[..., 2] < 0.5)
    share = (obstacle & near).sum(1) / near.sum(1).clamp(min=1)
    return torch.stack([nearest_obstacle, nearest_floor, share.to(points.dtype), torch.zeros_like(share)], -1)


# --------------------------------------------------------------- learnt parts of the ego-exact engine
class PushSelection(nn.Module):
    """Which observed slot a push reaches: a softmax over the observed slots of a learnt score.

    The world pushes the visible object nearest to the agent (within reach: every observed slot is), so
    the score starts as -10 per metre of the slot's nearest keypoint's horizontal distance (the camera is
    on the agent's centre; x and z of the levelled frame are horizontal) and an MLP of the slot's levelled
    keypoints and category learns the rest (the nearest keypoint is not the nearest point of the object).
    """

    def __init__(self, embed_dim: int, hidden: int = 64):
        super().__init__()
        self.category_embed = nn.Embedding(NUM_CATEGORIES, embed_dim)
        self.mlp = nn.Sequential(
            nn.Linear(3 * NUM_KEYPOINTS + 1 + embed_dim, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU()
        )
        self.out = nn.Linear(hidden, 1)
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)
        self.per_metre = nn.Parameter(torch.tensor(-10.0))

    def forward(self, levelled: torch.Tensor, mask: torch.Tensor, keypoints: torch.Tensor | None = None):
        """levelled (B,C,K,3) keypoints in the levelled frame, mask (B,C) bool -> (B,C) weights summing to 1
        over each row's pushable slots (0 where there is none). With ``keypoints`` (B,C,K,3, camera frame)
        only slots in view can be pushed (:func:`in_view`): after imagined steps, a slot observed at the
        first one may have left the image (the world pushes only what it sees)."""
        b, c = mask.shape
        if keypoints is not None:
            mask = mask & in_view(keypoints)
        distance = levelled[..., [0, 2]].norm(dim=-1).amin(dim=-1, keepdim=True)  # B,C,1
        features = torch.cat([levelled.flatten(2), distance, self.category_embed.weight.expand(b, -1, -1)], -1)
        score = self.out(self.mlp(features))[..., 0] + self.per_metre * distance[..., 0]
        score = score.masked_fill(~mask, -torch.inf)
        weight = torch.softmax(score.masked_fill(~mask.any(1, keepdim=True), 0.0), dim=1)
        return weight * mask


def in_view(keypoints: torch.Tensor, half_fov_deg: float = 45.0, slack: float = 0.1) -> torch.Tensor:
    """(B,C,K,3) camera-frame keypoints -> (B,C) bool: some keypoint in front of the camera and inside the
    image (``CameraConfig.fov_deg`` 90, square images), ``slack`` (tan units) of margin. Every keypoint
    extracted from an image passes (its pixel is in the image)."""
    t = math.tan(math.radians(half_fov_deg)) + slack
    x, y, z = keypoints.unbind(-1)
    inside = (z > 1e-3) & (x.abs() <= t * z) & (y.abs() <= t * z)
    return inside.any(dim=-1)


class RefusalHead(nn.Module):
    """Whether the world refuses a MoveAhead (the cell ahead blocked): a logit, > 0 for "refused".

    From the visual feature (when the engine has one: walls and furniture ahead are in the image), the
    pitch, the observed slots (levelled keypoints and category, max-pooled over the slots) and, when the
    scene's points are given, what :func:`free_ahead` measures of the corridor ahead. It starts
    at "the move succeeds" (a zero last layer, bias -1) and learns from the refusal loss of ``train_nie``
    (binary cross-entropy on whether the camera moved); its choice enters the prediction as a hard one,
    so L_NIE alone does not train it."""

    def __init__(self, embed_dim: int, visual_dim: int = 0, hidden: int = 64):
        super().__init__()
        self.visual_dim = visual_dim
        self.category_embed = nn.Embedding(NUM_CATEGORIES, embed_dim)
        self.slot = nn.Sequential(nn.Linear(3 * NUM_KEYPOINTS + embed_dim, hidden), nn.ReLU())
        self.mlp = nn.Sequential(
            nn.Linear(visual_dim + 2 + AHEAD_FEATURES + hidden, hidden), nn.ReLU(), nn.Linear(hidden, 1)
        )
        nn.init.zeros_(self.mlp[-1].weight)
        nn.init.constant_(self.mlp[-1].bias, -1.0)

    def forward(self, levelled, mask, visual, horizon, ahead=None) -> torch.Tensor:
        """levelled (B,C,K,3), mask (B,C) bool, visual (B,D) or None, horizon (B,), ahead (B, AHEAD_FEATURES)
        from :func:`free_ahead` or None (not measured) -> (B,) logits."""
        b = mask.shape[0]
        slots = self.slot(torch.cat([levelled.flatten(2), self.category_embed.weight.expand(b, -1, -1)], -1))
        pooled = slots.masked_fill(~mask[..., None], 0.0).amax(dim=1)  # ReLU outputs: 0 is the floor
        h = horizon.to(levelled.dtype)
        if ahead is None:
            ahead = UNMEASURED.to(levelled).expand(b, -1)
        parts = [torch.stack([h.sin(), h.cos()], -1), ahead.to(levelled.dtype), pooled]
        if self.visual_dim:
            if visual is None:
                raise UsageError("this ego-exact NIE uses the visual feature; pass visual=(B, visual_dim)")
            parts.insert(0, visual)
        return self.mlp(torch.cat(parts, -1))[:, 0]

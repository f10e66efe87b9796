"""Object keypoints for the NIE: the paper's heuristic corner detector (appendix A),
back-projection into the camera frame, and the ground-truth keypoints after an action.

Keypoints live in per-category slots (20, as in the paper and its public code):
the union mask of all included instances of a category gives 8 extreme pixels,
which depth and intrinsics lift to 3D points in the camera frame before the
action. Slots of categories not observed are zero with mask False.

Corner order (index k of the 8 keypoints), as p1..p8 in the paper, with x = u
(column) and y = v (row):

    0 max x, 1 max y, 2 min x, 3 min y, 4 max x+y, 5 min x+y, 6 max x-y, 7 min x-y

Tie-break: among pixels with the same score the one with the largest flat index
v * W + u wins, i.e. the lowest row, then the rightmost column.

Three predictors of the keypoints after an action share this module's frames
(all in the camera frame *after* the action):

- ``target_keypoints``: the truth, object motion and ego-motion together;
- ``egomotion_keypoints``: objects assumed static, only the camera moves;
- "static": ``kp["points"]`` unchanged (nothing moves, not even the camera).
"""

from __future__ import annotations

import functools

import torch

from cli import UsageError
from sim.vocab import NUM_CATEGORIES

NUM_KEYPOINTS = 8  # extreme pixels per category slot: max/min of x, y, x+y, x-y


def corner_pixels(
    category_map: torch.Tensor, num_categories: int = NUM_CATEGORIES
) -> tuple[torch.Tensor, torch.Tensor]:
    """The 8 extreme pixels of each category's mask.

    ``category_map`` (B, H, W) long, 0 = background, c + 1 = category c.
    Returns ``pixels`` (B, C, 8, 2) long as (u, v) in the order of the module
    docstring, and ``present`` (B, C) bool; absent categories have pixels 0.
    """
    b, h, w = category_map.shape
    hw = h * w
    flat = category_map.reshape(-1)
    # Only foreground pixels take part (objects cover a few percent of a frame): each goes to
    # bucket (image, category), where one amax over its keys picks the extreme pixel.
    where = flat.nonzero()[:, 0]
    category = flat[where]
    if category.numel() and (int(category.max()) > num_categories or int(category.min()) < 0):
        raise UsageError(f"category_map holds {int(category.min())}..{int(category.max())}; valid: 0..{num_categories}")
    bucket = (where // hw) * num_categories + category - 1
    keys = _corner_keys(h, w, category_map.device)[where % hw]  # (K, 8)
    best = torch.full((b * num_categories, NUM_KEYPOINTS), -1, dtype=torch.int64, device=category_map.device)
    best = best.scatter_reduce(0, bucket[:, None].expand_as(keys), keys, reduce="amax", include_self=True)
    best = best.reshape(b, num_categories, NUM_KEYPOINTS)
    present = best[..., 0] >= 0
    pixel = best.clamp_min(0) % hw
    pixels = torch.stack([pixel % w, pixel // w], dim=-1)
    return pixels * present[..., None, None], present


@functools.lru_cache(maxsize=8)
def _corner_keys(h: int, w: int, device: torch.device) -> torch.Tensor:
    """(H*W, 8) int64: each pixel's key for each corner; the largest key is the corner.

    One key orders by the corner's score, then by flat index (the tie-break), so a
    single amax picks the extreme pixel; the offset keeps keys non-negative, so -1
    means "no pixel". A minimum is the maximum of the negated score."""
    flat = torch.arange(h * w, device=device)
    u, v = flat % w, flat // w
    scores = torch.stack([u, v, -u, -v, u + v, -(u + v), u - v, -(u - v)], dim=-1)
    return (scores + h + w) * (h * w) + flat[:, None]


def _slot_map(segmentation: torch.Tensor, object_id: torch.Tensor, include: torch.Tensor) -> torch.Tensor:
    """(B, H, W) long: the slot (0..M-1) of the included object seen at each pixel, -1 elsewhere."""
    b, m = object_id.shape
    segmentation = segmentation.long()  # loaders ship it as int16; gather needs int64
    ids = torch.cat([segmentation.flatten(), object_id.flatten(), object_id.new_zeros(1)])
    size = int(ids.max()) + 2
    # excluded and padded slots write into a dump column (size - 1) that no pixel reads
    index = torch.where(include, object_id, size - 1)
    slots = torch.arange(m, device=object_id.device).expand(b, m)
    lut = torch.full((b, size), -1, dtype=torch.int64, device=object_id.device).scatter(1, index, slots)
    lut[:, size - 1] = -1
    return lut.gather(1, segmentation.reshape(b, -1)).reshape(segmentation.shape)


def category_map(
    segmentation: torch.Tensor, object_id: torch.Tensor, object_category: torch.Tensor, include: torch.Tensor
) -> torch.Tensor:
    """(B, H, W) long: category + 1 of the included object at each pixel, 0 elsewhere.

    ``segmentation`` (B, H, W) object ids; ``object_id``, ``object_category``,
    ``include`` (B, M), e.g. ``include = visible_before & object_mask``.
    """
    return _categories_of(_slot_map(segmentation, object_id, include), object_category)


def _categories_of(slot: torch.Tensor, object_category: torch.Tensor) -> torch.Tensor:
    """(B, H, W) long: category + 1 of the slot at each pixel, 0 where it is -1."""
    category = object_category.gather(1, slot.clamp_min(0).reshape(slot.shape[0], -1)).reshape(slot.shape)
    return torch.where(slot >= 0, category + 1, 0)


def backproject(pixels: torch.Tensor, depth: torch.Tensor, intrinsics: torch.Tensor) -> torch.Tensor:
    """Pixels (B, ..., 2) long (u, v) -> camera-frame points (B, ..., 3), in depth's dtype.

    ``depth`` (B, 1, H, W) or (B, H, W) metres along the optical axis, ``intrinsics``
    (B, 4) fx, fy, cx, cy; integer pixel u sits at coordinate u (as in sim.camera).
    """
    depth = depth.reshape(depth.shape[0], *depth.shape[-2:])
    b, h, w = depth.shape
    u, v = pixels[..., 0], pixels[..., 1]
    z = depth.reshape(b, -1).gather(1, (v * w + u).reshape(b, -1)).reshape(u.shape).double()
    k = intrinsics.double().reshape(b, *([1] * (u.dim() - 1)), 4)
    x = (u.double() - k[..., 2]) * z / k[..., 0]
    y = (v.double() - k[..., 3]) * z / k[..., 1]
    return torch.stack([x, y, z], dim=-1).to(depth.dtype)


def extract_keypoints(batch: dict, num_categories: int = NUM_CATEGORIES) -> dict:
    """Keypoints of the objects visible before the action, per category slot.

    Returns ``points`` (B, C, 8, 3) float32 in the camera frame before the action,
    ``mask`` (B, C) bool, ``owner`` (B, C, 8) long: the object slot (0..M-1) whose
    pixel each keypoint is (a category's mask may join several instances), and
    ``pixels`` (B, C, 8, 2) long (u, v). Unobserved slots are zero with mask False
    (so their owner 0 means nothing).
    """
    slot = _included_slots(batch)
    return _keypoints(batch, slot, _categories_of(slot, batch["object_category"]), num_categories)


def keypoints_from_categories(batch: dict, categories: torch.Tensor, num_categories: int = NUM_CATEGORIES) -> dict:
    """As :func:`extract_keypoints`, from a predicted (B, H, W) category map (a learned segmenter's).

    The keypoints are those of the predicted masks. Their ``owner`` is the object
    really seen at each keypoint's pixel (the simulator's, which only scores them:
    the target moves the point with that object), or -1 where the pixel shows no
    movable object (a false detection, whose point stays where it is in the world).
    """
    return _keypoints(batch, _included_slots(batch), categories, num_categories)


def _included_slots(batch: dict) -> torch.Tensor:
    return _slot_map(batch["segmentation"], batch["object_id"], batch["visible_before"] & batch["object_mask"])


def _keypoints(batch: dict, slot: torch.Tensor, categories: torch.Tensor, num_categories: int) -> dict:
    pixels, present = corner_pixels(categories, num_categories)
    b, _, w = slot.shape
    owner = (
        slot.reshape(b, -1)
        .gather(1, (pixels[..., 1] * w + pixels[..., 0]).reshape(b, -1))
        .reshape(present.shape + (-1,))
    )
    points = backproject(pixels, batch["depth"], batch["intrinsics"]).float()
    return {
        "points": points * present[..., None, None],
        "mask": present,
        "owner": torch.where(present[..., None], owner, 0),
        "pixels": pixels,
    }


def pose_matrix(pose: torch.Tensor) -> torch.Tensor:
    """(..., 7) position + quaternion (x, y, z, w) -> (..., 4, 4) world-from-object."""
    pose = pose.double()
    # zero quaternions (padded slots) give the identity instead of NaN
    q = pose[..., 3:] / pose[..., 3:].norm(dim=-1, keepdim=True).clamp_min(1e-12)
    x, y, z, w = q.unbind(-1)
    r = torch.stack(
        [
            1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
            2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
            2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
        ],
        dim=-1,
    ).reshape(*q.shape[:-1], 3, 3)  # fmt: skip
    out = torch.zeros(*q.shape[:-1], 4, 4, dtype=torch.float64, device=pose.device)
    out[..., :3, :3] = r
    out[..., :3, 3] = pose[..., :3]
    out[..., 3, 3] = 1
    return out


def rigid_inverse(t: torch.Tensor) -> torch.Tensor:
    """Inverse of (..., 4, 4) rigid transforms (exact, unlike a general inverse)."""
    r_t = t[..., :3, :3].transpose(-1, -2)
    out = torch.zeros_like(t)
    out[..., :3, :3] = r_t
    out[..., :3, 3] = -(r_t @ t[..., :3, 3:])[..., 0]
    out[..., 3, 3] = 1
    return out


def _apply(t: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """Transforms (..., 4, 4) applied to points (..., 3), broadcasting."""
    return (t[..., :3, :3] @ points[..., None])[..., 0] + t[..., :3, 3]


def egomotion_keypoints(batch: dict, kp: dict) -> torch.Tensor:
    """(B, C, 8, 3) float32: the keypoints seen from the camera after, objects held still."""
    after_from_before = rigid_inverse(batch["camera_after"].double()) @ batch["camera_before"].double()
    moved = _apply(after_from_before[:, None, None], kp["points"].double())
    return (moved * kp["mask"][..., None, None]).float()


def target_keypoints(batch: dict, kp: dict) -> torch.Tensor:
    """(B, C, 8, 3) float32: ground truth after the action, in the camera frame after.

    Each keypoint moves rigidly with its owner object (pose_after * pose_before^-1
    in the world) and is then seen from ``camera_after``; an owner of -1 (no object)
    stays still in the world.
    """
    motion = pose_matrix(batch["pose_after"]) @ rigid_inverse(pose_matrix(batch["pose_before"]))  # (B, M, 4, 4)
    b, m = motion.shape[:2]
    still = torch.eye(4, dtype=motion.dtype, device=motion.device).expand(b, 1, 4, 4)
    motion = torch.cat([motion, still], dim=1)  # slot m: the world itself
    # observed slots only (a frame sees few of the 20); the others stay zero
    image, slot = kp["mask"].nonzero(as_tuple=True)
    owner = kp["owner"][image, slot]  # (K, 8)
    owner_motion = motion[image[:, None], torch.where(owner >= 0, owner, m)]  # (K, 8, 4, 4)
    world = _apply(batch["camera_before"].double()[image, None], kp["points"][image, slot].double())
    moved = _apply(rigid_inverse(batch["camera_after"].double())[image, None], _apply(owner_motion, world))
    out = torch.zeros_like(kp["points"], dtype=torch.float32)
    out[image, slot] = moved.float()
    return out

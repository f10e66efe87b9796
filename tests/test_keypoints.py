import math

import numpy as np
import pybullet as pb
import pytest
import torch
from conftest import room
from torch.utils.data import default_collate

from data.dataset import record_to_sample
from nie_models.keypoints import (
    backproject,
    category_map,
    corner_pixels,
    egomotion_keypoints,
    extract_keypoints,
    keypoints_from_categories,
    pose_matrix,
    target_keypoints,
)
from sim.actions import Action
from sim.camera import Intrinsics, camera_pose
from sim.camera import backproject as np_backproject
from sim.camera import project as np_project
from sim.catalog import CATEGORIES
from sim.config import WorldConfig
from sim.world import World


def corners(mask_pixels, h=12, w=12, category=0, num_categories=3):
    """Corner pixels (8, 2) of one category drawn at the given (u, v) pixels."""
    cmap = torch.zeros(1, h, w, dtype=torch.int64)
    for u, v in mask_pixels:
        cmap[0, v, u] = category + 1
    pixels, present = corner_pixels(cmap, num_categories)
    assert present[0].tolist() == [c == category for c in range(num_categories)]
    return pixels[0, category].tolist()


def test_rectangle_corners_follow_the_documented_order_and_tie_break():
    # u in 2..6, v in 3..5; ties go to the largest flat index (lowest row, then rightmost)
    rect = [(u, v) for u in range(2, 7) for v in range(3, 6)]
    assert corners(rect) == [[6, 5], [6, 5], [2, 5], [6, 3], [6, 5], [2, 3], [6, 3], [2, 5]]


def test_diamond_corners_are_its_tips_and_edges():
    # |u - 5| + |v - 5| <= 3: tips at (8, 5), (5, 8), (2, 5), (5, 2)
    diamond = [(u, v) for u in range(12) for v in range(12) if abs(u - 5) + abs(v - 5) <= 3]
    got = corners(diamond)
    assert got[:4] == [[8, 5], [5, 8], [2, 5], [5, 2]]
    # diagonal extremes lie on the diamond's edges; the tie-break takes the lowest row
    assert got[4:] == [[5, 8], [2, 5], [8, 5], [5, 8]]


def test_l_shape_corners():
    # vertical bar u = 1..2, v = 1..8, and foot u = 1..7, v = 7..8
    shape = {(u, v) for u in (1, 2) for v in range(1, 9)} | {(u, v) for u in range(1, 8) for v in (7, 8)}
    assert corners(sorted(shape)) == [[7, 8], [7, 8], [1, 8], [2, 1], [7, 8], [1, 1], [2, 1], [1, 8]]


def test_two_categories_and_an_empty_one_in_a_batch():
    cmap = torch.zeros(2, 10, 14, dtype=torch.int64)
    cmap[0, 2, 3] = 1  # category 0: a single pixel
    cmap[0, 5:8, 9:12] = 3  # category 2: a square
    cmap[1, 0, 13] = 2  # second image: category 1 in the corner
    pixels, present = corner_pixels(cmap, num_categories=3)
    assert pixels.shape == (2, 3, 8, 2) and pixels.dtype == torch.int64
    assert present.tolist() == [[True, False, True], [False, True, False]]
    assert (pixels[0, 0] == torch.tensor([3, 2])).all()
    assert (pixels[0, 1] == 0).all() and (pixels[1, 0] == 0).all() and (pixels[1, 2] == 0).all()
    assert pixels[0, 2].tolist() == [[11, 7], [11, 7], [9, 7], [11, 5], [11, 7], [9, 5], [11, 5], [9, 7]]
    assert (pixels[1, 1] == torch.tensor([13, 0])).all()


def test_corner_pixels_match_a_per_pixel_search_on_random_maps():
    """The batched search (foreground pixels only, cached keys) against the docstring's rule, pixel by pixel."""
    g = torch.Generator().manual_seed(0)
    for _ in range(50):
        b, h, w, c = 2, int(torch.randint(1, 9, (1,), generator=g)), int(torch.randint(1, 9, (1,), generator=g)), 4
        cmap = torch.randint(0, c + 1, (b, h, w), generator=g) * (torch.rand(b, h, w, generator=g) < 0.3)
        pixels, present = corner_pixels(cmap, c)
        for i, k in np.ndindex(b, c):
            vs, us = np.nonzero(cmap[i].numpy() == k + 1)
            assert present[i, k] == bool(len(us))
            if not len(us):
                assert (pixels[i, k] == 0).all()
                continue
            scores = [us, vs, -us, -vs, us + vs, -(us + vs), us - vs, -(us - vs)]
            flat = vs * w + us
            best = [max(zip(score, flat))[1] for score in scores]  # ties: the largest flat index
            assert pixels[i, k].tolist() == [[f % w, f // w] for f in best]
    with pytest.raises(ValueError, match="valid: 0..3"):
        corner_pixels(torch.full((1, 2, 2), 4), 3)


def test_category_map_keeps_only_included_objects():
    seg = torch.tensor([[[0, 1, 2], [3, 3, 1]]])
    object_id = torch.tensor([[1, 2, 3, 0]])
    category = torch.tensor([[4, 7, 4, 0]])
    include = torch.tensor([[True, False, True, False]])
    assert category_map(seg, object_id, category, include).tolist() == [[[0, 5, 0], [5, 5, 5]]]


def test_backprojection_inverts_projection(rng):
    k = Intrinsics.from_fov(40, 30, 75.0)
    uv = np.stack([rng.integers(0, 40, 50), rng.integers(0, 30, 50)], -1)
    z = rng.uniform(0.3, 6.0, 50)
    points = np_backproject(uv[:, 0], uv[:, 1], z, k)
    np.testing.assert_allclose(np_project(points, k), uv, atol=1e-9)  # the reference round trip
    depth = np.zeros((30, 40), dtype=np.float32)
    depth[uv[:, 1], uv[:, 0]] = z  # duplicates keep one z; read it back from the image
    z = depth[uv[:, 1], uv[:, 0]]
    points = np_backproject(uv[:, 0], uv[:, 1], z, k)
    intrinsics = torch.tensor([[k.fx, k.fy, k.cx, k.cy]])
    got = backproject(torch.from_numpy(uv)[None], torch.from_numpy(depth)[None, None], intrinsics)
    assert got.shape == (1, 50, 3) and got.dtype == torch.float32
    np.testing.assert_allclose(got[0].numpy(), points, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(np_project(got[0].numpy().astype(np.float64), k), uv, atol=1e-4)


def quaternion_z(angle):
    return [0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)]


def hand_batch(camera_before, camera_after, pose_before, pose_after, h=16, w=20):
    """One sample: object 1 (a Box) fills a rectangle at 2 m depth, object 2 is not visible."""
    seg = torch.zeros(1, h, w, dtype=torch.int64)
    seg[0, 4:10, 6:15] = 1
    depth = torch.full((1, 1, h, w), 2.0)
    depth[0, 0, 4:10, 6:15] = torch.linspace(1.5, 1.9, 9)  # a slanted face, so points differ in z
    return {
        "depth": depth,
        "segmentation": seg,
        "intrinsics": torch.tensor([[12.0, 12.0, (w - 1) / 2, (h - 1) / 2]], dtype=torch.float64),
        "camera_before": torch.as_tensor(camera_before, dtype=torch.float64)[None],
        "camera_after": torch.as_tensor(camera_after, dtype=torch.float64)[None],
        "object_mask": torch.tensor([[True, True, False]]),
        "object_id": torch.tensor([[1, 2, 0]]),
        "object_category": torch.tensor([[3, 5, 0]]),
        "pose_before": torch.as_tensor(pose_before, dtype=torch.float64)[None],
        "pose_after": torch.as_tensor(pose_after, dtype=torch.float64)[None],
        "visible_before": torch.tensor([[True, False, False]]),
    }


POSES = [[1.5, 0.2, 0.3, *quaternion_z(0.4)], [0.0, 2.0, 0.2, *quaternion_z(1.0)], [0.0] * 7]
CAMERA = camera_pose(0.5, 0.25, 0.0, math.radians(30), 1.5)


def expected_camera_motion(points, before, after):
    """R_after^T (R_before p + t_before - t_after), in numpy."""
    world = points @ before[:3, :3].T + before[:3, 3]
    return (world - after[:3, 3]) @ after[:3, :3]


@pytest.mark.parametrize(
    "after",
    [
        camera_pose(0.5, 0.25, math.pi / 2, math.radians(30), 1.5),  # rotate 90 degrees about world z
        camera_pose(0.75, 0.25, 0.0, math.radians(30), 1.5),  # move 0.25 m ahead
        camera_pose(0.5, 0.25, 0.0, 0.0, 1.5),  # look up
    ],
)
def test_static_objects_move_only_with_the_camera(after):
    batch = hand_batch(CAMERA, after, POSES, POSES)
    kp = extract_keypoints(batch)
    assert kp["points"].shape == (1, 20, 8, 3) and kp["mask"].shape == (1, 20) and kp["owner"].shape == (1, 20, 8)
    assert kp["mask"][0].nonzero().flatten().tolist() == [3]
    assert (kp["owner"][0, 3] == 0).all()
    assert (kp["points"][0, torch.arange(20) != 3] == 0).all()
    target = target_keypoints(batch, kp)
    want = expected_camera_motion(kp["points"][0, 3].double().numpy(), CAMERA, after)
    np.testing.assert_allclose(target[0, 3].numpy(), want, atol=1e-6)
    assert (target[0, torch.arange(20) != 3] == 0).all()
    torch.testing.assert_close(egomotion_keypoints(batch, kp), target)


def test_pushed_object_keypoints_move_by_its_translation():
    after = [list(p) for p in POSES]
    after[0][0] += 0.3  # object 1 slides 0.3 m along world x
    batch = hand_batch(CAMERA, CAMERA, POSES, after)
    kp = extract_keypoints(batch)
    shift = CAMERA[:3, :3].T @ np.array([0.3, 0.0, 0.0])  # world x seen in the camera frame
    target = target_keypoints(batch, kp)
    np.testing.assert_allclose((target - kp["points"])[0, 3].numpy(), np.broadcast_to(shift, (8, 3)), atol=1e-6)
    torch.testing.assert_close(egomotion_keypoints(batch, kp), kp["points"])  # the camera did not move


def test_rotated_object_keypoints_rotate_about_its_origin():
    after = [list(p) for p in POSES]
    after[0][3:] = quaternion_z(0.4 + math.pi / 2)  # a quarter turn in place
    batch = hand_batch(CAMERA, CAMERA, POSES, after)
    kp = extract_keypoints(batch)
    world = kp["points"][0, 3].double().numpy() @ CAMERA[:3, :3].T + CAMERA[:3, 3]
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    want = expected_camera_motion((world - POSES[0][:3]) @ turn.T + POSES[0][:3], np.eye(4), CAMERA)
    np.testing.assert_allclose(target_keypoints(batch, kp)[0, 3].numpy(), want, atol=1e-6)


def test_targets_of_random_batches_match_a_point_by_point_reference():
    """Each observed keypoint moves with its owner (none: stays in the world); unobserved slots stay zero."""
    g = torch.Generator().manual_seed(1)

    def poses(*shape):
        q = torch.randn(*shape, 4, generator=g, dtype=torch.float64)
        xyz = torch.randn(*shape, 3, generator=g, dtype=torch.float64)
        return torch.cat([xyz, q / q.norm(dim=-1, keepdim=True)], -1)

    b, m, c = 3, 5, 6
    batch = {"camera_before": pose_matrix(poses(b)), "camera_after": pose_matrix(poses(b))}
    batch |= {"pose_before": poses(b, m).float(), "pose_after": poses(b, m).float()}
    mask = torch.rand(b, c, generator=g) < 0.4
    owner = torch.randint(-1, m, (b, c, 8), generator=g) * mask[..., None]
    kp = {"points": torch.randn(b, c, 8, 3, generator=g) * mask[..., None, None], "mask": mask, "owner": owner}
    target = target_keypoints(batch, kp)
    assert (target[~mask] == 0).all() and mask.any()
    before, after = pose_matrix(batch["pose_before"]).numpy(), pose_matrix(batch["pose_after"]).numpy()
    for i, k, j in zip(*np.nonzero(mask.numpy()[..., None] & np.ones(8, bool))):
        world = batch["camera_before"][i].numpy() @ np.append(kp["points"][i, k, j].double().numpy(), 1.0)
        o = int(owner[i, k, j])
        moved = world if o < 0 else after[i, o] @ np.linalg.inv(before[i, o]) @ world
        want = (np.linalg.inv(batch["camera_after"][i].numpy()) @ moved)[:3]
        np.testing.assert_allclose(target[i, k, j].numpy(), want, atol=1e-5)


def test_union_mask_of_two_instances_names_each_corner_owner():
    batch = hand_batch(CAMERA, CAMERA, POSES, POSES)
    batch["segmentation"][0, 2:4, 16:19] = 2  # a second instance, right of object 1 and higher up
    batch["object_category"][0, 1] = 3  # same category as object 1
    batch["visible_before"][0, 1] = True
    kp = extract_keypoints(batch)
    assert kp["mask"][0].nonzero().flatten().tolist() == [3]
    # max x, max y, min x, min y: object 2 (slot 1) is rightmost and topmost, object 1 (slot 0) the rest
    assert kp["owner"][0, 3, :4].tolist() == [1, 0, 0, 1]
    u, v = kp["pixels"][0, 3].unbind(-1)
    slots = batch["segmentation"][0, v, u] - 1
    assert (slots == kp["owner"][0, 3]).all()


def test_predicted_masks_give_keypoints_whose_targets_follow_what_is_really_there():
    after = [list(p) for p in POSES]
    after[0][0] += 0.3  # object 1 (a Box, category 3) slides 0.3 m along world x
    batch = hand_batch(CAMERA, CAMERA, POSES, after)
    truth = extract_keypoints(batch)
    predicted = torch.zeros(1, 16, 20, dtype=torch.int64)
    predicted[0, 4:10, 6:15] = 3 + 1  # the box found as it is
    predicted[0, 12:15, 1:4] = 7 + 1  # and a made-up category-7 object on the background
    kp = keypoints_from_categories(batch, predicted)
    assert kp["mask"][0].nonzero().flatten().tolist() == [3, 7]
    for key in ("points", "pixels", "owner"):
        torch.testing.assert_close(kp[key][:, 3], truth[key][:, 3])
    assert (kp["owner"][0, 7] == -1).all()  # no object under those pixels
    target = target_keypoints(batch, kp)
    torch.testing.assert_close(target[:, 3], target_keypoints(batch, truth)[:, 3])
    torch.testing.assert_close(target[:, 7], kp["points"][:, 7])  # held still: the camera did not move either
    gt_map = category_map(batch["segmentation"], batch["object_id"], batch["object_category"], batch["visible_before"])
    for key, value in keypoints_from_categories(batch, gt_map).items():  # the simulator's map: the same keypoints
        torch.testing.assert_close(value, truth[key])


def test_pose_matrix_matches_pybullet():
    quat = pb.getQuaternionFromEuler((0.3, -0.7, 2.0))
    m = pose_matrix(torch.tensor([1.0, 2.0, 3.0, *quat], dtype=torch.float64))
    np.testing.assert_allclose(m[:3, :3].numpy(), np.reshape(pb.getMatrixFromQuaternion(quat), (3, 3)), atol=1e-12)
    np.testing.assert_allclose(m[:3, 3].numpy(), [1.0, 2.0, 3.0])


def record(world, obs, camera_before, poses_before, visible_before, result):
    """A transition record as collect.episode writes it (the fields record_to_sample reads)."""
    objects = world.objects
    return {
        "rgb": obs.rgb,
        "depth": obs.depth,
        "segmentation": obs.segmentation.astype(np.uint16),
        "action": int(result.action),
        "success": bool(result.success),
        "pushed_object": -1 if result.pushed_object is None else int(result.pushed_object),
        "agent_before": np.zeros(4),
        "agent_after": result.agent.as_array(),
        "camera_before": camera_before,
        "camera_after": result.camera,
        "intrinsics": np.array([world.intrinsics.fx, world.intrinsics.fy, world.intrinsics.cx, world.intrinsics.cy]),
        "object_id": np.array([o.id for o in objects], dtype=np.int16),
        "object_category": np.array([CATEGORIES.index(o.category) for o in objects], dtype=np.int8),
        "object_variant": np.array([o.spec.variant for o in objects], dtype=np.int8),
        "object_mass": np.array([o.spec.mass for o in objects], dtype=np.float32),
        "pose_before": poses_before,
        "pose_after": result.object_poses,
        "visible_before": visible_before,
        "visible_after": result.object_visible,
        "step": 0,
        "last_step": False,
        "episode_id": "test",
        "scene": "test_room",
    }


def world_points(points, camera):
    return points.double().numpy() @ camera[:3, :3].T + camera[:3, 3]


def distance_to_box(points, lo, hi):
    return np.linalg.norm(np.maximum(np.maximum(np.asarray(lo) - points, 0.0), points - np.asarray(hi)), axis=-1)


def test_rendered_keypoints_lie_on_the_object_before_and_after_a_push():
    cfg = WorldConfig()
    cfg.camera.resolution = 64
    with World(cfg) as world:
        world.load_scene(room(width=4.0, depth=3.0))
        world.place_agent(0.375, 1.375, yaw=0.0)
        box = world.spawn_object("Box", 1, 1.15, 1.375, yaw=0.3)
        chair = world.spawn_object("Chair", 1, 1.2, 2.3)  # off to the left, may or may not be in view
        obs = world.observe()
        camera_before, poses_before, visible = world.camera_pose, world.object_poses(), world.visible_objects(obs)
        boxes_before = [pb.getAABB(o.body, physicsClientId=world.client) for o in world.objects]
        assert visible[box - 1]
        result = world.step(Action.PushAhead)
        assert result.success and result.pushed_object == box
        boxes_after = [pb.getAABB(o.body, physicsClientId=world.client) for o in world.objects]
        batch = default_collate([record_to_sample(record(world, obs, camera_before, poses_before, visible, result), 4)])

    kp = extract_keypoints(batch)
    box_category = CATEGORIES.index("Box")
    assert kp["mask"][0, box_category]
    assert kp["mask"][0].sum() == int(visible.sum())
    assert (kp["owner"][0, box_category] == box - 1).all()
    if visible[chair - 1]:
        assert (kp["owner"][0, CATEGORIES.index("Chair")] == chair - 1).all()
    seg = batch["segmentation"][0]
    u, v = kp["pixels"][0, box_category].unbind(-1)
    assert (seg[v, u] == box).all()  # every corner is a pixel of the object (paper: p in M)

    before = world_points(kp["points"][0, box_category], camera_before)
    assert distance_to_box(before, *boxes_before[box - 1]).max() < 0.02
    target = target_keypoints(batch, kp)
    after = world_points(target[0, box_category], result.camera)
    moved = np.linalg.norm(result.object_poses[box - 1, :2] - poses_before[box - 1, :2])
    assert moved > 0.05  # the push did move the box, so the check below means something
    assert distance_to_box(after, *boxes_after[box - 1]).max() < 0.02

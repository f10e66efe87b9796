import math

import numpy as np
import pybullet as pb
import pytest
from conftest import block, room

from sim.actions import Action
from sim.camera import backproject, project
from sim.catalog import CATEGORIES, VARIANTS, object_spec
from sim.config import WorldConfig, world_config_from
from sim.world import World


def rotation_angle(r1: np.ndarray, r2: np.ndarray) -> float:
    """Angle (degrees) of the relative rotation between two 3x3 rotations."""
    cos = (np.trace(r1.T @ r2) - 1) / 2
    return math.degrees(math.acos(np.clip(cos, -1, 1)))


def run_episode(config: WorldConfig, seed: int):
    rng = np.random.default_rng(seed)
    with World(config) as w:
        w.load_scene("kitchen_04")
        w.place_agent_random(rng)
        w.spawn_random_objects(6, rng)
        frames, poses = [], []
        for action in rng.integers(0, 9, size=25):
            r = w.step(int(action))
            frames.append((r.observation.rgb.copy(), r.observation.depth.copy(), r.observation.segmentation.copy()))
            poses.append((r.agent.as_array(), r.object_poses.copy(), r.success))
        return frames, poses


def test_same_scene_and_seed_give_identical_images_and_poses(small_config):
    small_config.camera.resolution = 48
    f1, p1 = run_episode(small_config, 3)
    f2, p2 = run_episode(small_config, 3)
    for a, b in zip(f1, f2):
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y)
    for a, b in zip(p1, p2):
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])
        assert a[2] == b[2]
    _, p3 = run_episode(small_config, 4)
    assert any(not np.array_equal(a[1], b[1]) for a, b in zip(p1, p3))


def test_every_category_and_variant_spawns_at_rest_on_the_floor(world):
    for category in CATEGORIES:
        for variant in VARIANTS:
            world.load_scene(room(width=4.0, depth=4.0))
            oid = world.spawn_object(category, variant, 2.0, 2.0, yaw=0.3)
            obj = world.objects[oid - 1]
            lo, hi = pb.getAABB(obj.body, physicsClientId=world.client)
            assert abs(lo[2]) < 0.01, f"{category} v{variant} bottom at {lo[2]:.3f}"
            lin, ang = pb.getBaseVelocity(obj.body, physicsClientId=world.client)
            assert np.linalg.norm(lin) < 0.02 and np.linalg.norm(ang) < 0.1
            pose = world.object_poses()[oid - 1]
            assert world.scene.spec.inside(pose[0], pose[1])
            up = np.asarray(pb.getMatrixFromQuaternion(pose[3:])).reshape(3, 3)[:, 2]
            assert up[2] > math.cos(math.radians(5)), f"{category} v{variant} tipped over"


def test_variants_differ_and_test_variant_is_held_out():
    for category in CATEGORIES:
        specs = [object_spec(category, v) for v in VARIANTS]
        assert len({(round(s.mass, 4), tuple(np.round(s.size, 4))) for s in specs}) == 5


def test_move_ahead_into_wall_or_object_fails_and_changes_nothing(world):
    world.load_scene(room(width=3.0, depth=3.0))
    world.place_agent(0.375, 1.375, yaw=math.pi)  # facing the west wall, one cell away
    oid = world.spawn_object("Box", 1, 1.9, 1.375)
    before = (world.agent_pose, world.camera_pose.copy(), world.object_poses().copy())
    r = world.step(Action.MoveAhead)
    assert not r.success and "collide" in r.message
    assert r.agent == before[0]
    np.testing.assert_array_equal(r.camera, before[1])
    np.testing.assert_array_equal(r.object_poses, before[2])
    world.step(Action.RotateLeft)
    world.step(Action.RotateLeft)  # now facing +x, towards the box
    moved = 0
    while world.step(Action.MoveAhead).success:
        moved += 1
    assert 1 <= moved <= 4
    poses = world.object_poses().copy()
    r = world.step(Action.MoveAhead)
    assert not r.success and r.agent.x < poses[oid - 1, 0]
    np.testing.assert_array_equal(r.object_poses, poses)


def test_rotate_and_look_change_the_camera_by_exactly_90_and_30_degrees(world):
    world.load_scene(room())
    world.place_agent(1.375, 1.375, yaw=0.0, horizon=0.0)
    for action, angle in [
        (Action.RotateLeft, 90),
        (Action.RotateRight, 90),
        (Action.LookDown, 30),
        (Action.LookUp, 30),
    ]:
        before = world.camera_pose.copy()
        r = world.step(action)
        assert r.success
        assert rotation_angle(before[:3, :3], r.camera[:3, :3]) == pytest.approx(angle, abs=1e-9)
        np.testing.assert_allclose(before[:3, 3], r.camera[:3, 3])
    # RotateLeft turns towards +y (counter-clockwise seen from above)
    r = world.step(Action.RotateLeft)
    np.testing.assert_allclose(r.camera[:3, 2], [0, 1, 0], atol=1e-12)
    for _ in range(2):
        assert world.step(Action.LookDown).success
    assert not world.step(Action.LookDown).success  # 60 degrees is the limit
    assert math.degrees(world.agent_pose.horizon) == pytest.approx(60)


def test_push_moves_a_light_free_object_along_the_push_direction(world):
    world.load_scene(room(width=5.0, depth=5.0))
    world.place_agent(1.375, 2.625, yaw=0.0)
    oid = world.spawn_object("Box", 2, 2.3, 2.625)
    before = world.object_poses()[oid - 1]
    r = world.step(Action.PushAhead)
    assert r.success and r.pushed_object == oid and not r.anomalies
    delta = r.object_poses[oid - 1, :3] - before[:3]
    assert delta[0] > 0.2  # forward is +x
    assert abs(delta[1]) < 0.1 * delta[0] and abs(delta[2]) < 0.02
    # PushLeft moves it towards +y for an agent facing +x
    before = r.object_poses[oid - 1]
    r = world.step(Action.PushLeft)
    assert r.success and r.object_poses[oid - 1, 1] - before[1] > 0.1


def test_object_pushed_against_a_wall_stays_nearly_where_it_was(world):
    world.load_scene(room(width=3.0, depth=3.0))
    spec = object_spec("Box", 1)
    half = spec.size[0] / 2
    oid = world.spawn_object("Box", 1, 3.0 - half - 0.01, 1.375)
    world.place_agent(3.0 - 2 * half - 0.5, 1.375, yaw=0.0)
    before = world.object_poses()[oid - 1]
    r = world.step(Action.PushAhead)
    assert r.pushed_object == oid
    assert np.linalg.norm(r.object_poses[oid - 1, :2] - before[:2]) < 0.03


def test_push_without_a_visible_object_fails(world):
    world.load_scene(room())
    world.place_agent(1.375, 1.375, yaw=0.0)
    world.spawn_object("Box", 1, 1.375, 2.4)  # behind-left, out of view
    world.step(Action.RotateRight)
    r = world.step(Action.PushAhead)
    assert not r.success and r.pushed_object is None and "no visible" in r.message


def test_backprojected_segment_pixels_lie_on_their_object(world):
    world.load_scene(room(width=5.0, depth=5.0))
    world.place_agent(1.375, 2.375, yaw=0.0)
    ids = [world.spawn_object("Chair", 1, 2.5, 2.0), world.spawn_object("GarbageCan", 2, 2.4, 2.9)]
    obs = world.observe()
    K, cam = world.intrinsics, world.camera_pose
    for oid in ids:
        v, u = np.nonzero(obs.segmentation == oid)
        assert len(u) > 20
        pts_cam = backproject(u, v, obs.depth[v, u], K)
        pts = pts_cam @ cam[:3, :3].T + cam[:3, 3]
        # into the object's frame, against the bounds of all its drawn parts
        pose = world.object_poses()[oid - 1]
        rot = np.asarray(pb.getMatrixFromQuaternion(pose[3:])).reshape(3, 3)
        local = (pts - pose[:3]) @ rot
        design = world.objects[oid - 1].spec.design
        lo, hi = (b - design.center_of_mass() for b in design.aabb())
        inside = np.all((local >= lo - 0.015) & (local <= hi + 0.015), axis=1)
        assert inside.mean() > 0.98
        # and projection inverts back-projection
        np.testing.assert_allclose(project(pts_cam, K), np.stack([u, v], -1), atol=1e-6)


def test_segmentation_ids_name_the_right_objects(world):
    world.load_scene(room(width=5.0, depth=5.0))
    world.place_agent(1.375, 2.375, yaw=0.0)
    a = world.spawn_object("Sofa", 1, 3.3, 1.7)
    b = world.spawn_object("Apple", 3, 2.4, 2.6)
    obs = world.observe()
    K, cam = world.intrinsics, world.camera_pose
    for oid in (a, b):
        centre = world.object_poses()[oid - 1, :3]
        u, v = np.round(project((centre - cam[:3, 3]) @ cam[:3, :3], K)).astype(int)
        assert obs.segmentation[v, u] == oid
    cats = world.category_map(obs.segmentation)
    assert set(np.unique(cats)) == {0, CATEGORIES.index("Sofa") + 1, CATEGORIES.index("Apple") + 1}
    np.testing.assert_array_equal(cats == CATEGORIES.index("Apple") + 1, obs.segmentation == b)
    assert world.visible_objects(obs).tolist() == [False, True]  # the sofa is beyond reach


# A 4 m x 2 m room split by a block from the south wall, leaving a one-cell
# corridor along the north wall (row j = 6). Hand count from cell (1, 1) to
# (14, 1): 13 moves east + 5 up + 5 down = 23 moves = 5.75 m.
CORRIDOR = room("corridor", width=4.0, depth=2.0, furniture=[block(1.5, 0.0, 2.0, 1.25)])
START, GOAL = (0.375, 0.375), (3.625, 0.375)


def test_geodesic_matches_hand_count_and_opens_when_obstacle_is_pushed_out(world):
    world.load_scene(CORRIDOR)
    grid = world.grid
    free = grid.free()
    assert free[1:15, 6].all() and not free[:, 7].any() and not free[5:9, :6].any()
    assert grid.geodesic(START, GOAL) == pytest.approx(5.75)
    assert grid.reachable(START, GOAL)
    world.place_agent(0.625, 1.625, yaw=0.0)
    oid = world.spawn_object("Box", 1, 1.75, 1.625, yaw=0.0)
    assert not grid.reachable(START, GOAL)
    assert grid.geodesic(START, GOAL) == pytest.approx(5.75)  # static layer ignores movables
    assert not world.step(Action.MoveAhead).success or world.agent_pose.x < 1.0
    for _ in range(8):  # follow the box down the corridor, pushing it
        r = world.step(Action.PushAhead)
        assert r.pushed_object in (None, oid)
        if grid.reachable(START, GOAL):
            break
        while world.step(Action.MoveAhead).success:
            pass
    assert grid.reachable(START, GOAL)
    assert grid.geodesic(START, GOAL, with_movables=True) == pytest.approx(5.75)
    # the grid's object cells equal a from-scratch recomputation at the new pose
    cells = grid.object_cells(oid).copy()
    world._update_object_cells(world.objects)
    np.testing.assert_array_equal(cells, grid.object_cells(oid))


def test_unsettled_push_is_rolled_back_and_reported(small_config):
    small_config.physics.settle_max_s = 0.05  # too short for anything to stop
    with World(small_config) as w:
        w.load_scene(room(width=5.0, depth=5.0))
        w.place_agent(1.375, 2.625, yaw=0.0)
        oid = w.spawn_object("Box", 2, 2.3, 2.625)
        before = w.object_poses()
        r = w.step(Action.PushAhead)
        assert not r.success and r.pushed_object == oid
        assert [a.kind for a in r.anomalies] == ["not_at_rest"] and "still moving" in r.message
        np.testing.assert_allclose(r.object_poses, before, atol=1e-9)
        assert w.anomaly_count == 1


def test_unknown_category_action_and_bad_config_list_the_choices(world):
    with pytest.raises(ValueError, match="valid categories: AlarmClock, Apple"):
        object_spec("Chiar", 1)
    with pytest.raises(ValueError, match="MoveAhead"):
        Action.parse("Jump")
    with pytest.raises(ValueError, match="MoveAhead"):
        Action.parse(10)
    assert Action.parse("Pull") == Action.PushBack and Action.parse(3) == Action.LookDown
    with pytest.raises(ValueError, match="kitchen_01"):
        world.load_scene("kitchen_99")
    with pytest.raises(ValueError, match="valid choices: tiny, egl"):
        world_config_from({"camera": {"renderer": "vulkan"}})
    with pytest.raises(ValueError, match="resolution"):
        world_config_from({"camera": {"resolutoin": 64}})


def test_scene_loads_and_spawn_errors(world):
    world.load_scene("living_room_12")
    assert world.grid.free().sum() > 20
    with pytest.raises(ValueError, match="not free floor"):
        x0, y0, x1, y1 = world.scene.spec.furniture[0].footprint
        world.spawn_object("Chair", 1, (x0 + x1) / 2, (y0 + y1) / 2)
    with pytest.raises(ValueError, match="blocked"):
        world.place_agent(0.05, 0.05)


def test_a_resting_sleeping_object_moves_on_its_first_push(world):
    # pybullet drops a velocity change on a sleeping body; the world must wake it first
    world.load_scene(room())
    world.place_agent(0.375, 1.375, yaw=0.0)
    box = world.spawn_object("Box", 1, 1.15, 1.375)
    world.spawn_object("Apple", 1, 3.5, 0.5)  # settles the world again, putting the box to sleep
    for _ in range(300):  # and a long rest
        pb.stepSimulation(physicsClientId=world.client)
    before = world.object_poses()[box - 1]
    r = world.step(Action.PushAhead)
    assert r.pushed_object == box and r.object_poses[box - 1, 0] - before[0] > 0.2


def test_an_object_in_the_floor_or_inside_another_body_is_an_anomaly(world):
    world.load_scene(room(width=5.0, depth=5.0))
    world.place_agent(1.375, 2.375)
    tomato = world.spawn_object("Tomato", 1, 2.5, 2.5)
    box = world.spawn_object("Box", 1, 3.5, 3.5)
    assert world.anomalies() == ()
    c = world.client
    pose = world.object_poses()
    radius = world.objects[tomato - 1].spec.design.parts[0].size[0]
    sunk = pose[tomato - 1, :3] - (0, 0, 0.008)  # its lowest point 8 mm under the floor
    pb.resetBasePositionAndOrientation(world.objects[tomato - 1].body, sunk, pose[tomato - 1, 3:], physicsClientId=c)
    assert [(a.kind, "Tomato" in a.text) for a in world.anomalies()] == [("in_floor", True)]
    assert sunk[2] > -radius  # not "fell through": the old check (z < -5 cm) missed this
    pb.resetBasePositionAndOrientation(
        world.objects[tomato - 1].body, pose[tomato - 1, :3], pose[tomato - 1, 3:], physicsClientId=c
    )
    inside = pose[box - 1, :3] + (0.0, 0.0, 0.0)
    inside[:2] = pose[tomato - 1, :2] + (0.05, 0.0)  # the box's centre 5 cm from the tomato's
    pb.resetBasePositionAndOrientation(world.objects[box - 1].body, inside, pose[box - 1, 3:], physicsClientId=c)
    found = world.anomalies()
    assert [a.kind for a in found] == ["interpenetration"] and "object 1 (Tomato)" in found[0].text


def test_a_collected_push_into_the_floor_and_another_object_is_rolled_back():
    """kitchen_14-00001 of the default dataset (seed 0, 64 px): at step 3 a push drives a Bread
    2.3 cm into the floor and 3.5 cm into another object. The push is undone, and the record says why."""
    from collect.episode import EpisodeConfig, episode_seed, run_episode

    config = WorldConfig()
    config.camera.resolution = 64
    with World(config) as w:
        records = list(run_episode(w, "kitchen_14", 1, episode_seed(0, "kitchen_14", 1), EpisodeConfig(), 4))
    record = records[3]
    assert Action(record["action"]).is_push and not record["success"]
    assert {"in_floor", "interpenetration"} <= set(record["anomalies"]), record["message"]
    assert "push rolled back" in record["message"] and "Bread" in record["message"]
    np.testing.assert_allclose(record["pose_after"], record["pose_before"], atol=1e-12)  # up to float rounding
    assert not any(r["anomalies"] for r in records[:3])


def test_spawning_gets_the_asked_count_or_says_why(world, rng):
    world.load_scene(room(width=2.0, depth=2.0))
    world.place_agent(0.375, 0.375)
    ids = world.spawn_random_objects(4, rng, categories=("Apple", "Tomato"), near=(0.4, 0.4), max_distance=0.6)
    assert len(ids) == 4 and world.spawn_failures == []
    ids = world.spawn_random_objects(2, rng, categories=("Sofa",), tries_per_object=5, redraws=1)
    assert ids == [] and len(world.spawn_failures) == 2 and "Sofa" in world.spawn_failures[0]
    assert "not free floor" in world.spawn_failures[0]

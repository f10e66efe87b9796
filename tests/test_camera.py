"""The stored intrinsics are the ones the renderer draws with: floor and walls
back-project onto their planes, in the world's real scenes and resolutions."""

import numpy as np
import pytest
from conftest import room

from sim.camera import Intrinsics, backproject, calibrate
from sim.config import CameraConfig, WorldConfig
from sim.world import World


def _plane_errors(world: World, yaw: float, horizon_deg: float) -> dict[str, np.ndarray]:
    """Distance (m) of every interior floor / wall pixel, back-projected, to its plane."""
    world.place_agent(2.125, 1.875, yaw=yaw, horizon=np.radians(horizon_deg))
    cam = world.camera_pose
    _, depth, seg = world.renderer.render(cam)
    spec = world.scene.spec
    floor, _ceiling, south, north, west, east = world.scene.static_bodies[:6]
    planes = {  # body -> (axis, coordinate of the face the room sees)
        "floor": (floor, 2, 0.0),
        "south wall": (south, 1, 0.0),
        "north wall": (north, 1, spec.depth),
        "west wall": (west, 0, 0.0),
        "east wall": (east, 0, spec.width),
    }
    errors = {}
    for name, (body, axis, at) in planes.items():
        mask = seg == body
        inner = mask.copy()  # away from edges, where a pixel may show two surfaces
        inner[1:-1, 1:-1] &= mask[:-2, 1:-1] & mask[2:, 1:-1] & mask[1:-1, :-2] & mask[1:-1, 2:]
        inner[[0, -1]] = inner[:, [0, -1]] = False
        v, u = np.nonzero(inner)
        if len(u) < 10:
            continue
        points = backproject(u, v, depth[v, u], world.intrinsics) @ cam[:3, :3].T + cam[:3, 3]
        errors[name] = np.abs(points[:, axis] - at)
    return errors


@pytest.mark.parametrize("resolution", [64, 128, 224])
def test_floor_and_walls_backproject_onto_their_planes(resolution):
    config = WorldConfig()
    config.camera.resolution = resolution
    with World(config) as world:
        world.load_scene(room(width=4.25, depth=3.75))
        seen = set()
        for yaw, horizon in [(0.0, 30.0), (np.pi / 2, 0.0), (np.pi, 60.0), (-np.pi / 2, -30.0), (0.0, 0.0)]:
            for name, err in _plane_errors(world, yaw, horizon).items():
                seen.add(name)
                assert err.max() < 0.002, f"{name} at {resolution} px, yaw {yaw:.2f}: {err.max() * 1000:.1f} mm off"
        assert seen == {"floor", "south wall", "north wall", "west wall", "east wall"}


def test_the_textbook_principal_point_would_miss_the_floor():
    """The check above can fail: (W - 1) / 2 puts floor pixels centimetres off z = 0."""
    config = WorldConfig()
    config.camera.resolution = 64
    with World(config) as world:
        world.load_scene(room(width=4.25, depth=3.75))
        world.place_agent(2.125, 1.875, yaw=0.0, horizon=np.radians(30.0))
        cam = world.camera_pose
        _, depth, seg = world.renderer.render(cam)
        v, u = np.nonzero(seg == world.scene.static_bodies[0])
        textbook = Intrinsics.from_fov(64, 64, 90.0)
        z = (backproject(u, v, depth[v, u], textbook) @ cam[:3, :3].T + cam[:3, 3])[:, 2]
        assert np.median(np.abs(z)) > 0.005


def test_calibration_is_cached_and_fits_the_pinhole_of_the_field_of_view():
    k = calibrate(CameraConfig(resolution=96, fov_deg=60.0))
    assert k is calibrate(CameraConfig(resolution=96, fov_deg=60.0))
    f = 48 / np.tan(np.radians(30.0))
    assert k.fx == pytest.approx(f, abs=1 / 32) and k.fy == pytest.approx(f, abs=1 / 32)
    assert (k.width, k.height) == (96, 96)
    assert k.as_array().tolist() == [k.fx, k.fy, k.cx, k.cy]

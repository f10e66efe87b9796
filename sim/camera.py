"""The agent's camera: poses in the optical frame, intrinsics, and rendering.

Camera frame is OpenCV's (x right, y down, z forward), the convention Foxglove
uses too. Depth is metric z along the optical axis (not the ray length), so a
pixel (u, v) with depth z back-projects to ((u - cx) z / fx, (v - cy) z / fy, z).

The intrinsics a :class:`Renderer` reports are measured, not assumed: pybullet's
renderers do not sample pixel centres the way the textbook pinhole does
(TinyRenderer draws with a principal point of (W/2, H/2 - 1), half a pixel
right and down from (W - 1)/2, (H - 1)/2), so :func:`calibrate` renders a floor
and two oblique walls of known planes once per setting and fits fx, fy, cx, cy
to their depth.
"""

from __future__ import annotations

import functools
import math
import pkgutil
from dataclasses import dataclass

import numpy as np

from cli import UsageError
from sim.config import CameraConfig


@dataclass(frozen=True)
class Intrinsics:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_fov(cls, width: int, height: int, vertical_fov_deg: float) -> Intrinsics:
        """An ideal pinhole camera sampling pixel centres (principal point (W - 1) / 2).

        Not what pybullet draws with: use :func:`calibrate` (or ``Renderer.intrinsics``) for rendered images.
        """
        f = (height / 2.0) / math.tan(math.radians(vertical_fov_deg) / 2.0)
        return cls(width, height, f, f, (width - 1) / 2.0, (height - 1) / 2.0)

    def as_array(self) -> np.ndarray:
        """(fx, fy, cx, cy), the order datasets store them in."""
        return np.array([self.fx, self.fy, self.cx, self.cy])

    @property
    def matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


def camera_rotation(yaw: float, horizon: float) -> np.ndarray:
    """World-from-camera rotation (columns: camera x, y, z axes in the world).

    ``yaw`` is the heading from +x towards +y; ``horizon`` is the pitch, positive
    looking down.
    """
    cy, sy, ch, sh = math.cos(yaw), math.sin(yaw), math.cos(horizon), math.sin(horizon)
    # columns: right, down = forward x right, forward
    return np.array([[sy, -sh * cy, cy * ch], [-cy, -sh * sy, sy * ch], [0.0, -ch, -sh]])


def camera_pose(x: float, y: float, yaw: float, horizon: float, height: float) -> np.ndarray:
    """4x4 world-from-camera transform of a camera at (x, y, height)."""
    pose = np.eye(4)
    pose[:3, :3] = camera_rotation(yaw, horizon)
    pose[:3, 3] = (x, y, height)
    return pose


def backproject(u: np.ndarray, v: np.ndarray, depth: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """Pixels (u = column, v = row) with metric depth -> (..., 3) camera-frame points."""
    x = (np.asarray(u, dtype=np.float64) - intrinsics.cx) * depth / intrinsics.fx
    y = (np.asarray(v, dtype=np.float64) - intrinsics.cy) * depth / intrinsics.fy
    return np.stack([x, y, np.asarray(depth, dtype=np.float64)], axis=-1)


def project(points: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """(..., 3) camera-frame points -> (..., 2) pixel coordinates (u, v)."""
    points = np.asarray(points, dtype=np.float64)
    z = points[..., 2]
    return np.stack(
        [intrinsics.fx * points[..., 0] / z + intrinsics.cx, intrinsics.fy * points[..., 1] / z + intrinsics.cy], -1
    )


LIGHT_DIRECTION = (0.4, -0.3, 1.0)


class Renderer:
    """Renders RGB, metric depth and raw pybullet segmentation for a camera pose."""

    def __init__(self, client: int, config: CameraConfig):
        from sim._pybullet import pb  # lazy: Intrinsics and projections need no engine

        self.client = client
        self.config = config
        self._projection = pb.computeProjectionMatrixFOV(config.fov_deg, 1.0, config.near_m, config.far_m)
        self._renderer = pb.ER_TINY_RENDERER
        if config.renderer == "egl":
            self._renderer = pb.ER_BULLET_HARDWARE_OPENGL
            _load_egl(client)

    @property
    def intrinsics(self) -> Intrinsics:
        return calibrate(self.config)

    def render(self, world_from_camera: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Returns (rgb uint8 HxWx3, depth float32 HxW metres, seg int32 HxW body ids, -1 = none)."""
        from sim._pybullet import pb  # lazy: Intrinsics and projections need no engine

        eye = world_from_camera[:3, 3]
        forward, down = world_from_camera[:3, 2], world_from_camera[:3, 1]
        view = pb.computeViewMatrix(list(eye), list(eye + forward), list(-down))
        res = self.config.resolution
        _, _, rgba, depth_buffer, seg = pb.getCameraImage(
            res,
            res,
            view,
            self._projection,
            shadow=int(self.config.shadows),
            lightDirection=list(LIGHT_DIRECTION),
            renderer=self._renderer,
            physicsClientId=self.client,
        )
        rgba = np.asarray(rgba, dtype=np.uint8).reshape(res, res, 4)
        near, far = self.config.near_m, self.config.far_m
        zbuf = np.asarray(depth_buffer, dtype=np.float32).reshape(res, res)
        depth = (far * near / (far - (far - near) * zbuf)).astype(np.float32)
        seg = np.asarray(seg, dtype=np.int32).reshape(res, res)
        return np.ascontiguousarray(rgba[..., :3]), depth, seg


def _load_egl(client: int) -> None:
    from sim._pybullet import pb  # lazy: Intrinsics and projections need no engine

    egl = pkgutil.get_loader("eglRenderer")
    plugin = pb.loadPlugin(egl.get_filename(), "_eglRendererPlugin", physicsClientId=client) if egl else -1
    if plugin < 0:
        raise UsageError(
            "camera.renderer=egl: pybullet's EGL plugin failed to load (no GPU or no EGL driver here); "
            "use camera.renderer=tiny for the CPU renderer"
        )


# Calibration: a camera at (0, 0, 1.5) sees the floor z = 0 and the walls x = 3 and
# y = 2.5 from two poses (yaw, horizon), obliquely, so that every parameter shows.
_CALIBRATION_VIEWS = ((0.6, math.radians(30.0)), (0.9, math.radians(-10.0)))
_CALIBRATION_PLANES = (((0.0, 0.0, 1.0), 0.0), ((1.0, 0.0, 0.0), 3.0), ((0.0, 1.0, 0.0), 2.5))  # n . p = d
_SNAP_PX = 1.0 / 64.0  # fitted values are rounded to this: exact binary fractions, the same on every machine


def calibrate(config: CameraConfig) -> Intrinsics:
    """The intrinsics ``config``'s renderer really draws with, fitted to rendered planes (cached per setting)."""
    return _calibrate(
        config.resolution, float(config.fov_deg), float(config.near_m), float(config.far_m), config.renderer
    )


@functools.cache
def _calibrate(resolution: int, fov_deg: float, near_m: float, far_m: float, renderer: str) -> Intrinsics:
    from sim._pybullet import pb  # lazy: Intrinsics and projections need no engine

    client = pb.connect(pb.DIRECT)  # a scratch client: the world's own is never touched
    try:
        config = CameraConfig(resolution, fov_deg, 1.5, near_m, far_m, renderer)
        camera = Renderer(client, config)
        planes = {}
        for normal, offset in _CALIBRATION_PLANES:
            half = np.where(np.array(normal) > 0, 0.5, 20.0)  # a slab 1 m thick behind the plane
            shape = pb.createVisualShape(pb.GEOM_BOX, halfExtents=list(half), physicsClientId=client)
            centre = np.array(normal) * (offset + (0.5 if offset > 0 else -0.5))
            planes[pb.createMultiBody(0, -1, shape, list(centre), physicsClientId=client)] = (np.array(normal), offset)
        rows, rhs = [], []
        for yaw, horizon in _CALIBRATION_VIEWS:
            pose = camera_pose(0.0, 0.0, yaw, horizon, 1.5)
            _, depth, seg = camera.render(pose)
            rot, eye = pose[:3, :3], pose[:3, 3]
            for body, (normal_w, offset) in planes.items():
                v, u = np.nonzero(_interior(seg == body))
                z = depth[v, u].astype(np.float64)
                n, d = rot.T @ normal_w, offset - normal_w @ eye  # the plane n . p = d in the camera frame
                # n0 (u - cx) z / fx + n1 (v - cy) z / fy + n2 z = d is linear in (1/fx, cx/fx, 1/fy, cy/fy)
                rows.append(np.stack([n[0] * u * z, -n[0] * z, n[1] * v * z, -n[1] * z], 1))
                rhs.append(d - n[2] * z)
    finally:
        pb.disconnect(client)
    a, b, c, e = np.linalg.lstsq(np.concatenate(rows), np.concatenate(rhs), rcond=None)[0]
    fitted = (1.0 / a, 1.0 / c, b / a, e / c)  # fx, fy, cx, cy
    return Intrinsics(resolution, resolution, *(round(x / _SNAP_PX) * _SNAP_PX for x in fitted))


def _interior(mask: np.ndarray) -> np.ndarray:
    """Pixels of a mask whose four neighbours are in it too (no samples across an edge)."""
    out = np.zeros_like(mask)
    out[1:-1, 1:-1] = mask[1:-1, 1:-1] & mask[:-2, 1:-1] & mask[2:, 1:-1] & mask[1:-1, :-2] & mask[1:-1, 2:]
    return out

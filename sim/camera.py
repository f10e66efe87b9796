"""The agent's camera: poses in the optical frame, intrinsics, and rendering.

Camera frame is OpenCV's (x right, y down, z forward), the convention Foxglove
uses too. Depth is metric z along the optical axis (not the ray length), so a
pixel (u, v) with depth z back-projects to ((u - cx) z / fx, (v - cy) z / fy, z).
"""

from __future__ import annotations

import math
import pkgutil
from dataclasses import dataclass

import numpy as np
import pybullet as pb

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
        f = (height / 2.0) / math.tan(math.radians(vertical_fov_deg) / 2.0)
        # OpenGL samples pixel centres, so integer pixel index u sits at (u + 0.5)
        # in continuous coordinates: the principal point is (W - 1) / 2.
        return cls(width, height, f, f, (width - 1) / 2.0, (height - 1) / 2.0)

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


class Renderer:
    """Renders RGB, metric depth and raw pybullet segmentation for a camera pose."""

    def __init__(self, client: int, config: CameraConfig):
        self.client = client
        self.config = config
        res = config.resolution
        self.intrinsics = Intrinsics.from_fov(res, res, config.fov_deg)
        self._projection = pb.computeProjectionMatrixFOV(config.fov_deg, 1.0, config.near_m, config.far_m)
        self._renderer = pb.ER_TINY_RENDERER
        if config.renderer == "egl":
            self._renderer = pb.ER_BULLET_HARDWARE_OPENGL
            self._load_egl()

    def _load_egl(self) -> None:
        egl = pkgutil.get_loader("eglRenderer")
        plugin = pb.loadPlugin(egl.get_filename(), "_eglRendererPlugin", physicsClientId=self.client) if egl else -1
        if plugin < 0:
            raise RuntimeError(
                "camera.renderer=egl: pybullet's EGL plugin failed to load (no GPU or no EGL driver here); "
                "use camera.renderer=tiny for the CPU renderer"
            )

    def render(self, world_from_camera: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Returns (rgb uint8 HxWx3, depth float32 HxW metres, seg int32 HxW body ids, -1 = none)."""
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
            lightDirection=[0.4, -0.3, 1.0],
            renderer=self._renderer,
            physicsClientId=self.client,
        )
        rgba = np.asarray(rgba, dtype=np.uint8).reshape(res, res, 4)
        near, far = self.config.near_m, self.config.far_m
        zbuf = np.asarray(depth_buffer, dtype=np.float32).reshape(res, res)
        depth = (far * near / (far - (far - near) * zbuf)).astype(np.float32)
        seg = np.asarray(seg, dtype=np.int32).reshape(res, res)
        return np.ascontiguousarray(rgba[..., :3]), depth, seg

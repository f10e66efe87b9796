"""Pictures of the world: the agent's views side by side and a top-down map.

Used by ``python -m sim.show`` and by ``rl.eval``'s episode videos.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from sim._pybullet import pb
from sim.world import World

PANEL = 320


def colorize_depth(depth: np.ndarray, max_m: float = 6.0) -> np.ndarray:
    scaled = (np.clip(depth / max_m, 0, 1) * 255).astype(np.uint8)
    return cv2.applyColorMap(255 - scaled, cv2.COLORMAP_VIRIDIS)[..., ::-1]


def id_colours(n: int) -> np.ndarray:
    """Distinct RGB colours for ids 0..n (0 = background, dark grey)."""
    hues = (np.arange(n + 1) * 0.618034) % 1.0
    hsv = np.stack([hues * 179, np.full(n + 1, 200), np.full(n + 1, 230)], -1).astype(np.uint8)[None]
    rgb = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0]
    rgb[0] = (40, 40, 40)
    return rgb


def top_down(world: World, scale: float) -> np.ndarray:
    """A plan of the room (RGB), ``scale`` pixels per metre, +y up."""
    spec = world.scene.spec
    pad = 10
    w, h = int(spec.width * scale) + 2 * pad, int(spec.depth * scale) + 2 * pad
    img = np.full((h, w, 3), 255, np.uint8)

    def px(x, y):
        return int(round(pad + x * scale)), int(round(h - pad - y * scale))

    floor = tuple(int(c * 255) for c in spec.floor_rgba[:3])
    cv2.rectangle(img, px(0, 0), px(spec.width, spec.depth), floor, -1)
    free = world.grid.free(with_movables=True)
    static = world.grid.free(with_movables=False)
    cell = world.grid.cell
    for i, j in np.argwhere(static):
        x0, y0 = i * cell, j * cell
        colour = (120, 200, 120) if free[i, j] else (230, 170, 90)  # reachable / blocked by a movable object
        cv2.rectangle(img, px(x0 + 0.03, y0 + 0.03), px(x0 + cell - 0.03, y0 + cell - 0.03), colour, -1)
    if spec.notch:
        x0, y0, x1, y1 = spec.notch
        cv2.rectangle(img, px(x0, y0), px(x1, y1), (60, 60, 60), -1)
    for item in spec.furniture:
        x0, y0, x1, y1 = item.footprint
        cv2.rectangle(img, px(x0, y0), px(x1, y1), (110, 90, 70), -1)
        cv2.putText(
            img, item.kind, (px(x0, y1)[0] + 2, px(x0, y1)[1] + 12), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (255, 255, 255), 1
        )
    cv2.rectangle(img, px(0, 0), px(spec.width, spec.depth), (30, 30, 30), 3)
    colours = id_colours(len(world.objects))
    for obj, pose in zip(world.objects, world.object_poses()):
        lo, hi = obj.spec.design.aabb()
        yaw = pb.getEulerFromQuaternion(pose[3:])[2]
        centre = (lo[:2] + hi[:2]) / 2 - obj.spec.design.center_of_mass()[:2]
        corners = (
            np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]]) - (lo[:2] + hi[:2]) / 2 + centre
        )
        rot = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
        world_xy = corners @ rot.T + pose[:2]
        poly = np.array([px(*p) for p in world_xy], np.int32)
        cv2.fillPoly(img, [poly], tuple(int(c) for c in colours[obj.id]))
        cv2.polylines(img, [poly], True, (0, 0, 0), 1)
        cv2.putText(
            img, f"{obj.id}:{obj.category}", px(pose[0] + 0.1, pose[1]), cv2.FONT_HERSHEY_SIMPLEX, 0.33, (0, 0, 0), 1
        )
    a = world.agent_pose
    half_fov = math.radians(world.config.camera.fov_deg) / 2
    reach = world.config.actions.reach_m
    for side in (-1, 1):
        end = (a.x + reach * math.cos(a.yaw + side * half_fov), a.y + reach * math.sin(a.yaw + side * half_fov))
        cv2.line(img, px(a.x, a.y), px(*end), (50, 50, 200), 1)
    cv2.circle(img, px(a.x, a.y), int(world.config.agent.radius_m * scale), (40, 40, 220), -1)
    cv2.arrowedLine(img, px(a.x, a.y), px(a.x + 0.4 * math.cos(a.yaw), a.y + 0.4 * math.sin(a.yaw)), (255, 255, 255), 2)
    return img


def _fit(img: np.ndarray, size: int) -> np.ndarray:
    h, w = img.shape[:2]
    s = size / max(h, w)
    img = cv2.resize(img, (max(1, int(w * s)), max(1, int(h * s))), interpolation=cv2.INTER_NEAREST)
    out = np.full((size, size, 3), 255, np.uint8)
    y, x = (size - img.shape[0]) // 2, (size - img.shape[1]) // 2
    out[y : y + img.shape[0], x : x + img.shape[1]] = img
    return out


def _titled(img: np.ndarray, title: str) -> np.ndarray:
    bar = np.full((24, img.shape[1], 3), 255, np.uint8)
    cv2.putText(bar, title, (6, 17), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1)
    return np.vstack([bar, img])


def contact_sheet(world: World) -> np.ndarray:
    """RGB | depth | segmentation | top-down, one row, RGB image."""
    obs = world.observe()
    seg = id_colours(len(world.objects))[obs.segmentation]
    spec = world.scene.spec
    visible = [o.id for o, v in zip(world.objects, world.visible_objects(obs)) if v]
    panels = [
        _titled(_fit(obs.rgb, PANEL), f"RGB {obs.rgb.shape[1]}x{obs.rgb.shape[0]}"),
        _titled(_fit(colorize_depth(obs.depth), PANEL), f"depth {obs.depth.min():.2f}-{obs.depth.max():.2f} m"),
        _titled(_fit(seg, PANEL), f"segmentation, reachable ids {visible}"),
        _titled(_fit(top_down(world, 60.0), PANEL), f"{spec.name} ({spec.split}) {spec.width}x{spec.depth} m"),
    ]
    return np.hstack(panels)

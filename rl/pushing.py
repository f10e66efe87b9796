"""What pushes the agent can make on an object, tried in the world: for ObjPlace's generator (a target a
push sequence is known to reach), its privileged pusher and the planners that use pybullet as their model.

A push moves the closest visible object within reach along the agent's forward or side axis, and the
agent's yaw is a multiple of 90 degrees, so a push sends an object along one of four world directions
(``quarter``: 0 = +x, 1 = +y, 2 = -x, 3 = -y). :func:`push_from` finds where the agent can stand to
make such a push (a free cell it can walk to, on the side the push needs, from which that object is the
one the push acts on); :func:`make_push` makes it in the world with the agent's body standing there.
Both change the world (the agent's pose; the objects): callers save and restore around them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.actions import Action
from sim.world import World

HEADINGS = ((1, 0), (0, 1), (-1, 0), (0, -1))  # cell step of each yaw quarter (RotateLeft adds one)
# a push along world direction q is made facing yaw quarter (q + offset) % 4 with this action: ahead from
# behind the object, or to a side from beside it (never pulled: the object would run into the agent)
PUSH_WAYS = ((0, Action.PushAhead), (1, Action.PushRight), (3, Action.PushLeft))
STANDS_TRIED = 18  # cells tried for one push, the shortest walk first (each try renders up to 3 views)
DISTURBED_M = 0.01  # another object moved this far was disturbed
EUCLIDEAN_WITHIN_M = 1.0  # below this static geodesic, an object's cost-to-go is the straight line


@dataclass(frozen=True)
class Push:
    """One push the agent can make: of ``object_id`` along world direction ``quarter``, standing on
    ``cell`` facing ``yaw_quarter`` with the camera at ``horizon``, ``walk`` grid steps away."""

    object_id: int
    quarter: int
    cell: tuple[int, int]
    yaw_quarter: int
    action: Action
    horizon: float
    walk: float


def object_cost_to_go(grid, xy, target) -> float:
    """How far an object at ``xy`` is from ``target`` for a pusher: the static geodesic from its nearest
    free cell (the way around the furniture), or the straight line once that is under
    EUCLIDEAN_WITHIN_M (the grid's 0.25 m cells are too coarse for the last push)."""
    euclidean = math.dist(xy, target)
    cell = grid.nearest_free_cell(float(xy[0]), float(xy[1]))
    geodesic = grid.geodesic(grid.center(*cell), target) if cell is not None else math.inf
    return euclidean if geodesic < EUCLIDEAN_WITHIN_M else max(geodesic, euclidean)


def push_from(world: World, object_id: int, quarter: int, from_cell, skip=(), render: bool = True) -> Push | None:
    """The push of ``object_id`` along ``quarter`` with the shortest walk from ``from_cell``, or None:
    a free cell reachable around the objects where they are now, behind the object (or beside it) along
    the heading the push needs, within reach, from which, at the start's camera pitch or one look down or
    up, that object is the closest visible one. ``skip``: (cell, yaw quarter) stands not to use.
    ``render=False``: "visible" read from the geometry instead of a rendered view (the object nearest
    among those within reach and inside the camera's horizontal field of view), about 20x cheaper, for a
    search's later pushes, which are planned again before they are made."""
    grid = world.grid
    reach = world.config.actions.reach_m
    ox, oy = world.object_poses()[object_id - 1, :2]
    walk_field = grid.distance_field(tuple(from_cell), with_movables=True) / grid.cell
    free = np.argwhere(grid.free(with_movables=True) & np.isfinite(walk_field))
    centres = (free + 0.5) * grid.cell
    walk = walk_field[free[:, 0], free[:, 1]]
    candidates = []
    for offset, action in PUSH_WAYS:
        yaw_q = (quarter + offset) % 4
        hx, hy = HEADINGS[yaw_q]
        along = (ox - centres[:, 0]) * hx + (oy - centres[:, 1]) * hy  # the object ahead, within reach
        across = (ox - centres[:, 0]) * -hy + (oy - centres[:, 1]) * hx
        ok = (along > 0.1) & (along <= reach + 0.3) & (np.abs(across) <= 0.4)
        candidates += [(walk[k] + 0.01 * along[k], k, yaw_q, action) for k in np.flatnonzero(ok)]
    for _, k, yaw_q, action in sorted(candidates, key=lambda c: c[:2])[:STANDS_TRIED]:
        cell = (int(free[k, 0]), int(free[k, 1]))
        if (cell, yaw_q) in skip:
            continue
        horizon = (
            _pushable_from(world, object_id, cell, yaw_q) if render else _nearest_ahead(world, object_id, cell, yaw_q)
        )
        if horizon is not None:
            return Push(object_id, quarter, cell, yaw_q, action, horizon, float(walk[k]))
    return None


def _pushable_from(world: World, object_id: int, cell, yaw_q: int) -> float | None:
    """The camera pitch (the start's, else one look down or up) at which ``object_id`` is the closest
    visible object in reach from ``cell`` facing ``yaw_q``; None if none."""
    x, y = world.grid.center(*cell)
    start = math.radians(world.config.agent.start_horizon_deg)
    look = math.radians(world.config.actions.look_deg)
    for horizon in (start, start + look, start - look):
        world.place_agent(x, y, yaw_q * math.pi / 2, horizon)
        visible = world.visible_objects()
        if not visible[object_id - 1]:
            continue
        distances = np.where(visible, world.object_distances(), np.inf)
        if int(np.argmin(distances)) == object_id - 1:
            return horizon
    return None


def _nearest_ahead(world: World, object_id: int, cell, yaw_q: int) -> float | None:
    """The start's camera pitch if ``object_id`` is, by geometry alone, the object a push from ``cell``
    facing ``yaw_q`` acts on: the nearest of those within reach whose centre lies inside the horizontal
    field of view. None otherwise."""
    x, y = world.grid.center(*cell)
    poses = world.object_poses()
    world.place_agent(x, y, yaw_q * math.pi / 2)
    distances = world.object_distances()
    bearing = np.arctan2(poses[:, 1] - y, poses[:, 0] - x) - yaw_q * math.pi / 2
    bearing = np.abs(np.remainder(bearing + math.pi, 2 * math.pi) - math.pi)
    half_fov = math.radians(world.config.camera.fov_deg) / 2
    seen = (bearing <= half_fov) & (distances <= world.config.actions.reach_m)
    if not seen[object_id - 1] or int(np.argmin(np.where(seen, distances, np.inf))) != object_id - 1:
        return None
    return math.radians(world.config.agent.start_horizon_deg)


def make_push(world: World, push: Push) -> tuple[bool, int]:
    """Make ``push`` in the world, the agent's body standing where it would; whether the world made it
    (a push ending in a physics anomaly is rolled back) and how many other objects it moved."""
    x, y = world.grid.center(*push.cell)
    world.place_agent(x, y, push.yaw_quarter * math.pi / 2, push.horizon)
    before = world.object_poses()[:, :3]
    hx, hy = HEADINGS[push.quarter]
    ok, *_ = world.push_object(push.object_id, np.array([hx, hy], dtype=np.float64))
    moved = np.linalg.norm(world.object_poses()[:, :3] - before, axis=1) > DISTURBED_M
    moved[push.object_id - 1] = False
    return ok, int(moved.sum())

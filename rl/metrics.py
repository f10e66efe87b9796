"""Rewards and metrics of one episode: SR, FDT and SPL done right.

- Shaping, FDT and L use the navigation grid with static occupancy only, so
  they are defined also while the way is blocked; whether a path is open (the
  ObsNav +-0.5 terms) uses the movable objects where they are now, recomputed
  after every push (the grid has no stale cache).
- "Path opened" compares reachability of the target cell as a whole before
  and after a push (not per coordinate), so the bonus comes once per opening.
- P in SPL counts only moves that happened: failed moves, turns, looks and
  pushes add nothing.
- Object geodesics start from the free cell nearest the object's centre.

Effort beside success, after iGibson's interactive-navigation metrics: the
pushes that moved something, the objects that end more than 1 cm from where
they started, and their total displacement in metres (iGibson's kinematic
disturbance). iGibson's effort efficiency, m_a L_a / (m_a L_a + sum_i m_i d_i),
weighs the agent's own path against the mass it displaced (d_i: each object's
start-to-end displacement; m_a: a nominal AGENT_MASS_KG, since our agent is
kinematic and has none; 1 when nothing moved); its Interactive Navigation
Score is the mean of that and path efficiency (our SPL).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from sim.actions import Action

if TYPE_CHECKING:  # (the tables' code reads the names below without loading a physics engine)
    from sim.world import StepResult, World

# what each test episode reports and rl.eval averages, per scene and overall (EpisodeTracker.metrics)
EFFORT_METRICS = ("pushes", "objects_disturbed", "displacement_m", "effort_efficiency", "ins")
EPISODE_METRICS = ("success", "fdt", "spl", "steps", *EFFORT_METRICS)
# ObjPlace's too: why agents fail there (the paper: other objects pushed into the object's way)
OBJPLACE_METRICS = ("distractors_moved", "route_blocked")

SUCCESS_M = 0.2
DISTURBED_M = 0.01  # an object counts as disturbed when it ends this far from where it started
AGENT_MASS_KG = 40.0  # nominal, for the effort efficiency only (iGibson uses its robot's mass)


class EpisodeTracker:
    def __init__(self, world: World, spec, rewards: dict[str, float]):
        self.world, self.spec, self.task = world, spec, spec.task
        self.rewards = rewards  # the task's terms: conf/task/<task>.yaml
        self.steps = 0
        self.path_m = 0.0
        self.success = False
        self.openings = 0
        self.pushes = 0  # pushes that went through (not refused, not rolled back)
        self.start_xyz = world.object_poses()[:, :3]
        self.distance = self._distance()
        self.open = self._path_open()

    # ---------------------------------------------------------- geometry ----
    def _subject_xy(self) -> tuple[float, float]:
        """The agent (ObsNav) or the object to move (ObjPlace)."""
        if self.task == "obsnav":
            a = self.world.agent_pose
            return a.x, a.y
        pose = self.world.object_poses()[self.spec.target_object]
        return float(pose[0]), float(pose[1])

    def _distance(self) -> float:
        """Static-grid geodesic distance of the subject to the target."""
        grid = self.world.grid
        x, y = self._subject_xy()
        if self.task == "objplace":
            cell = grid.nearest_free_cell(x, y)
            x, y = grid.center(*cell)
        return grid.geodesic((x, y), self.spec.target)

    def _path_open(self) -> bool:
        a = self.world.agent_pose
        return self.world.grid.reachable((a.x, a.y), self.spec.target)

    def euclidean_to_target(self) -> float:
        x, y = self._subject_xy()
        return math.hypot(x - self.spec.target[0], y - self.spec.target[1])

    # -------------------------------------------------------------- step ----
    def step(self, action: Action, result: StepResult) -> tuple[float, bool, dict]:
        self.steps += 1
        reward = self.rewards["step"]
        if action == Action.MoveAhead and result.success:
            self.path_m += self.world.config.actions.move_m
        new_distance = self._distance()
        if math.isfinite(new_distance) and math.isfinite(self.distance):
            reward += self.distance - new_distance
        self.distance = new_distance
        info = {}
        if action.is_push and result.success:
            self.pushes += 1
            now_open = self._path_open()
            if now_open and not self.open:
                reward += self.rewards["opened"]
                self.openings += 1
                info["path_opened"] = True
            elif self.open and not now_open:
                reward += self.rewards["closed"]
                info["path_closed"] = True
            self.open = now_open
        terminated = action == Action.End
        if terminated and self.euclidean_to_target() <= SUCCESS_M:
            self.success = True
            reward += self.rewards["success"]
        elif terminated:
            reward += self.rewards.get("failed_end", 0.0)  # absent from configs made before the term
        return reward, terminated, info

    def _disturbance(self) -> dict:
        moved = np.linalg.norm(self.world.object_poses()[:, :3] - self.start_xyz, axis=1)
        masses = np.array([o.spec.mass for o in self.world.objects])
        own, displaced = AGENT_MASS_KG * self.path_m, float((masses * moved).sum())
        return {
            "objects_disturbed": int((moved > DISTURBED_M).sum()),
            "displacement_m": float(moved.sum()),
            "effort_efficiency": own / (own + displaced) if own + displaced > 0 else 1.0,
        }

    def _objplace_metrics(self) -> dict:
        """The other objects that end more than DISTURBED_M from where they started, and whether the
        object's way to the target is blocked at the end: no path on the grid from its nearest free cell
        to the target with the other objects where they are (the agent's footprint stands for the
        object's; 1.0 blocked, 0.0 open)."""
        moved = np.linalg.norm(self.world.object_poses()[:, :3] - self.start_xyz, axis=1) > DISTURBED_M
        moved[self.spec.target_object] = False
        grid, x_y = self.world.grid, self._subject_xy()
        cell = grid.nearest_free_cell(*x_y)
        start = grid.center(*cell) if cell is not None else x_y
        open_ = grid.reachable_without(start, self.spec.target, [self.spec.target_object + 1])
        return {"distractors_moved": int(moved.sum()), "route_blocked": float(not open_)}

    def metrics(self) -> dict:
        """SR (as 0/1), FDT (m), SPL for this episode."""
        L = self.spec.shortest_path_m
        spl = float(self.success) * L / max(self.path_m, L) if L > 0 else float(self.success)
        task_metrics = self._objplace_metrics() if self.task == "objplace" else {}
        return {
            "success": float(self.success),
            "fdt": float(self.distance),
            "spl": spl,
            "steps": self.steps,
            "path_m": self.path_m,
            "openings": self.openings,
            "pushes": self.pushes,
            **(effort := self._disturbance()),
            "ins": (spl + effort["effort_efficiency"]) / 2,
            **task_metrics,
            "episode_id": self.spec.episode_id,
            "scene": self.spec.scene,
        }

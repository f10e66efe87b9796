"""Model-predictive agents: actions chosen by search over a dynamics model, no policy at all.

At every step the planner samples action sequences (the cross-entropy method over the nine actions
other than End: ``horizon`` steps, ``samples`` sequences, ``iterations`` refits to the ``elites``
best), rolls each through its model, scores where it leaves the world, takes the first action of the
best, and plans again after it. It calls End by rule: ObjPlace, when the object it sees (its
keypoints' centroid) is within ``end_radius_m`` of the target; ObsNav, when the goal is.

What it knows is what the env gives a NIE policy: the RGB-D view, the object keypoints computed from
it (rl.nie_inputs, the NIE's inputs), its own camera pose, the goal. It keeps the last seen keypoints
of every object slot in the world frame (a small memory), so objects out of view are still where it
last saw them, and the moves the world refused (a wall it walked into).

The models (``planner.model``), each a setting:

- ``engine``: a train_nie engine file (``planner.engine``): the NIE, the NIE without the visual
  feature, or any predictor of the dynamics benchmark. The keypoints of the slots in view are
  moved by the engine's prediction for each imagined action, from the camera of the imagined agent
  (the engine predicts in the camera frame after the action, ego-motion included); the slots out of
  view stay where they were. Imagined steps have no image: an engine that uses the visual feature
  gets the current view's for every step.
- ``ego``: ego-motion only: objects never move (the floor any engine has to beat).
- ``pybullet``: the world itself, privileged: a copy of the env's world, set to its state at every
  step (object poses and velocities, the agent), each sequence stepped in it between pybullet's
  ``saveState`` and ``restoreState``. What a perfect model gives this planner: the ceiling, so that
  planner and model are judged apart.

Imagined agents move as the actions say (0.25 m ahead, 90 degree turns, 30 degree looks); a move ahead
fails in imagination into a cell an object's keypoints cover (its footprint grown by the agent's
radius) or one the world refused before. The cost of a sequence is where it leaves things:

- ObjPlace: the object's distance to the target, plus ``approach_weight`` times the agent's distance
  to the object beyond reach (so that it walks to the object), plus ``distractor_weight`` per metre
  the other objects moved, plus ``view_weight`` where the object lies on the target but the imagined
  camera would not see it whole (End needs it whole in view: the planner steps back or looks to see it);
- ObsNav: the agent's distance to the goal.

All distances are straight lines: the learnt models know no walls, and the ceiling is given the same
cost, so that only the model differs.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import torch

from cli import UsageError
from nie_models.imagine import predict_after
from nie_models.keypoints import rigid_inverse
from rl.metrics import SUCCESS_M
from rl.nie_inputs import add_keypoints
from rl.rollout import to_tensors
from sim.actions import Action
from sim.camera import calibrate
from sim.catalog import CATEGORIES
from sim.vocab import NUM_CATEGORIES

MODELS = ("engine", "ego", "pybullet")
SEARCHED = tuple(a for a in Action if a != Action.End)  # End is called by rule


@dataclass
class PlannerConfig:
    """``rl.eval run=planner planner.model=...``: a model-predictive agent's settings."""

    model: str = "engine"  # engine (a train_nie engine: planner.engine) | ego (objects never move) | pybullet
    engine: str = "checkpoints/nie/bedrooms_64.pt"  # model=engine: train_nie's export (any predictor)
    horizon: int = 3  # actions per searched sequence
    samples: int = 64  # sequences per iteration
    iterations: int = 3  # CEM refits
    elites: int = 8  # the best sequences each refit keeps
    approach_weight: float = 0.3  # ObjPlace: per metre the agent is beyond reach of the object
    distractor_weight: float = 0.2  # ObjPlace: per metre the other objects moved
    # ObjPlace: the cost of an object on its target (within end_radius_m) that the imagined camera does not
    # see whole: End needs it whole in view, so the planner steps back or looks to see it (0: off)
    view_weight: float = 0.1
    end_radius_m: float = 0.15  # End when the seen object (ObjPlace) or the goal (ObsNav) is this close

    def __post_init__(self):
        if self.model not in MODELS:
            raise UsageError(f"planner.model={self.model!r}; valid: {', '.join(MODELS)}")
        for key in ("horizon", "samples", "iterations", "elites"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise UsageError(f"planner.{key}={value!r}; must be an integer >= 1")
        if self.elites > self.samples:
            raise UsageError(f"planner.elites={self.elites} must be <= planner.samples={self.samples}")
        for key in ("approach_weight", "distractor_weight", "view_weight"):
            if not getattr(self, key) >= 0:
                raise UsageError(f"planner.{key}={getattr(self, key)!r}; must be >= 0")
        if not 0 < self.end_radius_m <= SUCCESS_M:
            raise UsageError(f"planner.end_radius_m={self.end_radius_m!r}; must be in (0, {SUCCESS_M}]")


# ----------------------------------------------------------------------------------------- search ----


def cem(evaluate, horizon: int, actions: int, samples: int, iterations: int, elites: int, generator) -> list[int]:
    """The cross-entropy method over discrete sequences: ``evaluate`` (S, horizon) long -> (S,) costs.

    Each step's action has its own categorical distribution, uniform at first; each iteration draws
    ``samples`` sequences (the best so far among them), and refits the distributions to the ``elites``
    cheapest. Returns the cheapest sequence seen (ties: the first drawn)."""
    probs = torch.full((horizon, actions), 1.0 / actions)
    best, best_cost = None, math.inf
    for _ in range(iterations):
        seqs = torch.multinomial(probs, samples, replacement=True, generator=generator).T  # (S, H)
        if best is not None:
            seqs[0] = best
        costs = evaluate(seqs)
        k = int(torch.argmin(costs))
        if float(costs[k]) < best_cost:
            best, best_cost = seqs[k].clone(), float(costs[k])
        top = seqs[torch.argsort(costs, stable=True)[:elites]]
        counts = torch.stack([torch.bincount(top[:, h], minlength=actions) for h in range(horizon)]).float()
        probs = 0.1 * probs + 0.9 * counts / elites  # a little of the old: no action's probability hits 0
    return [int(a) for a in best]


# ----------------------------------------------------------------------------------------- agents ----


def camera_poses(agent: torch.Tensor, height: float) -> torch.Tensor:
    """(N, 4) x, y, yaw, horizon -> (N, 4, 4) world-from-camera (sim.camera.camera_pose, batched)."""
    x, y, yaw, h = agent.unbind(-1)
    cy, sy, ch, sh = yaw.cos(), yaw.sin(), h.cos(), h.sin()
    zero = torch.zeros_like(x)
    rot = torch.stack([sy, -sh * cy, cy * ch, -cy, -sh * sy, sy * ch, zero, -ch, -sh], -1).unflatten(-1, (3, 3))
    pose = torch.eye(4, dtype=agent.dtype).repeat(len(agent), 1, 1)
    pose[:, :3, :3] = rot
    pose[:, :3, 3] = torch.stack([x, y, torch.full_like(x, height)], -1)
    return pose


def transform(pose: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """(N, 4, 4) applied to (N, ..., 3)."""
    shape = points.shape
    flat = points.reshape(shape[0], -1, 3)
    return (flat @ pose[:, :3, :3].transpose(1, 2) + pose[:, None, :3, 3]).reshape(shape)


def centres(points: torch.Tensor) -> torch.Tensor:
    """(N, C, K, 3) keypoints -> (N, C, 2): the middle of each slot's box on the floor. Nearer the
    object's centre than the points' mean (measured on ObjPlace episodes, the object whole in view:
    median 2 cm against 6 cm): the extreme mask pixels lie on the side facing the camera."""
    xy = points[..., :2]
    return (xy.amin(-2) + xy.amax(-2)) / 2


@dataclass
class Imagined:
    """A batch of imagined worlds: the agent and the object slots' keypoints in the world frame."""

    agent: torch.Tensor  # (N, 4) float64: x, y, yaw, horizon
    points: torch.Tensor  # (N, C, K, 3) float64, world frame
    known: torch.Tensor  # (N, C) bool: slots seen now or remembered
    moving: torch.Tensor  # (N, C) bool: slots the model moves (those in view now)


class Agent:
    """What every model shares: the memory, the agent's own motion, the cost, End, the search."""

    def __init__(self, cfg: PlannerConfig, world_config, generator_seed: int = 0):
        self.cfg = cfg
        self.actions_cfg, self.agent_cfg = world_config.actions, world_config.agent
        self.height, self.grid_m = world_config.camera.height_m, world_config.grid_m
        self.intrinsics = calibrate(world_config.camera)  # what the renderer draws with
        self.seed = generator_seed
        self.step_seconds: list[float] = []

    # ------------------------------------------------------------------------ episode ----
    def reset(self, env, obs: dict, index: int) -> None:
        self.task, self.env, self.step_seconds = env.task, env, []
        entropy = int(np.random.SeedSequence([self.seed, index]).generate_state(1, np.uint64)[0] >> 1)
        self.generator = torch.Generator().manual_seed(entropy)  # the episode's own draws, as rl.eval's
        self.memory = torch.zeros(NUM_CATEGORIES, 8, 3, dtype=torch.float64)
        self.remembered = torch.zeros(NUM_CATEGORIES, dtype=torch.bool)
        self.refused: set[tuple[int, int, int]] = set()  # (cell i, cell j, yaw quarter) a move ahead failed from
        self.previous: tuple | None = None
        self.target = self._target(obs)
        self.slot = int(obs["category"]) - 1 if self.task == "objplace" else -1

    def _target(self, obs: dict) -> tuple[float, float]:
        x, y, yaw, _ = self.pose(obs)
        distance, angle = (float(v) for v in obs["goal"])
        return x + distance * math.cos(yaw + angle), y + distance * math.sin(yaw + angle)

    def pose(self, obs: dict) -> tuple[float, float, float, float]:
        """The agent's x, y, yaw, horizon from its camera pose (its odometry)."""
        cam = np.asarray(obs["camera_pose"])
        forward = cam[:3, 2]
        yaw = math.atan2(forward[1], forward[0])
        quarter = math.pi / 2
        yaw = round(yaw / quarter) * quarter
        look = math.radians(self.actions_cfg.look_deg)
        horizon = round(math.asin(max(-1.0, min(1.0, -forward[2]))) / look) * look
        return float(cam[0, 3]), float(cam[1, 3]), yaw, horizon

    def observe(self, obs: dict) -> dict:
        """Keypoints of the slots in view (camera frame) and the world frame; the memory updated."""
        batch = add_keypoints(to_tensors({k: np.asarray(v)[None] for k, v in obs.items()}))
        mask = batch["keypoint_mask"][0].bool()
        cam = torch.as_tensor(np.asarray(obs["camera_pose"]), dtype=torch.float64)[None]
        world = transform(cam, batch["keypoints"].double())[0]
        self.memory[mask], self.remembered = world[mask], self.remembered | mask
        return {"batch": batch, "mask": mask, "world": world}

    def _note_refusal(self, obs: dict) -> None:
        """A move ahead that left the agent where it was: that cell and heading are walled."""
        if self.previous is None:
            return
        (x, y, yaw, _), action = self.previous
        now = self.pose(obs)
        if action == Action.MoveAhead and math.hypot(now[0] - x, now[1] - y) < 0.01:
            self.refused.add((*self._cell(x, y), self._quarter(yaw)))

    def _cell(self, x: float, y: float) -> tuple[int, int]:
        return int(math.floor(x / self.grid_m)), int(math.floor(y / self.grid_m))

    @staticmethod
    def _quarter(yaw: float) -> int:
        return round(yaw / (math.pi / 2)) % 4

    # ---------------------------------------------------------------------------- act ----
    def act(self, obs: dict) -> int:
        """The next action: End by rule, else the first of the best searched sequence."""
        began = time.perf_counter()
        self._note_refusal(obs)
        seen = self.observe(obs)
        if self._should_end(seen, obs):
            action = int(Action.End)
        else:
            root = self._root(obs, seen)
            plan = cem(
                lambda seqs: self.evaluate(root, seqs),
                self.cfg.horizon,
                len(SEARCHED),
                self.cfg.samples,
                self.cfg.iterations,
                self.cfg.elites,
                self.generator,
            )
            action = int(SEARCHED[plan[0]])
        self.previous = (self.pose(obs), Action(action))
        self.step_seconds.append(time.perf_counter() - began)
        return action

    def _should_end(self, seen: dict, obs: dict) -> bool:
        if self.task == "obsnav":
            return float(obs["goal"][0]) <= self.cfg.end_radius_m
        if not seen["mask"][self.slot] or not self._whole_in_view(obs):
            return False  # (a cut-off object's keypoints are those of the part in view)
        centre = centres(seen["world"][None])[0, self.slot]
        return math.dist((float(centre[0]), float(centre[1])), self.target) <= self.cfg.end_radius_m

    def _whole_in_view(self, obs: dict) -> bool:
        """Whether no pixel of the object's category touches the image's border."""
        ids = np.asarray(obs["object_ids"])
        lut = np.append(-1, np.asarray(obs["object_category"]))  # id -> category (0: none)
        border = np.concatenate([ids[0], ids[-1], ids[:, 0], ids[:, -1]])
        return not (lut[border] == self.slot).any()

    def _root(self, obs: dict, seen: dict) -> dict:
        return {"obs": obs, "seen": seen, "agent": torch.tensor(self.pose(obs), dtype=torch.float64)}

    # ------------------------------------------------------------------ imagination ----
    def imagined(self, root: dict, n: int) -> Imagined:
        seen = root["seen"]
        points = torch.where(seen["mask"][:, None, None], seen["world"], self.memory)
        return Imagined(
            root["agent"].repeat(n, 1),
            points.repeat(n, 1, 1, 1),
            self.remembered.repeat(n, 1),
            seen["mask"].repeat(n, 1),
        )

    def move_agent(self, state: Imagined, actions: torch.Tensor) -> torch.Tensor:
        """The imagined agents after ``actions`` (N,): moves ahead that are not blocked, turns, looks."""
        x, y, yaw, horizon = state.agent.clone().unbind(-1)
        quarter = math.pi / 2
        yaw = yaw + quarter * ((actions == Action.RotateLeft).double() - (actions == Action.RotateRight).double())
        look = math.radians(self.actions_cfg.look_deg)
        lo, hi = math.radians(self.actions_cfg.horizon_min_deg), math.radians(self.actions_cfg.horizon_max_deg)
        new_h = horizon + look * ((actions == Action.LookDown).double() - (actions == Action.LookUp).double())
        horizon = torch.where((new_h >= lo - 1e-6) & (new_h <= hi + 1e-6), new_h, horizon)
        ahead = actions == Action.MoveAhead
        nx = x + self.actions_cfg.move_m * yaw.cos().round()
        ny = y + self.actions_cfg.move_m * yaw.sin().round()
        free = ~self._blocked(state, nx, ny) & ~self._refused(x, y, yaw)
        x, y = torch.where(ahead & free, nx, x), torch.where(ahead & free, ny, y)
        return torch.stack([x, y, torch.remainder(yaw + math.pi, 2 * math.pi) - math.pi, horizon], -1)

    def _blocked(self, state: Imagined, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """(N,) whether the cell centred at (x, y) lies in an object's keypoint box grown by the agent's radius."""
        r = self.agent_cfg.radius_m
        lo = state.points[..., :2].amin(2) - r  # (N, C, 2)
        hi = state.points[..., :2].amax(2) + r
        at = torch.stack([x, y], -1)[:, None]
        inside = ((at > lo) & (at < hi)).all(-1) & state.known
        return inside.any(-1)

    def _refused(self, x, y, yaw) -> torch.Tensor:
        if not self.refused:
            return torch.zeros(len(x), dtype=torch.bool)
        return torch.tensor(
            [
                (*self._cell(float(a), float(b)), self._quarter(float(c))) in self.refused
                for a, b, c in zip(x.tolist(), y.tolist(), yaw.tolist())
            ]
        )

    def cost(self, state: Imagined, start: torch.Tensor) -> torch.Tensor:
        """(N,) the cost of the imagined worlds; ``start``: the object points where the search began."""
        tx, ty = self.target
        if self.task == "obsnav":
            return torch.hypot(state.agent[:, 0] - tx, state.agent[:, 1] - ty)
        centre = centres(state.points)  # (N, C, 2)
        if not bool(state.known[0, self.slot]):  # the object not seen yet: turn and look (nothing to score)
            return torch.zeros(len(state.agent), dtype=torch.float64)
        obj = centre[:, self.slot]
        to_target = torch.hypot(obj[:, 0] - tx, obj[:, 1] - ty)
        reach = self.actions_cfg.reach_m - 0.25
        agent_gap = (torch.hypot(state.agent[:, 0] - obj[:, 0], state.agent[:, 1] - obj[:, 1]) - reach).clamp(min=0)
        moved = torch.linalg.norm(centre - centres(start[None]), dim=-1) * state.known
        moved[:, self.slot] = 0
        cost = to_target + self.cfg.approach_weight * agent_gap + self.cfg.distractor_weight * moved.sum(-1)
        if self.cfg.view_weight:
            unseen = (to_target <= self.cfg.end_radius_m) & ~self._in_view(state, state.points[:, self.slot])
            cost = cost + self.cfg.view_weight * unseen
        return cost

    def _in_view(self, state: Imagined, points: torch.Tensor) -> torch.Tensor:
        """(N,) whether all of ``points`` (N, K, 3), world frame, project inside the imagined camera's image
        (a pixel in from its border: a cut-off object's keypoints lie on the border)."""
        local = transform(rigid_inverse(camera_poses(state.agent, self.height)), points)
        z = local[..., 2].clamp(min=1e-6)
        k = self.intrinsics
        u, v = k.fx * local[..., 0] / z + k.cx, k.fy * local[..., 1] / z + k.cy
        inside = (u >= 1) & (u <= k.width - 2) & (v >= 1) & (v <= k.height - 2) & (local[..., 2] > 0.05)
        return inside.all(-1)

    def evaluate(self, root: dict, seqs: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError


class EgoPlanner(Agent):
    """Ego-motion only: the objects never move, the agent does."""

    def step_objects(self, root: dict, state: Imagined, actions: torch.Tensor, after: torch.Tensor) -> torch.Tensor:
        return state.points

    def evaluate(self, root: dict, seqs: torch.Tensor) -> torch.Tensor:
        state = self.imagined(root, len(seqs))
        start = state.points[0].clone()
        for h in range(seqs.shape[1]):
            actions = torch.as_tensor([int(SEARCHED[a]) for a in seqs[:, h].tolist()])
            after = self.move_agent(state, actions)
            points = self.step_objects(root, state, actions, after)
            state = Imagined(after, points, state.known, state.moving)
        return self.cost(state, start)


class EnginePlanner(EgoPlanner):
    """A train_nie engine moves the slots in view, seen from the imagined camera before and after."""

    def __init__(self, cfg: PlannerConfig, world_config, generator_seed: int = 0):
        super().__init__(cfg, world_config, generator_seed)
        from nie_models.checkpoint import load_nie

        self.engine, self.encoder, self.meta = load_nie(cfg.engine)
        self.engine.eval()
        if self.meta["resolution"] != world_config.camera.resolution:
            raise UsageError(
                f"planner.engine={cfg.engine} was trained at {self.meta['resolution']} px; evaluate at that resolution"
            )

    def _root(self, obs: dict, seen: dict) -> dict:
        root = super()._root(obs, seen)
        root["visual"] = None
        if self.engine.config.use_visual:  # the current view's, for every imagined step (they have no image)
            batch = seen["batch"]
            rgb = batch["rgb"].permute(0, 3, 1, 2)
            depth = batch["depth"].permute(0, 3, 1, 2)
            with torch.no_grad():
                root["visual"] = self.encoder(rgb, depth)
        return root

    @torch.no_grad()
    def step_objects(self, root: dict, state: Imagined, actions: torch.Tensor, after: torch.Tensor) -> torch.Tensor:
        n = len(actions)
        before_cam, after_cam = camera_poses(state.agent, self.height), camera_poses(after, self.height)
        local = transform(rigid_inverse(before_cam), state.points).float()
        visual = None if root["visual"] is None else root["visual"].expand(n, -1)
        # the ego-exact engine computes the camera after the action itself (and may judge a MoveAhead refused)
        camera = before_cam.double() if self.engine.needs_camera else None
        chosen, engine_after = predict_after(self.engine, local, state.moving, actions, visual, camera)
        moved = transform(after_cam if engine_after is None else engine_after, chosen.double())
        return torch.where(state.moving[..., None, None], moved, state.points)


class PybulletPlanner(Agent):
    """The world itself: a privileged copy of the env's world, every sequence stepped in it."""

    def __init__(self, cfg: PlannerConfig, world_config, generator_seed: int = 0):
        super().__init__(cfg, world_config, generator_seed)
        self.world_config = world_config
        self.copy = None

    def reset(self, env, obs: dict, index: int) -> None:
        from rl.tasks import load_episode
        from sim.world import World

        super().reset(env, obs, index)
        if self.copy is None:
            self.copy = World(self.world_config)
        load_episode(self.copy, env.spec_now)

    def _sync(self) -> None:
        """The copy set to the env's state now: objects (poses, velocities, grid cells) and the agent."""
        self.copy.restore_objects(self.env.world.save_objects())
        a = self.env.world.agent_pose
        self.copy.place_agent(a.x, a.y, a.yaw, a.horizon, check_free=False)

    def _root(self, obs: dict, seen: dict) -> dict:
        self._sync()
        return super()._root(obs, seen) | {"costs": {}}  # the world is deterministic: a sequence's cost, once

    def evaluate(self, root: dict, seqs: torch.Tensor) -> torch.Tensor:
        known = root["costs"]
        todo = sorted({tuple(seq) for seq in seqs.tolist()} - known.keys())
        known.update(zip(todo, self._rollouts(todo)))
        return torch.tensor([known[tuple(seq)] for seq in seqs.tolist()], dtype=torch.float64)

    def _rollouts(self, seqs: list[tuple[int, ...]]) -> list[float]:
        from sim._pybullet import pb

        world, c = self.copy, self.copy.client
        start_points = self._points()
        agent = world.agent_pose
        cells = world.save_objects()[1]
        costs = []
        for seq in seqs:
            saved = pb.saveState(physicsClientId=c)
            for a in seq:
                world.act(SEARCHED[a])
            costs.append(float(self.cost(self._state(), start_points)[0]))
            pb.restoreState(stateId=saved, physicsClientId=c)
            pb.removeState(saved, physicsClientId=c)
            world._objects_changed()
            for object_id, blocked in cells.items():
                world.grid.set_object_cells(object_id, blocked)
            world.place_agent(agent.x, agent.y, agent.yaw, agent.horizon, check_free=False)
        return costs

    def _points(self) -> torch.Tensor:
        """Every object as 8 points at its centre, in the slot of its category (the cost reads centres)."""
        points = torch.zeros(NUM_CATEGORIES, 8, 3, dtype=torch.float64)
        for obj, pose in zip(self.copy.objects, self.copy.object_poses()):
            points[CATEGORIES.index(obj.category)] = torch.as_tensor(pose[:3])
        return points

    def _state(self) -> Imagined:
        a = self.copy.agent_pose
        known = torch.zeros(1, NUM_CATEGORIES, dtype=torch.bool)
        known[0, [CATEGORIES.index(o.category) for o in self.copy.objects]] = True
        agent = torch.tensor([[a.x, a.y, a.yaw, a.horizon]], dtype=torch.float64)
        return Imagined(agent, self._points()[None], known, known)

    def close(self) -> None:
        if self.copy is not None:
            self.copy.close()
            self.copy = None


PLANNERS = {"engine": EnginePlanner, "ego": EgoPlanner, "pybullet": PybulletPlanner}


def make_planner(cfg: PlannerConfig, world_config, seed: int = 0) -> Agent:
    return PLANNERS[cfg.model](cfg, world_config, seed)

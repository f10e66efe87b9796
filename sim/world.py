"""The simulated world: a scene, movable objects, the agent and its 10 actions.

A :class:`World` owns one pybullet client (DIRECT, no window). Typical use::

    world = World(WorldConfig())
    world.load_scene("kitchen_01")
    world.spawn_random_objects(5, rng)
    world.place_agent_random(rng)
    result = world.step(Action.PushAhead)

Navigation actions are kinematic (no physics runs: objects are at rest).
Pushes change the pushed object's velocity along the agent's axis and run
physics until every movable object is at rest, bounded by
``physics.settle_max_s``. A push whose outcome is physically implausible (an
object left the room, fell through the floor, got a NaN pose or never came to
rest) is rolled back and reported in ``StepResult.anomalies``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cli import UsageError
from sim._pybullet import pb
from sim.actions import PUSH_DIRECTIONS, Action
from sim.camera import Intrinsics, Renderer, camera_pose
from sim.catalog import CATEGORIES, VARIANTS, ObjectSpec, object_spec
from sim.config import WorldConfig
from sim.navgrid import NavGrid
from sim.scenes import WALL_HEIGHT, SceneSpec, scene_spec
from sim.shapes import BOX, BodyDesign, Part, build_body, lowest_point, split_static
from sim.textures import texture_file

WALL_THICKNESS = 0.1
PARKED = (0.0, 0.0, -50.0)  # where the collision probe waits between queries


@dataclass(frozen=True)
class AgentPose:
    x: float
    y: float
    yaw: float  # radians, heading from +x towards +y
    horizon: float  # radians, camera pitch, positive looks down

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.yaw, self.horizon])


@dataclass(frozen=True)
class MovableObject:
    id: int  # 1..N in spawn order; the value in segmentation images
    body: int  # pybullet body id
    spec: ObjectSpec

    @property
    def category(self) -> str:
        return self.spec.category


@dataclass
class Observation:
    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32, metres along the optical axis
    segmentation: np.ndarray  # (H, W) int32 movable-object id, 0 = no movable object


@dataclass(frozen=True)
class Anomaly:
    """A physically implausible outcome that rolls a push back (or refuses a spawn)."""

    kind: str  # one of ANOMALY_KINDS
    text: str  # for people: which object, how far

    def __str__(self) -> str:
        return self.text


from sim.vocab import ANOMALY_KINDS  # noqa: E402, F401  (the names, without pybullet, for data/)


@dataclass
class StepResult:
    action: Action
    success: bool
    observation: Observation  # after the action
    agent: AgentPose  # after the action
    camera: np.ndarray  # 4x4 world-from-camera after the action
    object_poses: np.ndarray  # (N, 7) position + quaternion (x, y, z, w), row k = object id k + 1
    object_visible: np.ndarray  # (N,) bool, visible and within reach after the action
    pushed_object: int | None = None
    message: str = ""  # why the action failed, if it did
    anomalies: tuple[Anomaly, ...] = ()
    settle_steps: int = 0


@dataclass
class _Scene:
    spec: SceneSpec
    static_bodies: list[int] = field(default_factory=list)  # [0] is the floor


class World:
    def __init__(self, config: WorldConfig | None = None):
        self.config = (config or WorldConfig()).validate()
        self.client = pb.connect(pb.DIRECT)
        self.renderer: Renderer | None = None
        self.scene: _Scene | None = None
        self.objects: list[MovableObject] = []
        self.grid: NavGrid | None = None
        self._cell = (0, 0)
        self._yaw_quarters = 0
        self._look_steps = 0
        self._obs: Observation | None = None
        self._seg_lut = np.zeros(1, dtype=np.int32)
        self._poses: np.ndarray | None = None  # object poses and bounds, cached while nothing moves
        self._aabbs: np.ndarray | None = None
        self._camera_key = None
        self.anomaly_count = 0
        self.spawn_failures: list[str] = []  # objects the last spawn_random_objects could not place, and why

    # ------------------------------------------------------------ setup ----
    def load_scene(self, scene: str | SceneSpec, static_free=None) -> None:
        """Build a scene from scratch (removes objects and the agent).

        ``static_free(world, spec)`` computes the static grid in this world; by
        default it comes from :func:`_static_free`'s scratch world.
        """
        spec = scene if isinstance(scene, SceneSpec) else scene_spec(scene)
        cfg = self.config
        c = self.client
        pb.resetSimulation(physicsClientId=c)
        pb.setGravity(0, 0, -9.81, physicsClientId=c)
        pb.setPhysicsEngineParameter(
            fixedTimeStep=cfg.physics.timestep_s, numSolverIterations=cfg.physics.solver_iterations, physicsClientId=c
        )
        self.scene = _Scene(spec)
        self.renderer = Renderer(c, cfg.camera)
        self._build_statics(spec)
        r, h = cfg.agent.radius_m, cfg.agent.height_m
        agent_shape = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=r, height=h - 0.02, physicsClientId=c)
        # No visual shape: the camera sits inside this cylinder.
        self._agent_body = pb.createMultiBody(0, agent_shape, -1, PARKED, physicsClientId=c)
        self._probe = pb.createMultiBody(0, agent_shape, -1, PARKED, physicsClientId=c)
        self._agent_z = h / 2 + 0.01
        self.objects = []
        self._seg_lut = np.zeros(1, dtype=np.int32)
        self._static_aabbs = [pb.getAABB(b, physicsClientId=c) for b in self.scene.static_bodies[1:]]
        free = static_free(self, spec) if static_free else _static_free(spec, cfg)
        self.grid = NavGrid(free, cfg.grid_m)
        self._camera_key = None
        self._objects_changed()

    def _build_statics(self, spec: SceneSpec) -> None:
        """Floor, ceiling, walls and furniture of a scene (into self.scene.static_bodies)."""
        c = self.client
        textures = {name: pb.loadTexture(texture_file(name), physicsClientId=c) for name in ("boards", "plaster")}
        for design, position, yaw, texture in _structure(spec):
            for chunk in split_static(design):
                body, _ = build_body(c, chunk, position, pb.getQuaternionFromEuler((0, 0, yaw)))
                if texture:
                    pb.changeVisualShape(body, -1, textureUniqueId=textures[texture], physicsClientId=c)
                self.scene.static_bodies.append(body)

    def _probe_hits(self, x: float, y: float, bodies_with_aabbs) -> bool:
        """Would the agent's cylinder at (x, y) touch any of these bodies?"""
        r = self.config.agent.radius_m
        candidates = [
            b
            for b, (lo, hi) in bodies_with_aabbs
            if lo[0] - r <= x <= hi[0] + r and lo[1] - r <= y <= hi[1] + r and lo[2] <= self.config.agent.height_m
        ]
        if not candidates:
            return False
        c = self.client
        pb.resetBasePositionAndOrientation(self._probe, (x, y, self._agent_z), (0, 0, 0, 1), physicsClientId=c)
        return any(pb.getClosestPoints(self._probe, b, 0.0, physicsClientId=c) for b in candidates)

    def _park_probe(self) -> None:
        pb.resetBasePositionAndOrientation(self._probe, PARKED, (0, 0, 0, 1), physicsClientId=self.client)

    def spawn_object(self, category: str, variant: int, x: float, y: float, yaw: float = 0.0) -> int:
        """Put a movable object on the floor at (x, y); returns its id.

        Raises ValueError if it would overlap a wall, furniture, another object
        or the agent, or if it does not come to rest where it was put.
        """
        self._require_scene()
        spec = object_spec(category, variant)
        c = self.client
        body, _ = build_body(
            c, spec.design, (x, y, 0.002), pb.getQuaternionFromEuler((0, 0, yaw)), sleeping=self.config.physics.sleeping
        )
        others = self.scene.static_bodies[1:] + [o.body for o in self.objects] + [self._agent_body]
        blocker = next((b for b in others if pb.getClosestPoints(body, b, 0.0, physicsClientId=c)), None)
        if blocker is not None or not self.scene.spec.inside(x, y):
            pb.removeBody(body, physicsClientId=c)
            raise UsageError(f"cannot spawn {category} v{variant} at ({x:.2f}, {y:.2f}): the place is not free floor")
        obj = MovableObject(len(self.objects) + 1, body, spec)
        self.objects.append(obj)
        self._objects_changed()
        self._label_body(body, obj.id)
        before = self.object_poses()
        steps, settled = self._settle()
        anomalies = self._anomalies(settled)
        after = self.object_poses()
        if anomalies or np.linalg.norm(after[:, :2] - before[:, :2], axis=1).max() > 0.05:
            self._remove_last_object()
            raise UsageError(
                f"{category} v{variant} at ({x:.2f}, {y:.2f}) did not rest in place: "
                + ("; ".join(map(str, anomalies)) or "it moved")
            )
        moved = np.abs(after - before).max(axis=1) > 1e-5
        moved[-1] = True  # the new object's cells are not on the grid yet
        self._update_object_cells([o for o, m in zip(self.objects, moved) if m])
        self._obs = None
        return obj.id

    def remove_last_object(self) -> None:
        """Take the most recently spawned object out of the world."""
        self._require_scene()
        if not self.objects:
            raise UsageError("there is no object to remove")
        self._remove_last_object()
        self.grid.set_object_cells(len(self.objects) + 1, np.zeros((0, 2), dtype=np.int64))

    def save_objects(self) -> tuple[list[tuple], dict]:
        """A snapshot of every object's pose and velocity and the grid cells each blocks, for
        :meth:`restore_objects`."""
        return self._snapshot(), {o.id: self.grid.object_cells(o.id).copy() for o in self.objects}

    def restore_objects(self, snapshot: tuple[list[tuple], dict]) -> None:
        """Put every object back where a snapshot saw it, and the grid cells they block with them (the
        cells are a function of the poses: restored, not computed again, which costs more than a push)."""
        bodies, cells = snapshot
        self._restore(bodies)
        for object_id, blocked in cells.items():
            self.grid.set_object_cells(object_id, blocked)

    def set_state(self, objects: list[tuple[str, int]], poses: np.ndarray, agent: np.ndarray) -> None:
        """Put objects and the agent exactly where a record saw them, for re-rendering.

        ``objects``: (category, variant) of ids 1..N in order, ``poses`` (N, 7) as
        :meth:`object_poses` gives them, ``agent`` (x, y, yaw, horizon) as
        ``AgentPose.as_array``. No physics runs and nothing is checked: the state
        is taken as stored. The objects are rebuilt when their list differs from
        the world's, else only moved. For rendering: the navigation grid keeps
        its object cells (their contact queries would cost more than the render),
        so load the scene again before stepping this world.
        """
        self._require_scene()
        c = self.client
        if [(o.category, o.spec.variant) for o in self.objects] != list(objects):
            while self.objects:
                self._remove_last_object()
            for category, variant in objects:
                spec = object_spec(category, variant)
                sleeping = self.config.physics.sleeping
                body, _ = build_body(c, spec.design, (0.0, 0.0, 0.0), (0, 0, 0, 1), sleeping=sleeping)
                self.objects.append(MovableObject(len(self.objects) + 1, body, spec))
                self._label_body(body, len(self.objects))
        for obj, pose in zip(self.objects, np.asarray(poses, dtype=np.float64)):
            pb.resetBasePositionAndOrientation(obj.body, pose[:3].tolist(), pose[3:].tolist(), physicsClientId=c)
        self._objects_changed()
        x, y, yaw, horizon = (float(v) for v in agent)
        self._cell = self.grid.cell_of(x, y)
        self._yaw_quarters = int(round(yaw / (math.pi / 2))) % 4
        self._look_steps = int(round(horizon / math.radians(self.config.actions.look_deg)))
        self._move_agent_body()
        self._camera_key = None

    def _label_body(self, body: int, object_id: int) -> None:
        """Segmentation images show ``object_id`` where the renderer sees ``body``."""
        lut = np.zeros(max(body, int(self._seg_lut.size) - 2) + 2, dtype=np.int32)
        lut[: self._seg_lut.size] = self._seg_lut
        lut[body + 1] = object_id
        self._seg_lut = lut

    def _remove_last_object(self) -> None:
        obj = self.objects.pop()
        self._objects_changed()
        pb.removeBody(obj.body, physicsClientId=self.client)
        self._seg_lut[obj.body + 1] = 0

    def spawn_random_objects(
        self,
        count: int,
        rng: np.random.Generator,
        variants=VARIANTS,
        categories=CATEGORIES,
        near: tuple[float, float] | None = None,
        max_distance: float = np.inf,
        tries_per_object: int = 30,
        redraws: int = 3,
    ) -> list[int]:
        """Spawn ``count`` random objects on free floor; returns their ids.

        With ``near``, positions are drawn within ``max_distance`` of that point
        first, then anywhere in the room. An object that finds no place (a sofa
        in a full bathroom) is drawn again, up to ``redraws`` times, so small
        rooms hold more small objects. One that never fits is left out, and
        ``self.spawn_failures`` says which and why: callers compare the ids
        they got with ``count``.
        """
        self._require_scene()
        self.spawn_failures = []
        ids = []
        for _ in range(count):
            for _ in range(redraws + 1):
                category = categories[rng.integers(len(categories))]
                variant = int(variants[rng.integers(len(variants))])
                oid, why = self._spawn_somewhere(category, variant, rng, near, max_distance, tries_per_object)
                if oid is not None:
                    ids.append(oid)
                    break
            else:
                self.spawn_failures.append(f"{category} v{variant}: {why}")
        return ids

    def _spawn_somewhere(self, category, variant, rng, near, max_distance, tries) -> tuple[int | None, str]:
        """Try random free cells (near the point first, then the whole room); (id, "") or (None, why)."""
        why = "no free floor cell"
        for radius in (max_distance, np.inf) if near is not None and np.isfinite(max_distance) else (np.inf,):
            centers = (np.argwhere(self.grid.free(with_movables=True)) + 0.5) * self.grid.cell
            if near is not None:
                centers = centers[np.linalg.norm(centers - np.asarray(near), axis=1) <= radius]
            for _ in range(tries if len(centers) else 0):
                x, y = centers[rng.integers(len(centers))] + rng.uniform(-0.5, 0.5, 2) * self.grid.cell
                try:
                    yaw = float(rng.uniform(0, 2 * np.pi))
                    return self.spawn_object(category, variant, float(x), float(y), yaw), ""
                except ValueError as err:
                    where = f"within {radius:.1f} m" if np.isfinite(radius) else "in the room"
                    why = f"{tries} places tried {where}; the last: {err}"
        return None, why

    def place_agent(
        self, x: float, y: float, yaw: float = 0.0, horizon: float | None = None, check_free: bool = True
    ) -> AgentPose:
        """Put the agent on the cell containing (x, y); yaw snaps to 90 degrees, horizon to 30.
        ``check_free=False``: also on a cell an object now blocks (to put back a pose the agent held when
        an object came to rest against it)."""
        self._require_scene()
        i, j = self.grid.cell_of(x, y)
        if check_free and not self.grid.is_free(i, j, with_movables=True):
            raise UsageError(
                f"cannot place the agent at ({x:.2f}, {y:.2f}): cell ({i}, {j}) is blocked or outside the room"
            )
        if horizon is None:
            horizon = math.radians(self.config.agent.start_horizon_deg)
        look = math.radians(self.config.actions.look_deg)
        self._cell = (i, j)
        self._yaw_quarters = int(round(yaw / (math.pi / 2))) % 4
        self._look_steps = int(round(horizon / look))
        self._move_agent_body()
        self._obs = None
        return self.agent_pose

    def place_agent_random(self, rng: np.random.Generator) -> AgentPose:
        cells = np.argwhere(self.grid.free(with_movables=True))
        if not len(cells):
            raise RuntimeError(f"scene {self.scene.spec.name} has no free cell for the agent")
        i, j = cells[rng.integers(len(cells))]
        x, y = self.grid.center(int(i), int(j))
        return self.place_agent(x, y, float(rng.integers(4)) * math.pi / 2)

    def _move_agent_body(self) -> None:
        x, y = self.grid.center(*self._cell)
        pb.resetBasePositionAndOrientation(
            self._agent_body, (x, y, self._agent_z), (0, 0, 0, 1), physicsClientId=self.client
        )

    # ------------------------------------------------------------ state ----
    def _objects_changed(self) -> None:
        """Drop everything derived from object poses (after physics ran)."""
        self._poses = None
        self._aabbs = None
        self._obs = None

    @property
    def agent_pose(self) -> AgentPose:
        x, y = self.grid.center(*self._cell)
        yaw = math.remainder(self._yaw_quarters * math.pi / 2, 2 * math.pi)
        return AgentPose(x, y, yaw, self._look_steps * math.radians(self.config.actions.look_deg))

    @property
    def camera_pose(self) -> np.ndarray:
        key = (self._cell, self._yaw_quarters, self._look_steps)
        if key != self._camera_key:
            a = self.agent_pose
            self._camera = camera_pose(a.x, a.y, a.yaw, a.horizon, self.config.camera.height_m)
            self._camera_key = key
        return self._camera.copy()

    @property
    def intrinsics(self) -> Intrinsics:
        self._require_scene()
        return self.renderer.intrinsics

    def object_poses(self) -> np.ndarray:
        """(N, 7): position and quaternion (x, y, z, w) of each object, in id order."""
        if self._poses is None:
            poses = np.zeros((len(self.objects), 7))
            aabbs = np.zeros((len(self.objects), 2, 3))
            for k, obj in enumerate(self.objects):
                pos, quat = pb.getBasePositionAndOrientation(obj.body, physicsClientId=self.client)
                poses[k, :3], poses[k, 3:] = pos, quat
                aabbs[k] = pb.getAABB(obj.body, physicsClientId=self.client)
            self._poses, self._aabbs = poses, aabbs
        return self._poses.copy()

    def category_map(self, segmentation: np.ndarray) -> np.ndarray:
        """Per-pixel category index + 1 (0 = no movable object) from a segmentation image."""
        lut = np.zeros(len(self.objects) + 1, dtype=np.int32)
        lut[1:] = [CATEGORIES.index(o.category) + 1 for o in self.objects]
        return lut[segmentation]

    def observe(self) -> Observation:
        """Render the agent's view (cached until something changes)."""
        self._require_agent()
        if self._obs is None:
            rgb, depth, raw = self.renderer.render(self.camera_pose)
            raw = np.where(raw >= 0, raw & ((1 << 24) - 1), -1)  # drop link bits, keep the body id
            seg = self._seg_lut[np.clip(raw + 1, 0, self._seg_lut.size - 1)]
            self._obs = Observation(rgb, depth, seg)
        return self._obs

    def object_distances(self) -> np.ndarray:
        """(N,) horizontal distance from the agent's centre to each object's bounding box."""
        self.object_poses()  # refreshes the cached bounds
        x, y = self.grid.center(*self._cell)
        lo, hi = self._aabbs[:, 0, :2], self._aabbs[:, 1, :2]
        gap = np.maximum(np.maximum(lo - (x, y), 0.0), (x, y) - hi)
        return np.hypot(gap[:, 0], gap[:, 1])

    def visible_objects(self, observation: Observation | None = None) -> np.ndarray:
        """(N,) bool: seen in the image and within ``actions.reach_m``."""
        obs = observation or self.observe()
        counts = np.bincount(obs.segmentation.ravel(), minlength=len(self.objects) + 1)[1:]
        return (counts >= self.config.actions.min_visible_pixels) & (
            self.object_distances() <= self.config.actions.reach_m
        )

    # ------------------------------------------------------------- step ----
    def step(self, action: Action | int | str) -> StepResult:
        action = Action.parse(action)
        success, message, pushed, anomalies, steps = self.act(action)
        obs = self.observe()
        return StepResult(
            action=action,
            success=success,
            observation=obs,
            agent=self.agent_pose,
            camera=self.camera_pose,
            object_poses=self.object_poses(),
            object_visible=self.visible_objects(obs),
            pushed_object=pushed,
            message=message,
            anomalies=anomalies,
            settle_steps=steps,
        )

    def act(self, action: Action | int | str) -> tuple[bool, str, int | None, tuple, int]:
        """:meth:`step` without the observation after it, for planners that step a copy of the world many
        times: (success, message, pushed object id, anomalies, physics steps). The world renders only where
        a push needs to know what is in view."""
        action = Action.parse(action)
        self._require_agent()
        success, message, pushed, anomalies, steps = True, "", None, (), 0
        if action == Action.MoveAhead:
            success, message = self._move_ahead()
        elif action in (Action.RotateLeft, Action.RotateRight):
            self._yaw_quarters = (self._yaw_quarters + (1 if action == Action.RotateLeft else -1)) % 4
        elif action in (Action.LookDown, Action.LookUp):
            success, message = self._look(1 if action == Action.LookDown else -1)
        elif action.is_push:
            success, message, pushed, anomalies, steps = self._push(action)
        if success and action != Action.End:
            self._obs = None
        return success, message, pushed, anomalies, steps

    def _move_ahead(self) -> tuple[bool, str]:
        di, dj = [(1, 0), (0, 1), (-1, 0), (0, -1)][self._yaw_quarters]
        target = (self._cell[0] + di, self._cell[1] + dj)
        if not self.grid.is_free(*target, with_movables=True):
            return False, "blocked: the agent would collide"
        self._cell = target
        self._move_agent_body()
        return True, ""

    def _look(self, direction: int) -> tuple[bool, str]:
        look = self.config.actions.look_deg
        new = self._look_steps + direction
        if not self.config.actions.horizon_min_deg - 1e-6 <= new * look <= self.config.actions.horizon_max_deg + 1e-6:
            return False, "camera pitch limit reached"
        self._look_steps = new
        return True, ""

    def _push(self, action: Action):
        # (nothing within reach needs no image: the render, the costly part, only when something is near)
        visible = self.object_distances() <= self.config.actions.reach_m
        if visible.any():
            visible = self.visible_objects(self.observe())
        if not visible.any():
            return False, "no visible object within reach", None, (), 0
        distances = np.where(visible, self.object_distances(), np.inf)
        target = self.objects[int(np.argmin(distances))]
        a = self.agent_pose
        fwd, right = PUSH_DIRECTIONS[action]
        forward_xy = np.array([math.cos(a.yaw), math.sin(a.yaw)])
        right_xy = np.array([math.sin(a.yaw), -math.cos(a.yaw)])
        return self.push_object(target.id, fwd * forward_xy + right * right_xy)

    def push_object(self, object_id: int, direction: np.ndarray):
        """The physics of a push alone: object ``object_id`` gets the push's change of velocity along the
        unit vector ``direction`` (x, y, world frame), the scene runs until at rest, and a push that ends
        in a physics anomaly is rolled back. No reach or visibility check: :meth:`step` makes those and
        picks the object. Returns (success, message, object id, anomalies, physics steps). For planners and
        privileged references that try pushes in the world (``save_objects``/``restore_objects`` around)."""
        target = self.objects[object_id - 1]
        direction = np.asarray(direction, dtype=np.float64)
        cfg = self.config.actions
        delta_v = cfg.push_force_n * cfg.push_duration_s
        if cfg.push_mode == "force":
            delta_v /= target.spec.mass
        c = self.client
        snapshot = self._snapshot()
        poses_before = self.object_poses()
        # pybullet drops a velocity change on a sleeping body: wake it and let one
        # (resting) physics step pass before the push.
        pb.changeDynamics(target.body, -1, activationState=pb.ACTIVATION_STATE_WAKE_UP, physicsClientId=c)
        pb.stepSimulation(physicsClientId=c)
        lin, ang = pb.getBaseVelocity(target.body, physicsClientId=c)
        pb.resetBaseVelocity(target.body, list(np.asarray(lin) + [*(delta_v * direction), 0.0]), ang, physicsClientId=c)
        steps, settled = self._settle()
        anomalies = self._anomalies(settled)
        if anomalies:
            self._restore(snapshot)
            self.anomaly_count += 1
            message = "physics anomaly, push rolled back: " + "; ".join(map(str, anomalies))
            return False, message, target.id, anomalies, steps
        moved = np.abs(self.object_poses() - poses_before).max(axis=1) > 1e-5
        self._update_object_cells([o for o, m in zip(self.objects, moved) if m])
        return True, "", target.id, (), steps

    def _snapshot(self) -> list[tuple]:
        """Poses and velocities of the movable objects: everything a push can change.

        (pybullet's saveState copies the whole world and costs more than the push.)
        """
        c = self.client
        return [
            (
                *pb.getBasePositionAndOrientation(o.body, physicsClientId=c),
                *pb.getBaseVelocity(o.body, physicsClientId=c),
            )
            for o in self.objects
        ]

    def _restore(self, snapshot: list[tuple]) -> None:
        c = self.client
        for obj, (pos, quat, lin, ang) in zip(self.objects, snapshot):
            pb.resetBasePositionAndOrientation(obj.body, pos, quat, physicsClientId=c)
            pb.resetBaseVelocity(obj.body, lin, ang, physicsClientId=c)
            if self.config.physics.sleeping:
                pb.changeDynamics(obj.body, -1, activationState=pb.ACTIVATION_STATE_SLEEP, physicsClientId=c)
        self._objects_changed()

    def _settle(self) -> tuple[int, bool]:
        """Step physics until every movable object is at rest (bounded)."""
        p = self.config.physics
        c = self.client
        max_steps = int(math.ceil(p.settle_max_s / p.timestep_s))
        steps = 0
        self._objects_changed()
        while steps < max_steps:
            for _ in range(p.settle_check_every):
                pb.stepSimulation(physicsClientId=c)
            steps += p.settle_check_every
            if self._at_rest():
                if p.sleeping:
                    for obj in self.objects:  # at rest now: let bullet skip them until touched
                        pb.changeDynamics(obj.body, -1, activationState=pb.ACTIVATION_STATE_SLEEP, physicsClientId=c)
                return steps, True
        return steps, False

    def _at_rest(self) -> bool:
        p = self.config.physics
        for obj in self.objects:
            lin, ang = pb.getBaseVelocity(obj.body, physicsClientId=self.client)
            if np.linalg.norm(lin) > p.rest_linear_mps or np.linalg.norm(ang) > p.rest_angular_rps:
                return False
        return True

    def anomalies(self) -> tuple[Anomaly, ...]:
        """What is physically implausible about the objects' current (resting) poses, if anything."""
        self._require_scene()
        self._objects_changed()  # poses may have been set from outside
        return self._anomalies(settled=True)

    def _anomalies(self, settled: bool) -> tuple[Anomaly, ...]:
        spec = self.scene.spec
        p = self.config.physics
        found = []
        for obj, pose in zip(self.objects, self.object_poses()):
            name = f"object {obj.id} ({obj.category})"
            if not np.isfinite(pose).all():
                found.append(Anomaly("not_finite", f"{name}: pose is not finite"))
                continue
            if not spec.inside(pose[0], pose[1], p.escape_margin_m):
                found.append(Anomaly("left_room", f"{name}: left the room at ({pose[0]:.2f}, {pose[1]:.2f})"))
            low = lowest_point(obj.spec.design, pose[:3], pose[3:])
            if low < -p.floor_sink_m:
                found.append(Anomaly("in_floor", f"{name}: {-low * 100:.1f} cm into the floor"))
        found += self._interpenetrations()
        if not settled:
            found.append(Anomaly("not_at_rest", f"objects still moving after {p.settle_max_s} s"))
        return tuple(found)

    def _interpenetrations(self) -> list[Anomaly]:
        """Movable objects overlapping another body (not the floor) deeper than ``physics.penetration_m``."""
        c = self.client
        self.object_poses()  # refreshes the cached bounds
        fixed = [(b, aabb, f"static body {b}") for b, aabb in zip(self.scene.static_bodies[1:], self._static_aabbs)]
        fixed.append((self._agent_body, pb.getAABB(self._agent_body, physicsClientId=c), "the agent"))
        movable = [(o.body, aabb, f"object {o.id} ({o.category})") for o, aabb in zip(self.objects, self._aabbs)]
        found = []
        for k, (body, (lo, hi), name) in enumerate(movable):
            for other, (olo, ohi), other_name in fixed + movable[k + 1 :]:
                if np.any(np.asarray(hi) < olo) or np.any(np.asarray(ohi) < lo):
                    continue  # bounds apart: nothing to ask pybullet
                points = pb.getClosestPoints(body, other, 0.0, physicsClientId=c)
                deepest = -min((pt[8] for pt in points), default=0.0)
                if deepest > self.config.physics.penetration_m:
                    found.append(Anomaly("interpenetration", f"{name} is {deepest * 100:.1f} cm inside {other_name}"))
        return found

    def _update_object_cells(self, objects) -> None:
        """Recompute the grid cells blocked by each of these objects."""
        r = self.config.agent.radius_m
        cell = self.grid.cell
        for obj in objects:
            lo, hi = pb.getAABB(obj.body, physicsClientId=self.client)
            i0, j0 = self.grid.cell_of(lo[0] - r, lo[1] - r)
            i1, j1 = self.grid.cell_of(hi[0] + r, hi[1] + r)
            cells = []
            for i in range(max(i0, 0), min(i1, self.grid.shape[0] - 1) + 1):
                for j in range(max(j0, 0), min(j1, self.grid.shape[1] - 1) + 1):
                    if self._probe_hits((i + 0.5) * cell, (j + 0.5) * cell, [(obj.body, (lo, hi))]):
                        cells.append((i, j))
            self.grid.set_object_cells(obj.id, np.array(cells, dtype=np.int64).reshape(-1, 2))
        self._park_probe()

    # ------------------------------------------------------------ misc ----
    def _require_scene(self) -> None:
        if self.scene is None:
            raise RuntimeError("no scene loaded: call world.load_scene(name) first")

    def _require_agent(self) -> None:
        self._require_scene()
        if pb.getBasePositionAndOrientation(self._agent_body, physicsClientId=self.client)[0][2] < 0:
            raise RuntimeError("the agent is not placed: call world.place_agent(...) or place_agent_random(rng) first")

    def close(self) -> None:
        if self.client is not None and pb.isConnected(self.client):
            pb.disconnect(self.client)
        self.client = None

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass


_STATIC_FREE: dict[str, np.ndarray] = {}


def _static_free(spec: SceneSpec, config: WorldConfig) -> np.ndarray:
    """Cells where the agent's cylinder touches no wall or furniture, per scene and process.

    Probed in a scratch world, never in the world that simulates: moving a probe
    body around a client changes the order in which Bullet later meets contact
    pairs, so probing there would make physics depend on whether the grid was
    cached. Cached by the scene's whole layout and the agent's size.
    """
    key = repr((spec, config.agent.radius_m, config.agent.height_m, config.grid_m))
    if key not in _STATIC_FREE:
        scratch_config = WorldConfig(agent=config.agent, grid_m=config.grid_m)
        scratch_config.camera.resolution = 16  # nothing is rendered
        scratch = World(scratch_config)
        try:
            scratch.load_scene(spec, static_free=_probe_static_free)
            _STATIC_FREE[key] = scratch.grid.static_free
        finally:
            scratch.close()
    return _STATIC_FREE[key].copy()


def _probe_static_free(world: World, spec: SceneSpec) -> np.ndarray:
    g = world.config.grid_m
    free = np.zeros((int(round(spec.width / g)), int(round(spec.depth / g))), dtype=bool)
    statics = list(zip(world.scene.static_bodies[1:], world._static_aabbs))
    for i, j in np.ndindex(free.shape):
        free[i, j] = not world._probe_hits((i + 0.5) * g, (j + 0.5) * g, statics)
    world._park_probe()
    return free


def _structure(spec: SceneSpec):
    """Floor, ceiling, walls, the L-notch and furniture as (design, position, yaw, texture name or None)."""
    w, d, t, h = spec.width, spec.depth, WALL_THICKNESS, WALL_HEIGHT
    white = (0.96, 0.96, 0.95, 1.0)

    def slab(size, rgba):
        return BodyDesign(parts=(Part(BOX, size, (0.0, 0.0, size[2] / 2), rgba),), friction=0.6)

    yield slab((w + 2 * t, d + 2 * t, 0.1), spec.floor_rgba), (w / 2, d / 2, -0.1), 0.0, "boards"
    yield slab((w + 2 * t, d + 2 * t, 0.05), white), (w / 2, d / 2, h), 0.0, "plaster"
    yield slab((w + 2 * t, t, h), spec.wall_rgba), (w / 2, -t / 2, 0.0), 0.0, "plaster"
    yield slab((w + 2 * t, t, h), spec.wall_rgba), (w / 2, d + t / 2, 0.0), 0.0, "plaster"
    yield slab((t, d, h), spec.wall_rgba), (-t / 2, d / 2, 0.0), 0.0, "plaster"
    yield slab((t, d, h), spec.wall_rgba), (w + t / 2, d / 2, 0.0), 0.0, "plaster"
    if spec.notch is not None:
        x0, y0, x1, y1 = spec.notch
        yield slab((x1 - x0, y1 - y0, h), spec.wall_rgba), ((x0 + x1) / 2, (y0 + y1) / 2, 0.0), 0.0, "plaster"
    for item in spec.furniture:
        yield item.design, (item.x, item.y, 0.0), item.yaw, None

"""ObsNav and ObjPlace episodes: what they are and how they are generated.

An :class:`EpisodeSpec` is everything needed to rebuild an episode exactly:
scene, agent start, target, and every object with its pose. Generation
follows the paper (section 4):

- **ObsNav**: a start and a target cell; objects are dropped on the current
  shortest path until no path is left with the objects in place, then a
  search over pushes checks that the agent can open a path (else the episode
  is discarded). Targets are cell centres, so the 0.2 m success radius is
  reachable.
- **ObjPlace**: one object and a target point at least 2 m from it, and
  distractors: other movable objects of other categories, some of them on
  the object's shortest path to the target (in the way), the rest anywhere.
  The target cell stays free. Its shortest path length (SPL's L) is measured
  without the distractors, which can be pushed aside. Small settings can put
  the object near the agent and the target where simulated pushes from the
  start leave it (``target_pushes``), so the target is known to be reachable.

Every random choice follows from the episode seed.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np
from omegaconf import MISSING

from cli import UsageError, config_group
from rl.pushing import make_push, object_cost_to_go, push_from
from sim.actions import PUSH_DIRECTIONS, Action
from sim.catalog import CATEGORIES, split_variants
from sim.scenes import scene_spec
from sim.world import World

TASKS = ("obsnav", "objplace")
EPISODES_VERSION = 1


@dataclass
class Rewards:
    """The reward terms of a task (docs/rl.md); each task's file in conf/task sets all of them."""

    step: float = MISSING  # every step
    success: float = MISSING  # End within 0.2 m of the target
    opened: float = MISSING  # ObsNav: a push that opens a path to the target
    closed: float = MISSING  # ObsNav: a push that closes it
    # a default, not MISSING: the configs of runs made before this term lack it
    failed_end: float = 0.0  # End away from the target (it ends the episode all the same); the paper: 0


@dataclass
class TaskConfig:
    """``conf/task/<name>.yaml``: a task of rl.tasks."""

    name: str = MISSING
    label: str = MISSING  # as the paper's tables name it
    rewards: Rewards = field(default_factory=Rewards)


def task_rewards(task: str) -> dict[str, float]:
    """The reward terms conf/task/<task>.yaml gives (for envs made outside a Hydra command)."""
    return asdict(Rewards(**config_group("task")[task]["rewards"]))  # the defaults of terms it leaves out


@dataclass(frozen=True)
class EpisodeSpec:
    task: str
    episode_id: str
    scene: str
    split: str
    seed: int
    agent: tuple[float, float, float]  # x, y, yaw
    target: tuple[float, float]
    objects: tuple[tuple[str, int, float, float, float], ...]  # category, variant, x, y, yaw
    target_object: int = -1  # ObjPlace: index into objects of the object to move
    shortest_path_m: float = 0.0  # L of SPL
    pushes_to_open: int = 0  # ObsNav: pushes the generator's search needed

    def to_json(self) -> dict:
        return asdict(self)

    @classmethod
    def from_json(cls, d: dict) -> EpisodeSpec:
        d = dict(d)
        d["agent"], d["target"] = tuple(d["agent"]), tuple(d["target"])
        d["objects"] = tuple(tuple(o) for o in d["objects"])
        return cls(**d)


@dataclass
class GenerationConfig:
    # start-target geodesic (ObsNav) / object-target straight-line distance (ObjPlace)
    min_distance_m: float = 2.0
    max_distance_m: float = 6.0
    max_obstacles: int = 6  # the README's episodes were made with 6
    search_depth: int = 2  # pushes the solvability search may chain
    search_cells: int = 6  # agent cells tried around each object
    max_pushes: int = 150  # simulated pushes the search may spend on one seed (more: the seed is skipped)
    tries: int = 40
    # ObjPlace: movable objects besides the one to move (categories other than its), and how many
    # of them go on its shortest path to the target; the paper's scenes hold their own objects too
    distractors: int = 3
    distractors_in_way: int = 1
    # ObjPlace: at most this far (straight line) from the agent's start to the object; null (the paper's):
    # anywhere in the room
    agent_max_distance_m: float | None = None
    # ObjPlace: the target is where this many pushes, simulated from the agent's start (which then faces
    # the object), leave the object, min-max_distance_m from where it started: a target known to be
    # reachable. null (the paper's): any free cell min-max_distance_m from the object
    target_pushes: int | None = None
    # ObjPlace with target_pushes: the pushes those may be (Action names); null: any of the four.
    # [PushAhead]: the target straight on past the object, a rung below any direction
    target_push_actions: list[str] | None = None
    # ObjPlace without target_pushes: the target is where simulated pushes toward a point drawn
    # min-max_distance_m from the object leave it (each push the one of the four world directions that
    # brings it closest, until none does), not the drawn point. A push slides an object a fixed
    # 0.3-0.85 m along one of four directions, so most points lie out of any push sequence's reach
    # within the 0.2 m success radius. false: the drawn point itself (records made before this setting)
    reachable_target: bool = True
    max_target_pushes: int = 30  # with reachable_target: pushes simulated toward the drawn point at most

    def __post_init__(self):
        valid = [a.name for a in PUSH_DIRECTIONS]
        if self.target_push_actions is not None and (
            not self.target_push_actions or not set(self.target_push_actions) <= set(valid)
        ):
            raise UsageError(f"generation.target_push_actions={self.target_push_actions}; valid: a list of {valid}")


def episode_id(task: str, scene: str, index: int) -> str:
    """The id of the ``index``-th episode of a dataset (the running number over its scenes)."""
    return f"{task}-{scene}-{index:05d}"


def load_episode(world: World, spec: EpisodeSpec) -> None:
    """Rebuild an episode in the world: scene, agent, objects, exactly as generated."""
    world.load_scene(spec.scene)
    world.place_agent(spec.agent[0], spec.agent[1], spec.agent[2])
    for category, variant, x, y, yaw in spec.objects:
        world.spawn_object(category, int(variant), x, y, yaw)


# ------------------------------------------------------------------ ObsNav ----


def _cell_centre(world, cell):
    return world.grid.center(int(cell[0]), int(cell[1]))


def generate_obsnav(world: World, scene: str, seed: int, index: int, cfg: GenerationConfig) -> EpisodeSpec | None:
    """One blocked-but-solvable ObsNav episode, or None if this seed gives none."""
    rng = np.random.default_rng(seed)
    spec = scene_spec(scene)
    variants = split_variants(spec.split)
    world.load_scene(spec)
    grid = world.grid
    free_map = grid.free(with_movables=False)
    free = np.argwhere(free_map)
    # Open floor cannot be blocked by a few objects; targets go where the floor
    # is narrow (few free cells around them), as in furnished AI2-THOR rooms.
    openness = _openness(free_map)[free[:, 0], free[:, 1]]
    enclosed = free[openness <= np.quantile(openness, 0.3)]
    for _ in range(cfg.tries):
        goal = _cell_centre(world, enclosed[rng.integers(len(enclosed))])
        start = _cell_centre(world, free[rng.integers(len(free))])
        length = grid.geodesic(start, goal)
        if cfg.min_distance_m <= length <= cfg.max_distance_m:
            break
    else:
        return None
    yaw = float(rng.integers(4)) * math.pi / 2
    world.place_agent(*start, yaw)
    objects = []
    while grid.reachable(start, goal) and len(objects) < cfg.max_obstacles:
        # Block near the target, on or beside the current shortest path.
        path = grid.path(start, goal, with_movables=True)
        near = [c for c in path[-7:-1] if grid.geodesic(_cell_centre(world, c), goal) >= 0.5]
        if not near:
            return None
        placed = False
        for _ in range(cfg.tries):
            cx, cy = _cell_centre(world, near[rng.integers(len(near))])
            x, y = cx + rng.uniform(-0.2, 0.2), cy + rng.uniform(-0.2, 0.2)
            category, variant = CATEGORIES[rng.integers(len(CATEGORIES))], int(rng.choice(variants))
            obj_yaw = float(rng.uniform(0, 2 * math.pi))
            try:
                world.spawn_object(category, variant, float(x), float(y), obj_yaw)
            except ValueError:
                continue
            if not grid.is_free(*grid.cell_of(*goal)):
                world.remove_last_object()
                continue
            objects.append((category, variant, float(x), float(y), obj_yaw))
            placed = True
            break
        if not placed:
            return None
    if grid.reachable(start, goal):
        return None
    if not _promising(world, start, goal, cfg.search_depth):
        return None  # the grid already says no push sequence of this depth can open a path
    pushes = pushes_to_open(world, start, goal, cfg.search_depth, cfg.search_cells, cfg.max_pushes)
    if pushes is None:
        return None
    return EpisodeSpec(
        "obsnav",
        episode_id("obsnav", scene, index),
        scene,
        spec.split,
        seed,
        (*start, yaw),
        goal,
        tuple(objects),
        shortest_path_m=length,
        pushes_to_open=pushes,
    )


def _openness(free: np.ndarray, radius: int = 3) -> np.ndarray:
    """Free cells within a (2r+1)^2 window around each cell."""
    padded = np.pad(free.astype(np.int32), radius)
    out = np.zeros(free.shape, dtype=np.int32)
    for di in range(2 * radius + 1):
        for dj in range(2 * radius + 1):
            out += padded[di : di + free.shape[0], dj : dj + free.shape[1]]
    return out


class _OutOfPushes(Exception):
    pass


def pushes_to_open(
    world: World, start, goal, depth: int, cells_per_object: int = 6, max_pushes: int | None = None
) -> int | None:
    """Fewest pushes (<= depth) after which a path from start to goal exists, or None.

    Every try is a real push in the simulator (rendering decides what is
    visible); the objects are restored after it and the agent ends where it
    started. Cheap grid checks come first: only an object whose removal from
    the grid would open a path (alone, or after the pushes made so far) is
    pushed, since a push only moves the object it hits (the rare push that
    knocks another object aside is given up), and depth d is searched only
    when no shorter sequence opens one. ``max_pushes`` bounds the simulated
    pushes: a seed that needs more gives None, so every stored episode is
    still proven solvable.
    """
    home = world.agent_pose
    snapshot = world.save_objects()
    budget = [max_pushes if max_pushes is not None else float("inf")]
    try:
        for d in range(depth + 1):
            if _opens_within(world, start, goal, d, cells_per_object, budget):
                return d
        return None
    except _OutOfPushes:
        return None
    finally:
        world.restore_objects(snapshot)
        world.place_agent(home.x, home.y, home.yaw, home.horizon)


def _opens_within(world: World, start, goal, depth: int, cells_per_object: int, budget: list) -> bool:
    """Whether some sequence of exactly ``depth`` pushes (fewer already failed) opens a path."""
    if depth == 0:
        return world.grid.reachable(start, goal)
    snapshot = world.save_objects()
    for (x, y), yaw, push in list(_push_trials(world, start, goal, cells_per_object, depth)):
        try:
            world.place_agent(x, y, yaw)
        except ValueError:
            continue
        if budget[0] <= 0:
            raise _OutOfPushes
        budget[0] -= 1
        before = world.object_poses()
        r = world.step(push)
        moved = r.success and np.abs(r.object_poses - before)[:, :3].max() > 0.01
        opened = moved and _opens_within(world, start, goal, depth - 1, cells_per_object, budget)
        world.restore_objects(snapshot)
        if opened:
            return True
    return False


def _promising(world: World, start, goal, depth: int) -> list[int]:
    """Ids of the objects worth pushing: gone from the grid (with at most depth - 1 others), a path opens."""
    grid = world.grid
    ids = [o.id for o in world.objects]
    alone = {i for i in ids if grid.reachable_without(start, goal, [i])}
    if depth <= 1:
        return sorted(alone)
    pairs = {i for i in ids for j in ids if j != i and grid.reachable_without(start, goal, [i, j])}
    return sorted(alone | pairs)


def _push_trials(world: World, start, goal, cells_per_object: int, depth: int):
    """(agent cell, heading, push) for every promising object: the free reachable cells nearest it."""
    grid = world.grid
    field = grid.distance_field(grid.cell_of(*start), with_movables=True)
    reachable = np.argwhere(np.isfinite(field))
    centres = (reachable + 0.5) * grid.cell
    reach = world.config.actions.reach_m
    poses = world.object_poses()
    for oid in _promising(world, start, goal, depth):
        pose = poses[oid - 1]
        d = np.linalg.norm(centres - pose[:2], axis=1)
        for k in np.argsort(d)[:cells_per_object]:
            if d[k] > reach + 0.5:
                break
            x, y = centres[k]
            heading = math.atan2(pose[1] - y, pose[0] - x)
            yaw = round(heading / (math.pi / 2)) * math.pi / 2  # the grid heading that faces it
            for push in PUSH_DIRECTIONS:
                yield (float(x), float(y)), yaw, Action(push)


# ---------------------------------------------------------------- ObjPlace ----


def generate_objplace(world: World, scene: str, seed: int, index: int, cfg: GenerationConfig) -> EpisodeSpec | None:
    rng = np.random.default_rng(seed)
    spec = scene_spec(scene)
    world.load_scene(spec)
    grid = world.grid
    agent = world.place_agent_random(rng)
    reach = cfg.agent_max_distance_m  # None (the paper's): the object anywhere in the room
    near = {} if reach is None else {"near": (agent.x, agent.y), "max_distance": reach}
    ids = world.spawn_random_objects(1, rng, variants=split_variants(spec.split), **near)
    if not ids:
        return None
    pose = world.object_poses()[0]
    if reach is not None and math.dist(pose[:2], (agent.x, agent.y)) > reach:  # no room near: put elsewhere
        return None
    obj = world.objects[0]
    obj_cell = grid.nearest_free_cell(pose[0], pose[1])
    if cfg.target_pushes:
        return _objplace_by_pushes(world, spec, seed, index, cfg, rng, agent, obj_cell)
    free = np.argwhere(grid.free(with_movables=True))
    centres = (free + 0.5) * grid.cell
    distance = np.linalg.norm(centres - pose[:2], axis=1)
    far = centres[(distance >= cfg.min_distance_m) & (distance <= cfg.max_distance_m)]
    if not len(far) or obj_cell is None:
        return None
    target = tuple(float(v) for v in far[rng.integers(len(far))])
    obj_xy = _cell_centre(world, obj_cell)
    if cfg.reachable_target:
        # the distractors that stand anywhere first, so the pushes that find the target go past them; then
        # those in the way, on the object's path to it
        in_way = min(cfg.distractors_in_way, cfg.distractors)
        others = [c for c in CATEGORIES if c != obj.category]
        variants = split_variants(spec.split)
        if not all(
            world.spawn_random_objects(1, rng, variants=variants, categories=others)
            for _ in range(cfg.distractors - in_way)
        ):
            return None
        target = _reachable_target(world, (agent.x, agent.y), target, cfg)
        if target is None or not _spawn_in_way(world, rng, others, obj_xy, target, variants, in_way):
            return None
        # in the object's way, not the agent's: from its start the agent can still get to a push of it
        here = grid.cell_of(agent.x, agent.y)
        can_push = any(push_from(world, 1, quarter, here) is not None for quarter in range(4))
        world.place_agent(agent.x, agent.y, agent.yaw, check_free=False)
        if not can_push:
            return None
    elif not _spawn_distractors(world, rng, obj.category, obj_xy, target, split_variants(spec.split), cfg):
        return None
    length = grid.geodesic((agent.x, agent.y), obj_xy) + grid.geodesic(obj_xy, target)
    if not np.isfinite(length):
        return None
    poses = world.object_poses()
    objects = _object_entries(world, poses)
    return EpisodeSpec(
        "objplace",
        episode_id("objplace", scene, index),
        scene,
        spec.split,
        seed,
        (agent.x, agent.y, agent.yaw),
        target,
        objects,
        target_object=0,
        shortest_path_m=float(length),
    )


def _objplace_by_pushes(world: World, spec, seed, index, cfg: GenerationConfig, rng, agent, obj_cell):
    """ObjPlace with a target that ``cfg.target_pushes`` pushes reach: the agent turns (on its start
    cell) to face the object, the distractors go anywhere, and the episode is rebuilt as every reset
    rebuilds it before the pushes are simulated, so the same pushes in the env land the object where
    they did here (up to the solver's run-to-run jitter, well inside the 0.2 m success radius)."""
    if obj_cell is None or cfg.distractors_in_way:
        return None  # "in the way" needs a path to the target, which isn't known before the pushes
    for quarter in rng.permutation(4):
        try:
            agent = world.place_agent(agent.x, agent.y, float(quarter) * math.pi / 2)
        except ValueError:
            return None  # the object's cells (its footprint grown by the agent's radius) cover the agent's
        if world.visible_objects()[0]:
            break
    else:
        return None
    if not _spawn_distractors(world, rng, world.objects[0].category, None, None, split_variants(spec.split), cfg):
        return None
    poses = world.object_poses()
    objects = _object_entries(world, poses)
    start_xy = poses[0][:2].copy()
    draft = EpisodeSpec(
        "objplace",
        episode_id("objplace", spec.name, index),
        spec.name,
        spec.split,
        seed,
        (agent.x, agent.y, agent.yaw),
        (float("nan"), float("nan")),
        objects,
        target_object=0,
    )
    try:
        load_episode(world, draft)
    except ValueError:
        return None
    previous = None
    for _ in range(cfg.target_pushes):
        previous = _push_object_zero(world, rng, cfg.target_push_actions, previous)
        if previous is None:
            return None
    target = tuple(float(v) for v in world.object_poses()[0][:2])
    if not cfg.min_distance_m <= math.dist(target, start_xy) <= cfg.max_distance_m:
        return None
    grid = world.grid
    obj_xy = _cell_centre(world, obj_cell)
    length = grid.geodesic((agent.x, agent.y), obj_xy) + grid.geodesic(obj_xy, target)
    if not np.isfinite(length):
        return None
    return replace(draft, target=target, shortest_path_m=float(length))


def _reachable_target(world: World, agent_xy, goal, cfg: GenerationConfig) -> tuple[float, float] | None:
    """Where pushes the agent can make, from its start, leave object 0 on the way to ``goal``: each the
    one (of the four directions, stood for as rl.pushing finds, moving no other object) that brings it
    closest, until none brings it 5 cm closer. The target of an episode that a push sequence is known to
    solve (the distractors in the way, placed after, aside). None if that is not min-max_distance_m from
    the object's start or not on a free cell. The world is left as it was."""
    snapshot, grid, home = world.save_objects(), world.grid, world.agent_pose
    start = world.object_poses()[0][:2].copy()
    here = grid.cell_of(*agent_xy)
    try:
        cost = object_cost_to_go(grid, start, goal)
        for _ in range(cfg.max_target_pushes):
            tried = []
            for quarter in range(4):
                push = push_from(world, 1, quarter, here)
                if push is None:
                    continue
                before = world.save_objects()
                ok, disturbed = make_push(world, push)
                if ok and not disturbed:
                    tried.append((object_cost_to_go(grid, world.object_poses()[0][:2], goal), quarter, push))
                world.restore_objects(before)
            best = min(tried, key=lambda t: t[:2]) if tried else None
            if best is None or best[0] > cost - 0.05:
                break
            cost, _, push = best
            make_push(world, push)  # (restored and made again: within the solver's jitter)
            here = push.cell
        end = world.object_poses()[0][:2].copy()
    finally:
        world.restore_objects(snapshot)
        world.place_agent(home.x, home.y, home.yaw, home.horizon, check_free=False)
    if not cfg.min_distance_m <= math.dist(end, start) <= cfg.max_distance_m:
        return None
    if not grid.is_free(*grid.cell_of(*end), with_movables=False):  # (FDT is a geodesic to the target's cell)
        return None
    return float(end[0]), float(end[1])


OPPOSITE = {Action.PushAhead: Action.PushBack, Action.PushBack: Action.PushAhead}
OPPOSITE |= {Action.PushLeft: Action.PushRight, Action.PushRight: Action.PushLeft}


def _push_object_zero(world: World, rng, actions: list[str] | None = None, previous: Action | None = None):
    """One push, in a random direction among those that move the episode's object (object 0) and no
    other object by more than a centimetre, never the one that would undo ``previous`` (so that several
    pushes walk away from the start); the push made, or None if none does."""
    directions = list(PUSH_DIRECTIONS) if actions is None else [Action.parse(a) for a in actions]
    for k in rng.permutation(len(directions)):
        if previous is not None and directions[k] == OPPOSITE[previous]:
            continue
        snapshot = world.save_objects()
        before = world.object_poses()[:, :3]
        result = world.step(directions[k])
        moved = np.linalg.norm(world.object_poses()[:, :3] - before, axis=1)
        if result.success and moved[0] > 0.05 and (moved[1:] <= 0.01).all():
            return directions[k]
        world.restore_objects(snapshot)
    return None


IN_WAY_CLEARANCE_M = 0.6  # a distractor "in the way" stands at least this far from the object and the target


def _spawn_distractors(world: World, rng, category: str, obj_xy, target, variants, cfg: GenerationConfig) -> bool:
    """ObjPlace's other objects: ``distractors_in_way`` on the object's path to the target (at
    least IN_WAY_CLEARANCE_M from both ends), the rest anywhere; none on the target cell. False if they
    don't fit. With no target (None: it is not chosen yet), all go anywhere."""
    grid = world.grid
    others = [c for c in CATEGORIES if c != category]
    if target is None:
        return all(
            world.spawn_random_objects(1, rng, variants=variants, categories=others) for _ in range(cfg.distractors)
        )
    target_cell = grid.cell_of(*target)
    path = [_cell_centre(world, c) for c in grid.path(obj_xy, target)]
    in_way = [p for p in path if min(math.dist(p, obj_xy), math.dist(p, target)) >= IN_WAY_CLEARANCE_M]
    placed = 0
    for k in rng.permutation(len(in_way)):
        if placed == min(cfg.distractors_in_way, cfg.distractors):
            break
        x, y = in_way[k]
        try:
            other, variant = others[rng.integers(len(others))], int(rng.choice(variants))
            world.spawn_object(other, variant, float(x), float(y), float(rng.uniform(0, 2 * math.pi)))
        except ValueError:
            continue
        if not grid.is_free(*target_cell):
            world.remove_last_object()
            continue
        placed += 1
    if placed < min(cfg.distractors_in_way, cfg.distractors):
        return False
    for _ in range(cfg.distractors - placed):
        if not world.spawn_random_objects(1, rng, variants=variants, categories=others):
            return False
        if not grid.is_free(*target_cell):
            world.remove_last_object()
            return False
    return True


def _spawn_in_way(world: World, rng, others, obj_xy, target, variants, count: int) -> bool:
    """``count`` objects of ``others`` on the object's path to the target, at least IN_WAY_CLEARANCE_M from
    both ends, none on the target cell; False if they don't fit."""
    grid = world.grid
    target_cell = grid.cell_of(*target)
    path = [_cell_centre(world, c) for c in grid.path(obj_xy, target)]
    in_way = [p for p in path if min(math.dist(p, obj_xy), math.dist(p, target)) >= IN_WAY_CLEARANCE_M]
    placed = 0
    for k in rng.permutation(len(in_way)):
        if placed == count:
            break
        x, y = in_way[k]
        try:
            other, variant = others[rng.integers(len(others))], int(rng.choice(variants))
            world.spawn_object(other, variant, float(x), float(y), float(rng.uniform(0, 2 * math.pi)))
        except ValueError:
            continue
        if not grid.is_free(*target_cell, with_movables=True):
            world.remove_last_object()
            continue
        placed += 1
    return placed == count and grid.is_free(*target_cell, with_movables=True)


def _object_entries(world: World, poses: np.ndarray) -> tuple:
    """EpisodeSpec.objects for the world's objects at ``poses``: (category, variant, x, y, yaw) each."""
    return tuple(
        (o.category, o.spec.variant, float(p[0]), float(p[1]), float(pb_yaw(p))) for o, p in zip(world.objects, poses)
    )


def pb_yaw(pose: np.ndarray) -> float:
    x, y, z, w = pose[3:]
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


GENERATORS = {"obsnav": generate_obsnav, "objplace": generate_objplace}


def generate_episode(task: str, world: World, scene: str, seed: int, index: int, cfg: GenerationConfig):
    """One episode of a task, or None if this seed gives none or its episode would not load.

    An object records the pose it settled to, which can touch a wall; the
    world refuses to spawn an object into contact, so an episode is kept only
    if it rebuilds from its spec, as every env reset will rebuild it.
    """
    spec = GENERATORS[task](world, scene, seed, index, cfg)
    if spec is None:
        return None
    try:
        load_episode(world, spec)
    except ValueError:
        return None
    return spec

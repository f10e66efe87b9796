"""One random-policy episode in the simulator, as transition records.

An episode loads its scene, places the agent, spawns movable objects on free
floor near it (variants of the episode's split), then lets a random policy act.
Every random choice follows from the episode seed, so an episode is the same
whichever worker runs it and whatever ran before it in that process.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from cli import UsageError
from sim.actions import Action
from sim.catalog import CATEGORIES, split_variants
from sim.scenes import scene_spec
from sim.seeding import stable_rng
from sim.world import StepResult, World

log = logging.getLogger(__name__)

DEFAULT_WEIGHTS = {
    "MoveAhead": 4.0,
    "RotateLeft": 1.5,
    "RotateRight": 1.5,
    "LookDown": 0.5,
    "LookUp": 0.5,
    "PushAhead": 1.0,
    "PushBack": 1.0,
    "PushRight": 1.0,
    "PushLeft": 1.0,
    "End": 0.0,
}


@dataclass
class PolicyConfig:
    # Relative weights of the 10 actions when nothing in reach is visible, or
    # when the policy decides not to push.
    weights: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_WEIGHTS))
    # With an object in reach, push it (one of the four pushes, uniformly) with
    # this probability: a purely uniform policy rarely finds anything to push.
    push_when_visible: float = 0.6


@dataclass
class EpisodeConfig:
    objects_min: int = 4
    objects_max: int = 8
    spawn_radius_m: float = 2.0  # objects appear within this distance of the agent
    policy: PolicyConfig = field(default_factory=PolicyConfig)


def episode_seed(base_seed: int, scene: str, episode: int) -> int:
    """A 63-bit seed from the dataset seed, the scene and the episode index."""
    return int(stable_rng("episode", base_seed, scene, episode).integers(2**63 - 1))


class RandomPolicy:
    def __init__(self, config: PolicyConfig, rng: np.random.Generator):
        unknown = set(config.weights) - set(Action.__members__)
        if unknown:
            raise UsageError(
                f"policy.weights: unknown actions {sorted(unknown)}; valid: {', '.join(Action.__members__)}"
            )
        w = np.array([float(config.weights.get(a.name, 0.0)) for a in Action])
        if (w < 0).any() or w.sum() <= 0:
            raise UsageError("policy.weights must be non-negative with a positive sum")
        self.probs = w / w.sum()
        self.push_when_visible = config.push_when_visible
        self.rng = rng
        self.pushes = [a for a in Action if a.is_push]

    def act(self, something_in_reach: bool) -> Action:
        if something_in_reach and self.rng.random() < self.push_when_visible:
            return self.pushes[self.rng.integers(len(self.pushes))]
        return Action(int(self.rng.choice(len(Action), p=self.probs)))


def run_episode(world: World, scene: str, episode: int, seed: int, config: EpisodeConfig, steps: int) -> Iterator[dict]:
    """Yield the episode's ``steps`` transition records (see data.schema)."""
    spec = scene_spec(scene)
    rng = np.random.default_rng(seed)
    world.load_scene(spec)
    agent = world.place_agent_random(rng)
    count = int(rng.integers(config.objects_min, config.objects_max + 1))
    world.spawn_random_objects(
        count, rng, variants=split_variants(spec.split), near=(agent.x, agent.y), max_distance=config.spawn_radius_m
    )
    episode_id = f"{scene}-{episode:05d}"
    if world.spawn_failures:  # the records say so too (objects_requested), and the dataset card counts them
        log.warning("%s: %d of %d objects placed; %s", episode_id, len(world.objects), count, world.spawn_failures)
    policy = RandomPolicy(config.policy, rng)
    objects = world.objects
    static = {
        "episode_id": episode_id,
        "episode": episode,
        "scene": scene,
        "room_type": spec.room_type,
        "split": spec.split,
        "seed": seed,
        "intrinsics": world.intrinsics.as_array(),
        "objects_requested": count,
        "object_id": np.array([o.id for o in objects], dtype=np.int16),
        "object_category": np.array([CATEGORIES.index(o.category) for o in objects], dtype=np.int64),
        "object_variant": np.array([o.spec.variant for o in objects], dtype=np.int8),
        "object_mass": np.array([o.spec.mass for o in objects], dtype=np.float32),
    }
    obs = world.observe()
    agent_before, camera_before = world.agent_pose.as_array(), world.camera_pose
    poses_before, visible_before = world.object_poses(), world.visible_objects(obs)
    for step in range(steps):
        action = policy.act(bool(visible_before.any()))
        r: StepResult = world.step(action)
        yield {
            **static,
            "step": step,
            "last_step": step == steps - 1,
            "action": int(action),
            "success": bool(r.success),
            "pushed_object": -1 if r.pushed_object is None else int(r.pushed_object),
            "message": r.message,
            "anomalies": [a.kind for a in r.anomalies],
            "rgb": obs.rgb,
            "depth": obs.depth,
            "segmentation": obs.segmentation.astype(np.uint16),
            "agent_before": agent_before,
            "agent_after": r.agent.as_array(),
            "camera_before": camera_before,
            "camera_after": r.camera,
            "pose_before": poses_before,
            "pose_after": r.object_poses,
            "visible_before": visible_before,
            "visible_after": r.object_visible,
        }
        obs, agent_before, camera_before = r.observation, r.agent.as_array(), r.camera
        poses_before, visible_before = r.object_poses, r.object_visible

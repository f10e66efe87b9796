"""What an episode reset costs, and why a loaded scene is not reused.

    python bench/reset.py [--scenes 12] [--resolution 64]

Prints the mean time of each part of a reset as the RL env does it (load the
scene, spawn the episode's objects at their stored places, render the first
view) over scenes of every room type, and the result of an experiment: the same
collection episode run in a fresh world and in a world that ran two other
episodes of that scene first, keeping its static bodies (only the movable
objects removed). Bullet's results depend on that history (the order of its
contact pairs follows the bodies created and removed before), so reusing a
scene would make an episode depend on what ran before it in the process. The
experiment runs twice: with pybullet's default contact-pair order, and with
``deterministicOverlappingPairs=1`` in both worlds (pairs sorted each step).
Sorting is not enough: the broadphase keeps more history than the pair order
(which static bodies sit in its fixed tree, stale pairs it has not cleaned up
yet, the contact manifolds those keep alive).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import numpy as np  # noqa: E402
import pybullet as pb  # noqa: E402

from collect.episode import EpisodeConfig, episode_seed, run_episode  # noqa: E402
from sim.config import WorldConfig  # noqa: E402
from sim.scenes import all_scene_names  # noqa: E402
from sim.world import PARKED, World  # noqa: E402


def reset_parts(world: World, scenes: list[str]) -> dict[str, float]:
    """Mean ms of load_scene, spawning 6 objects at stored places, and the first render."""
    rng = np.random.default_rng(0)
    layouts = {}
    for name in scenes:  # where objects can stand: found once, replayed as an env reset does
        world.load_scene(name)
        agent = world.place_agent_random(rng)
        world.spawn_random_objects(6, rng, near=(agent.x, agent.y), max_distance=2.0)
        poses = world.object_poses()
        yaws = [float(np.arctan2(2 * (q[3] * q[2]), 1 - 2 * q[2] ** 2)) for q in poses[:, 3:]]
        layouts[name] = (
            agent,
            [(o.category, o.spec.variant, *p[:2], y) for o, p, y in zip(world.objects, poses, yaws)],
        )
    times = {"load_scene": 0.0, "spawn objects": 0.0, "first render": 0.0}
    for name in scenes:
        agent, objects = layouts[name]
        t0 = time.perf_counter()
        world.load_scene(name)
        t1 = time.perf_counter()
        world.place_agent(agent.x, agent.y, agent.yaw)
        for category, variant, x, y, yaw in objects:
            try:
                world.spawn_object(category, variant, x, y, yaw)
            except ValueError:
                pass  # a rest pose is not always a valid spawn pose; the timing is what counts
        t2 = time.perf_counter()
        world.observe()
        t3 = time.perf_counter()
        for key, dt in zip(times, (t1 - t0, t2 - t1, t3 - t2)):
            times[key] += dt * 1000 / len(scenes)
    return times


def reuse_changes_physics(config: WorldConfig, scenes: list[str], sorted_pairs: bool = False) -> list[bool]:
    """Per scene: does episode 3 differ when the world ran episodes 1 and 2 of the scene first, scene kept?

    ``sorted_pairs``: both worlds sort Bullet's contact pairs (``deterministicOverlappingPairs=1``)."""

    def loading(world):  # World.load_scene, then (resetSimulation forgets it) the pair order asked for
        load = world.load_scene

        def load_scene(spec):
            load(spec)
            if sorted_pairs:
                pb.setPhysicsEngineParameter(deterministicOverlappingPairs=1, physicsClientId=world.client)

        return load_scene

    def keep_scene(world):  # what reusing a loaded scene would do: remove the objects only
        for obj in reversed(world.objects):
            pb.removeBody(obj.body, physicsClientId=world.client)
        world.objects = []
        world._seg_lut = np.zeros(1, dtype=np.int32)
        world.grid.clear_objects()
        pb.resetBasePositionAndOrientation(world._agent_body, PARKED, (0, 0, 0, 1), physicsClientId=world.client)
        world._objects_changed()

    def records(world, scene, episode):
        return list(run_episode(world, scene, episode, episode_seed(0, scene, episode), EpisodeConfig(), 50))

    differs = []
    for scene in scenes:
        with World(config) as world:
            world.load_scene = loading(world)
            fresh = records(world, scene, 3)
        with World(config) as world:
            world.load_scene = loading(world)
            records(world, scene, 1)
            world.load_scene = lambda spec, w=world: keep_scene(w)
            records(world, scene, 2)
            reused = records(world, scene, 3)
        differs.append(any(a["pose_after"].tobytes() != b["pose_after"].tobytes() for a, b in zip(fresh, reused)))
    return differs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenes", type=int, default=12)
    parser.add_argument("--resolution", type=int, default=64)
    args = parser.parse_args()
    config = WorldConfig()
    config.camera.resolution = args.resolution
    scenes = all_scene_names()[:: max(1, 120 // args.scenes)][: args.scenes]
    with World(config) as world:
        parts = reset_parts(world, scenes)
    total = sum(parts.values())
    print(f"reset at {args.resolution} px over {len(scenes)} scenes: {total:.1f} ms")
    for key, ms in parts.items():
        print(f"  {key:<14} {ms:6.1f} ms")
    for sorted_pairs in (False, True):
        differs = reuse_changes_physics(config, scenes[:5], sorted_pairs)
        how = "deterministicOverlappingPairs=1" if sorted_pairs else "pybullet's default pair order"
        print(f"scene kept instead of reloaded ({how}): physics differs in {sum(differs)} of {len(differs)} scenes")


if __name__ == "__main__":
    main()

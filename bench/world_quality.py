"""What the world measures and draws: flat frames, spawn shortfalls, interpenetration.

    python bench/world_quality.py [--episodes-per-scene 1] [--steps 50] [--resolution 64] [--scenes all]

Runs the collector's random-policy episodes (no files written) and prints:
- the share of RGB frames that are one flat colour (every pixel within 2 of
  the frame's first pixel in each channel), the visual encoder's blind spots;
- episodes that got fewer objects than they asked for;
- resting states where an object's lowest point is more than 5 mm below the
  floor, or where two bodies interpenetrate by more than 1 cm (pybullet's
  contact distances), counted over every transition's state after the action.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import numpy as np  # noqa: E402
import pybullet as pb  # noqa: E402
from tqdm import tqdm  # noqa: E402

from collect.config import collect_config  # noqa: E402
from collect.episode import run_episode  # noqa: E402
from collect.plan import make_plan  # noqa: E402
from collect.shard import episode_config  # noqa: E402
from sim.config import world_config_from  # noqa: E402
from sim.shapes import lowest_point  # noqa: E402
from sim.world import World  # noqa: E402

FLOOR_SINK_M = 0.005
PENETRATION_M = 0.01


def is_flat(rgb: np.ndarray, tolerance: int = 2) -> bool:
    return bool((np.abs(rgb.astype(np.int16) - rgb[0, 0].astype(np.int16)) <= tolerance).all())


def penetration(world: World) -> tuple[float, float]:
    """(deepest sink of an object's lowest point below z = 0, deepest overlap of an object with any
    other body but the floor), metres: every pair asked of pybullet, no shortcut."""
    c = world.client
    floor = world.scene.static_bodies[0]
    bodies = [b for b in range(pb.getNumBodies(physicsClientId=c)) if b != floor]
    sink, deepest = 0.0, 0.0
    for obj, pose in zip(world.objects, world.object_poses()):
        sink = max(sink, -lowest_point(obj.spec.design, pose[:3], pose[3:]))
        for other in bodies:
            if other != obj.body:
                points = pb.getClosestPoints(obj.body, other, 0.0, physicsClientId=c)
                deepest = max(deepest, -min((p[8] for p in points), default=0.0))
    return sink, deepest


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenes", default="all")
    parser.add_argument("--episodes-per-scene", type=int, default=1)
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--resolution", type=int, default=64)
    args = parser.parse_args()
    cfg = collect_config(
        [
            f"scenes={args.scenes}",
            f"episodes_per_scene={args.episodes_per_scene}",
            f"steps_per_episode={args.steps}",
            f"resolution={args.resolution}",
        ]
    )
    world = World(world_config_from(cfg["world"]))
    ep_cfg = episode_config(cfg)
    jobs = [
        e for shard in make_plan(cfg["scenes"], None, args.episodes_per_scene, 1, cfg["seed"]) for e in shard.episodes
    ]
    frames = flat = short = sinks = overlaps = 0
    for job in tqdm(jobs, desc="episodes"):
        asked = None
        for record in run_episode(world, job.scene, job.episode, job.seed, ep_cfg, args.steps):
            if asked is None:
                asked = record["objects_requested"]
                short += len(record["object_id"]) < asked
            frames += 1
            flat += is_flat(record["rgb"])
            sink, deep = penetration(world)
            sinks += sink > FLOOR_SINK_M
            overlaps += deep > PENETRATION_M
    print(f"{len(jobs)} episodes, {frames} frames at {args.resolution} px")
    print(f"flat frames: {flat} ({flat / frames:.2%})")
    print(f"episodes with fewer objects than asked: {short}")
    print(f"states with an object > {FLOOR_SINK_M * 1000:.0f} mm below the floor: {sinks} ({sinks / frames:.2%})")
    print(f"states with bodies interpenetrating > {PENETRATION_M * 100:.0f} cm: {overlaps} ({overlaps / frames:.2%})")


if __name__ == "__main__":
    main()

"""Simulator speed: navigation and push steps against the render-only rate.

    python bench/sim_step.py [--steps 1000] [--resolutions 64 128 224]

For each resolution, in one process and one run: the render-only rate
(pybullet getCameraImage plus depth/segmentation decoding, nothing else), the
rate of navigation steps (MoveAhead / Rotate / Look through World.step), their
ratio, and the rate and mean time of push steps that hit an object, in a
scene with 10 movable objects. Also the mean scene load time.
Targets: nav >= 0.85 x render-only; push <= 15 ms at 64 px; load <= 1 s.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from sim.actions import Action
from sim.config import WorldConfig
from sim.scenes import ROOM_TYPES
from sim.world import World

NAV = [Action.MoveAhead, Action.RotateLeft, Action.MoveAhead, Action.LookDown, Action.RotateRight, Action.LookUp]


def populated_world(resolution: int, seed: int) -> tuple[World, np.random.Generator]:
    cfg = WorldConfig()
    cfg.camera.resolution = resolution
    world = World(cfg)
    world.load_scene("living_room_03")
    rng = np.random.default_rng(seed)
    world.place_agent_random(rng)
    ids = world.spawn_random_objects(10, rng)
    assert len(ids) == 10, "could not spawn 10 objects"
    return world, rng


def render_rate(world: World, poses: list[np.ndarray]) -> float:
    """Render-only rate over the same camera poses the navigation run visited."""
    t = time.perf_counter()
    for pose in poses:
        world.renderer.render(pose)
    return len(poses) / (time.perf_counter() - t)


def nav_rate(world: World, n: int) -> tuple[float, float, list[np.ndarray], float]:
    """Steps/s over all steps and over successful ones (each renders a new view),
    the camera pose after each successful step, and the share that succeeded."""
    poses, ok_times, total = [], [], 0.0
    for k in range(n):
        t = time.perf_counter()
        r = world.step(NAV[k % len(NAV)])
        dt = time.perf_counter() - t
        total += dt
        if r.success:
            ok_times.append(dt)
            poses.append(r.camera)
    return n / total, len(ok_times) / sum(ok_times), poses, len(ok_times) / n


def push_times(world: World, rng: np.random.Generator, n: int) -> list[float]:
    """Time of World.step for pushes that found an object (setup moves not timed)."""
    times = []
    pushes = [Action.PushAhead, Action.PushBack, Action.PushLeft, Action.PushRight]
    while len(times) < n:
        world.place_agent_random(rng)
        for _ in range(4):
            if world.visible_objects().any():
                break
            world.step(Action.RotateLeft)
        else:
            continue
        t = time.perf_counter()
        r = world.step(pushes[len(times) % 4])
        if r.pushed_object is not None:
            times.append(time.perf_counter() - t)
    return times


def load_time(n_per_type: int = 3) -> float:
    world = World(WorldConfig())
    names = [f"{t}_{i:02d}" for t in ROOM_TYPES for i in range(1, n_per_type + 1)]
    t = time.perf_counter()
    for name in names:
        world.load_scene(name)
    world.close()
    return (time.perf_counter() - t) / len(names)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=1000)  # fewer give noisy ratios at 64 px
    parser.add_argument("--resolutions", type=int, nargs="+", default=[64, 128, 224])
    args = parser.parse_args()
    print(f"scene load (fresh layout + bodies + static grid): {1000 * load_time():.1f} ms mean over 12 scenes")
    print("render-only renders the poses the successful nav steps reached; a failed move renders nothing,")
    print("so 'ok nav/s' (successful steps only) is the honest comparison")
    print(
        f"{'px':>4} {'render/s':>9} {'nav/s':>8} {'ok nav/s':>9} {'ok share':>8} {'ok/render':>10} "
        f"{'push/s':>7} {'push ms':>8}"
    )
    for res in args.resolutions:
        world, rng = populated_world(res, seed=0)
        render_rate(world, [world.camera_pose] * 20)  # warm-up
        nav, ok_nav, poses, ok = nav_rate(world, args.steps)
        render = render_rate(world, poses)
        pushes = push_times(world, rng, max(20, args.steps // 5))
        world.close()
        print(
            f"{res:>4} {render:>9.1f} {nav:>8.1f} {ok_nav:>9.1f} {ok:>8.0%} {ok_nav / render:>10.2f} "
            f"{1 / np.mean(pushes):>7.1f} {1000 * np.mean(pushes):>8.2f}"
        )


if __name__ == "__main__":
    main()

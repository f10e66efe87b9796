"""A look at the world: ``python -m sim.show kitchen_01 --out view.png``.

Draws a contact sheet of one scene: the agent's RGB, depth and segmentation
views and a top-down map with walls, furniture, movable objects, the cells
the agent can reach and the agent with its field of view. Extra arguments are
Hydra overrides of ``conf/show.yaml`` (e.g. ``world.camera.resolution=128``).
"""

from __future__ import annotations

import argparse
import math

import cv2
import numpy as np

from cli import compose, run_main
from sim.config import world_config_from
from sim.draw import contact_sheet
from sim.world import World


def open_view(world: World) -> tuple[tuple[float, float], float]:
    """The free cell and heading that look at the most open floor 0.5-2 m ahead."""
    grid = world.grid
    free = np.argwhere(grid.free())
    centres = (free + 0.5) * grid.cell
    best, best_score = None, -1.0
    for x, y in centres:
        for q in range(4):
            yaw = q * math.pi / 2
            rel = centres - (x, y)
            along = rel @ (math.cos(yaw), math.sin(yaw))
            across = rel @ (-math.sin(yaw), math.cos(yaw))
            score = np.sum((along > 0.5) & (along < 2.0) & (np.abs(across) < along))
            if score > best_score:
                best, best_score = ((float(x), float(y)), yaw), score
    return best


def build_demo_world(cfg) -> World:
    """Load the scene, place the agent and spawn objects in front of it."""
    world = World(world_config_from(cfg.world))
    world.load_scene(cfg.scene)
    rng = np.random.default_rng(cfg.seed)
    (x, y), yaw = open_view(world)
    world.place_agent(x, y, yaw)
    ahead = (x + 1.0 * math.cos(yaw), y + 1.0 * math.sin(yaw))
    world.spawn_random_objects(cfg.objects, rng, variants=list(cfg.variants), near=ahead, max_distance=1.5)
    return world


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sim.show", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "scene", nargs="?", default=None, help="scene name, e.g. kitchen_01 (default from conf/show.yaml)"
    )
    parser.add_argument("--out", default=None, help="PNG to write (default view.png)")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. world.camera.resolution=128 objects=8")
    args = parser.parse_intermixed_args(argv)
    overrides = list(args.overrides)
    if args.scene and "=" in args.scene:  # only overrides were given
        overrides.insert(0, args.scene)
    elif args.scene:
        overrides.append(f"scene={args.scene}")
    if args.out:
        overrides.append(f"out={args.out}")
    cfg = compose("show", overrides)
    world = build_demo_world(cfg)
    sheet = contact_sheet(world)
    cv2.imwrite(cfg.out, sheet[..., ::-1])
    print(
        f"wrote {cfg.out}: {world.scene.spec.name}, {len(world.objects)} movable objects, agent at {world.agent_pose}"
    )
    world.close()
    return 0


if __name__ == "__main__":
    run_main(main, config_name="show")

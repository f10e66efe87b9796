"""A look at the world: ``python -m sim.show scene=kitchen_01 out=view.png``.

Draws a contact sheet of one scene: the agent's RGB, depth and segmentation
views and a top-down map with walls, furniture, movable objects, the cells
the agent can reach and the agent with its field of view. The settings are
Hydra overrides of ``conf/show.yaml`` (e.g. ``world.camera.resolution=128 objects=8``).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import cv2
import numpy as np

from cli import UsageError, compose, run_main
from cli.args import key_value_only
from sim.config import world_config_from
from sim.draw import contact_sheet
from sim.vocab import VARIANTS
from sim.world import World


def check_show_config(cfg) -> None:
    """Refuse, in one line, settings that would draw a sheet other than the one asked for."""
    if cfg.objects < 0:
        raise UsageError(f"objects={cfg.objects}; must be an integer >= 0")
    if not cfg.variants or any(v not in VARIANTS for v in cfg.variants):
        raise UsageError(f"variants={list(cfg.variants)}; must be a non-empty list of {list(VARIANTS)}")
    if not 0 <= cfg.seed < 2**32:
        raise UsageError(f"seed={cfg.seed}; must be an integer from 0 to {2**32 - 1}")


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


def write_image(path: Path, bgr: np.ndarray) -> None:
    """The sheet under a temporary name, then renamed (sim sits below data.atomic): never half an image."""
    ok, encoded = cv2.imencode(path.suffix or ".png", bgr)
    if not ok:
        raise UsageError(f"out={path}: OpenCV cannot write {path.suffix!r} images; use .png or .jpg")
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_bytes(encoded.tobytes())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def main(argv: list[str] | None = None) -> int:
    import sys

    overrides = key_value_only(sys.argv[1:] if argv is None else list(argv), "sim.show", positional="scene")
    cfg = compose("show", overrides)
    check_show_config(cfg)
    world = build_demo_world(cfg)
    sheet = contact_sheet(world)
    write_image(Path(cfg.out), sheet[..., ::-1])
    placed = len(world.objects)
    short = f" ({cfg.objects} asked: the rest found no free floor near the agent)" if placed < cfg.objects else ""
    print(f"wrote {cfg.out}: {world.scene.spec.name}, {placed} movable objects{short}, agent at {world.agent_pose}")
    world.close()
    return 0


if __name__ == "__main__":
    run_main(main, config_name="show")

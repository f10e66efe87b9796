"""Segmenter inference time per frame beside the simulator's step, in one process and one run.

    python -m train_seg.bench [checkpoint=checkpoints/seg/segmenter.pt] [threads=1] ['resolutions=[64,224]']

For 64 and 224 px: the mean time of one navigation step of the world (render
included, 10 movable objects, as bench/sim_step.py) and the segmenter's
``predict_categories`` per frame at batch 1 and 4. Without a checkpoint the
default architecture is timed (the weights do not change the time).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import torch

from cli import run_main
from cli.args import settings
from nie_models.segmenter import Segmenter, load_segmenter, predict_categories
from sim.actions import Action
from sim.config import WorldConfig
from sim.world import World

NAV = [Action.MoveAhead, Action.RotateLeft, Action.MoveAhead, Action.LookDown, Action.RotateRight, Action.LookUp]


def env_step_ms(resolution: int, steps: int) -> float:
    cfg = WorldConfig()
    cfg.camera.resolution = resolution
    with World(cfg) as world:
        world.load_scene("living_room_03")
        rng = np.random.default_rng(0)
        world.place_agent_random(rng)
        world.spawn_random_objects(10, rng)
        world.observe()
        t = time.perf_counter()
        for k in range(steps):
            world.step(NAV[k % len(NAV)])
            world.observe()
        return 1000 * (time.perf_counter() - t) / steps


def segmenter_ms(model: Segmenter, resolution: int, batch: int, repeats: int) -> float:
    rgb = torch.randint(0, 256, (batch, 3, resolution, resolution), dtype=torch.uint8)
    depth = torch.rand(batch, 1, resolution, resolution) * 5
    for _ in range(3):  # warm-up: oneDNN picks its kernels on the first calls
        predict_categories(model, rgb, depth)
    t = time.perf_counter()
    for _ in range(repeats):
        predict_categories(model, rgb, depth)
    return 1000 * (time.perf_counter() - t) / repeats / batch


@dataclass
class SegBenchConfig:
    """Every setting of ``python -m train_seg.bench``."""

    checkpoint: str | None = None  # train_seg's export; none: the default architecture, untrained
    threads: int = 1  # torch threads (1: as RL runs beside its envs)
    resolutions: list[int] = field(default_factory=lambda: [64, 224])
    steps: int = 300  # world steps timed per resolution


def main(argv: list[str] | None = None) -> None:
    args = settings(SegBenchConfig, argv, "train_seg.bench")
    torch.set_num_threads(args.threads)
    model = load_segmenter(args.checkpoint)[0] if args.checkpoint else Segmenter()
    params = sum(p.numel() for p in model.parameters())
    print(f"segmenter {model.config}, {params:,} parameters, {args.threads} torch thread(s)")
    print(f"{'px':>4} {'env step ms':>12} {'seg ms b1':>10} {'seg ms/frame b4':>16}")
    for res in args.resolutions:
        repeats = max(5, args.steps // (1 if res <= 64 else 10))
        env = env_step_ms(res, args.steps)
        b1 = segmenter_ms(model, res, 1, repeats)
        b4 = segmenter_ms(model, res, 4, max(3, repeats // 4))
        print(f"{res:>4} {env:>12.2f} {b1:>10.2f} {b4:>16.2f}")


if __name__ == "__main__":
    run_main(main)

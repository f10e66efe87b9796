"""The planner's cost per step on one core, per model, all in one run.

    python bench/planner.py [--episodes episodes/objplace_d2/test.jsonl] [--steps 40] [--out FILE]

Plays the first episodes of the file with each planner model (rl.planner: ego, the NIE, the ego-exact
NIE, the pybullet copy of the world) at the settings the records use (rl.planner.PlannerConfig's
defaults unless given: --samples, --iterations, --horizon), torch on one thread, and prints per model
the milliseconds a step takes: CPU time of this process (what one core spends; it does not grow when
other jobs share the machine) and wall time (which does). A step is one ``Agent.act``: keypoints from
the observation, the memory, the search; env stepping is left out. Goal (issue 33): <= 100 ms a step.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
import torch  # noqa: E402

from rl.env import InteractiveNavEnv  # noqa: E402
from rl.planner import PlannerConfig, make_planner  # noqa: E402
from sim.actions import Action  # noqa: E402

MODELS = {
    "ego": {"model": "ego"},
    "nie": {"model": "engine", "engine": "checkpoints/nie/bedrooms_64.pt"},
    "nie_ego_exact": {"model": "engine", "engine": "checkpoints/nie/ego_exact.pt"},
    "pybullet": {"model": "pybullet"},
}


def time_model(env: InteractiveNavEnv, cfg: PlannerConfig, steps: int) -> dict:
    """Plan ``steps`` steps over the env's first episodes; CPU and wall ms of each ``act``."""
    agent = make_planner(cfg, env.world.config, seed=0)
    cpu, wall = [], []
    episode = 0
    obs, _ = env.reset(options={"episode": episode})
    agent.reset(env, obs, episode)
    try:
        while len(cpu) < steps:
            c0, w0 = time.process_time(), time.perf_counter()
            action = agent.act(obs)
            cpu.append(time.process_time() - c0)
            wall.append(time.perf_counter() - w0)
            obs, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated or action == Action.End:
                episode = (episode + 1) % len(env.episodes)
                obs, _ = env.reset(options={"episode": episode})
                agent.reset(env, obs, episode)
    finally:
        if hasattr(agent, "close"):
            agent.close()
    cpu_ms, wall_ms = 1000 * np.array(cpu), 1000 * np.array(wall)
    return {
        "steps": steps,
        "cpu_ms_median": float(np.median(cpu_ms)),
        "cpu_ms_mean": float(cpu_ms.mean()),
        "wall_ms_median": float(np.median(wall_ms)),
        "wall_ms_mean": float(wall_ms.mean()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", default="episodes/objplace_d2/test.jsonl")
    parser.add_argument("--task", default="objplace")
    parser.add_argument("--steps", type=int, default=40, help="planning steps timed per model")
    parser.add_argument("--models", default=",".join(MODELS), help=f"some of {','.join(MODELS)}")
    parser.add_argument("--samples", type=int)
    parser.add_argument("--iterations", type=int)
    parser.add_argument("--horizon", type=int)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    torch.set_num_threads(1)
    search = {k: getattr(args, k) for k in ("samples", "iterations", "horizon") if getattr(args, k) is not None}
    env = InteractiveNavEnv(
        args.task, args.episodes, {"camera": {"resolution": 64}}, 500, keypoints=True, shuffle=False
    )
    rows = {}
    try:
        for name in args.models.split(","):
            if name not in MODELS:
                sys.exit(f"error: --models {name!r}; valid: {', '.join(MODELS)}")
            cfg = PlannerConfig(**MODELS[name], **search)
            rows[name] = time_model(env, cfg, args.steps) | {"settings": MODELS[name] | search}
            r = rows[name]
            print(
                f"{name:>14}: {r['cpu_ms_median']:6.1f} ms CPU a step (median; mean {r['cpu_ms_mean']:.1f}), "
                f"wall {r['wall_ms_median']:.1f} ms, {args.steps} steps, torch 1 thread"
            )
    finally:
        env.close()
    cfg = PlannerConfig(**search)
    print(f"search: horizon {cfg.horizon}, samples {cfg.samples}, iterations {cfg.iterations}; goal <= 100 ms a step")
    if args.out:
        from cli.platform_info import platform_info
        from data.atomic import write_json_atomic

        search_used = {"horizon": cfg.horizon, "samples": cfg.samples, "iterations": cfg.iterations}
        record = {"episodes": args.episodes, "search": search_used, "models": rows, "platform": platform_info()}
        write_json_atomic(args.out, record)
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

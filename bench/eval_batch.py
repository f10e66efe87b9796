"""Batched evaluation against one episode at a time: episodes/s for N = 1, N = 8 and N = 8 in 2 processes.

    python bench/eval_batch.py [EPISODES] [--count 48] [--run DIR] [--threads 1]

On the same episodes (default: ``episodes/obsnav_small/test.jsonl`` if it exists, else 24 ObsNav test
episodes of the test bedrooms generated here) and the same policy (``--run``'s, else an untrained
PPO network at 64 px, whose long episodes are the worst case), ``rl.eval.evaluate_job`` runs with 1
and with 8 episodes in flight, and with 8 in flight in each of 2 worker processes (``rl.eval
workers=2``; their start-up is counted). Prints episodes/s and env steps/s of each, the ratio to
N = 1, and how many episodes ended differently (each draws from its own generator, so none should).
Target: >= 3x.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import torch  # noqa: E402

from nie_models import zoo  # noqa: E402
from rl import checkpoint  # noqa: E402
from rl.episode_file import load_episodes  # noqa: E402
from rl.episodes import generate  # noqa: E402
from rl.eval import EvalJob, evaluate_job  # noqa: E402
from rl.tasks import GenerationConfig  # noqa: E402

RES = 64


def episodes_for(path: str | None, count: int) -> list:
    if path or Path("episodes/obsnav_small/test.jsonl").exists():
        return load_episodes(path or "episodes/obsnav_small/test.jsonl", "obsnav")[:count]
    gen = GenerationConfig(min_distance_m=1.0, max_distance_m=3.0)
    return generate("obsnav", "test", "bedrooms", min(count, 24), 0, gen, RES, progress=False, workers=2)[0]


def timed(policy, episodes: list, batch: int, max_steps: int, workers: int, threads: int) -> tuple[float, dict]:
    world = {"camera": {"resolution": policy.config.resolution}}
    job = EvalJob(policy, "obsnav", episodes, world, max_steps, batch)
    start = time.perf_counter()  # worker processes' start-up included
    result = evaluate_job(job, len(episodes), workers, threads)
    return time.perf_counter() - start, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("episodes", nargs="?")
    parser.add_argument("--count", type=int, default=48)
    parser.add_argument("--run", help="a trained run folder (policy.pt); default an untrained PPO network")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--max-steps", type=int, default=100)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    episodes = episodes_for(args.episodes, args.count)
    if args.run:
        policy, _ = checkpoint.load_policy(checkpoint.policy_file(Path(args.run)))
    else:
        torch.manual_seed(0)
        policy = zoo.build("rgbd", "obsnav", RES).eval()
    rates, outcomes = {}, {}
    for name, batch, workers in (("N=1", 1, 1), ("N=8", 8, 1), ("N=8 x 2 workers", 8, 2)):
        seconds, result = timed(policy, episodes, batch, args.max_steps, workers, args.threads)
        steps = sum(e["steps"] for e in result["episodes"])
        rates[name] = (len(episodes) / seconds, steps / seconds, seconds)
        outcomes[name] = [(e["success"], e["steps"], e["fdt"]) for e in result["episodes"]]
    who = args.run or "untrained"
    print(f"{len(episodes)} ObsNav episodes, {RES} px, torch threads {args.threads}, policy {who}")
    for name, (eps, sps, seconds) in rates.items():
        differ = sum(a != b for a, b in zip(outcomes["N=1"], outcomes[name]))
        print(
            f"  {name:16s} {eps:6.2f} episodes/s, {sps:5.0f} env steps/s ({seconds:5.1f} s), "
            f"{eps / rates['N=1'][0]:.2f}x N=1 (target >= 3x); episodes ending differently from N=1: {differ}"
        )


if __name__ == "__main__":
    main()

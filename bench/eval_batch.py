"""Batched evaluation against one episode at a time: episodes/s for N = 1 and N = 8, in one run.

    python bench/eval_batch.py [EPISODES] [--count 48] [--run DIR] [--threads 1]

On the same episodes (default: ``episodes/obsnav_small/test.jsonl`` if it exists, else 24 ObsNav test
episodes of the test bedrooms generated here) and the same policy (``--run``'s, else an untrained
PPO network at 64 px, whose long episodes are the worst case), ``rl.eval.evaluate`` runs with 1 and
with 8 episodes in flight. Prints episodes/s and env steps/s of each, their ratio, and how many
episodes ended differently (each draws from its own generator, so none should). Target: >= 3x.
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
from rl.env import InteractiveNavEnv  # noqa: E402
from rl.episode_file import load_episodes  # noqa: E402
from rl.episodes import generate  # noqa: E402
from rl.eval import evaluate  # noqa: E402
from rl.tasks import GenerationConfig  # noqa: E402

RES = 64


def episodes_for(path: str | None, count: int) -> list:
    if path or Path("episodes/obsnav_small/test.jsonl").exists():
        return load_episodes(path or "episodes/obsnav_small/test.jsonl", "obsnav")[:count]
    gen = GenerationConfig(min_distance_m=1.0, max_distance_m=3.0)
    return generate("obsnav", "test", "bedrooms", min(count, 24), 0, gen, RES, progress=False, workers=2)[0]


def timed(policy, episodes: list, batch: int, max_steps: int) -> tuple[float, dict]:
    needs = zoo.needs(policy.config)
    envs = [
        InteractiveNavEnv(
            "obsnav", episodes, {}, max_steps, shuffle=False, resolution=policy.config.resolution, **needs
        )
        for _ in range(batch)
    ]
    start = time.perf_counter()
    result = evaluate(policy, envs, len(episodes), seed=0)
    seconds = time.perf_counter() - start
    for env in envs:
        env.close()
    return seconds, result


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
    for batch in (1, 8):
        seconds, result = timed(policy, episodes, batch, args.max_steps)
        steps = sum(e["steps"] for e in result["episodes"])
        rates[batch] = (len(episodes) / seconds, steps / seconds, seconds)
        outcomes[batch] = [(e["success"], e["steps"], e["fdt"]) for e in result["episodes"]]
    differ = sum(a != b for a, b in zip(outcomes[1], outcomes[8]))
    who = args.run or "untrained"
    print(f"{len(episodes)} ObsNav episodes, {RES} px, torch threads {args.threads}, policy {who}")
    for batch, (eps, sps, seconds) in rates.items():
        print(f"  N={batch}: {eps:.2f} episodes/s, {sps:.0f} env steps/s ({seconds:.1f} s)")
    ratio = rates[8][0] / rates[1][0]
    print(f"  N=8 / N=1: {ratio:.2f}x episodes/s (target >= 3x); episodes ending differently: {differ}")


if __name__ == "__main__":
    main()

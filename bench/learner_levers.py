"""What each lever on the learner would give, measured in one run: the PPO update of the ladder.

    python bench/learner_levers.py [--envs 8] [--repeats 5] [--no-compile]

For the paper's network (``rgbd``) and the joint NIE (``nie`` with its engine learning), one PPO
update of the ladder's recipe (``ppo=paper``: 3 epochs, 1 minibatch per epoch of ``--envs`` x 30
steps at 64 px) on the same random rollout (bench/rl.py's ``learner_inputs``), timed as:

- ``eager``: as rl.train runs it;
- ``channels-last``: the convolution weights in channels-last memory (the images already reach
  the CNN as NHWC views);
- ``compiled``: the visual encoders compiled by ``torch.compile`` (inductor; the first update pays
  the compilation, reported apart).

Each variant starts from the same weights and optimizer state, so their update statistics (policy
and value loss, entropy, L_NIE, the gradient norm) must agree to float rounding; the script prints
the largest relative difference. Variants are timed in turns (eager, channels-last, compiled, and
again), so a machine shared with other jobs slows them alike; the figures are medians.
"""

from __future__ import annotations

import argparse
import copy
import importlib.util
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

HERE = Path(__file__).resolve().parent
sys.path = [p for p in sys.path if Path(p or ".").resolve() != HERE]
_spec = importlib.util.spec_from_file_location("bench_rl", HERE / "rl.py")
bench_rl = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench_rl)

from omegaconf import OmegaConf  # noqa: E402

from cli import compose  # noqa: E402
from rl.ppo import PPOConfig, update  # noqa: E402

STATS = ("policy_loss", "value_loss", "entropy", "nie_loss", "grad_norm")


def paper_ppo() -> PPOConfig:
    return PPOConfig(**OmegaConf.to_container(compose("rl_train", ["ppo=paper"]).ppo, resolve=True))


def variant(policy: torch.nn.Module, name: str) -> torch.nn.Module:
    policy = copy.deepcopy(policy)
    if name == "channels-last":
        policy = policy.to(memory_format=torch.channels_last)
    elif name == "compiled":
        for attr in ("encoder", "nie_encoder", "segmentation"):
            if getattr(policy, attr, None) is not None:
                setattr(policy, attr, torch.compile(getattr(policy, attr)))
    return policy


def one_update(policy, roll, ppo) -> tuple[float, dict]:
    optimizer = torch.optim.Adam(policy.parameters(), lr=ppo.lr, eps=ppo.adam_eps, fused=True)
    t = time.perf_counter()
    stats = update(policy, optimizer, roll, ppo, np.random.default_rng(0))
    return (time.perf_counter() - t) * 1e3, stats


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--envs", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--no-compile", action="store_true", help="leave torch.compile out (it needs a C compiler)")
    args = parser.parse_args()
    torch.set_num_threads(1)  # as the ladder's runs (torch_threads=1)
    names = ["eager", "channels-last"] + ([] if args.no_compile else ["compiled"])
    ppo = paper_ppo()
    print(f"one PPO update (ppo=paper), {args.envs} envs x {ppo.rollout} steps at 64 px, 1 torch thread")
    for model in ("rgbd", "nie"):
        base, roll, ppo = bench_rl.learner_inputs(model, args.envs, ppo)
        policies = {n: variant(base, n) for n in names}
        first, stats = {}, {}
        for n in names:  # the first update of each: warm-up (and compilation), and the statistics compared
            first[n], stats[n] = one_update(copy.deepcopy(policies[n]), roll, ppo)
        times = {n: [] for n in names}
        for _ in range(args.repeats):
            for n in names:
                times[n].append(one_update(copy.deepcopy(policies[n]), roll, ppo)[0])
        eager = statistics.median(times["eager"])
        print(f"  {model}:")
        for n in names:
            ms = statistics.median(times[n])
            diff = max(
                abs(float(stats[n][k]) - float(stats["eager"][k])) / max(abs(float(stats["eager"][k])), 1e-12)
                for k in STATS
                if k in stats["eager"]
            )
            print(
                f"    {n:14s} {ms:8.1f} ms  ({eager / ms:.2f} x eager; first update {first[n]:.0f} ms; "
                f"largest relative difference of the update's statistics from eager {diff:.1e})"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())

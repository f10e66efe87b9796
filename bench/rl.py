"""RL training throughput at 64 px on this machine, all in one run.

    python bench/rl.py [--steps 960] [--envs 4[,8,16]]
    python bench/rl.py --learner-only   # only the PPO update, float32 beside amp=bf16

Measures, on the same ObsNav episodes and env settings:
- env-only: steps/s of the vectorised envs under random actions, twice:
  uniform over all 10 actions, which is what an untrained policy does (the
  training runs below are untrained policies, so this is the same env
  workload: about one step in ten is End, and each End resets the episode),
  and without End (long episodes, as a trained agent has);
- our PPO (rgbd) and NIE (nie) training: env steps/s of rl.train's loop
  (rollouts of 30 steps and the 3-epoch update), from its metrics.csv, so
  start-up (imports, env processes) is left out; and how that time splits
  between waiting on the envs and the learner;
- sb3-contrib's RecurrentPPO on the same envs with a comparable network
  (a NatureCNN per image, LSTM 512; depth given as uint8 so it too gets a CNN).
- the learner alone: one PPO update (3 epochs over a 30-step rollout of
  ``--envs`` envs) in float32 and under ``amp=bf16`` autocast, for rgbd and
  the joint NIE, and whether this CPU has bfloat16 instructions (without them both amp=bf16 legs are
  skipped, and the bench says why: rl.train refuses amp=bf16 where autocast would be emulated). The rollout
  is random but shaped like a real one: episodes start one step in ten and a
  frame sees few objects (what the GRU and the NIE's costs depend on).
- CPU seconds per env step of each (all processes), and from them the most
  that overlapping the envs' stepping with the learner (double-buffered
  sampling) could give here: every core busy all the time, cores / CPU per step;
- with ``--envs 4,8,16``: env-only and our PPO again at each further count.
Targets (the throughput this bench was written to reach): ours >= 0.65 x env-only (NIE 0.55x,
joint NIE 0.45x); ours >= 2 x sb3-contrib.

The split shows where a training step's time goes: waiting on the envs
(stepping in their processes) or in the learner (forward passes, update);
the two take turns on the same two cores.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import sys
import tempfile
import time
from pathlib import Path

# Run as a script, this file's folder comes first on sys.path and its name
# would shadow the `rl` package; take the folder out.
sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from omegaconf import OmegaConf  # noqa: E402

from cli import compose  # noqa: E402
from cli.platform_info import native_bf16  # noqa: E402
from nie_models import zoo  # noqa: E402
from nie_models.keypoints import NUM_KEYPOINTS  # noqa: E402
from rl.env import InteractiveNavEnv  # noqa: E402
from rl.episode_file import write  # noqa: E402
from rl.episodes import generate  # noqa: E402
from rl.ppo import PPOConfig, advantages, update  # noqa: E402
from rl.rollout import Rollout  # noqa: E402
from rl.run_log import read_metrics  # noqa: E402
from rl.tasks import GenerationConfig  # noqa: E402
from rl.train import train  # noqa: E402
from sim.actions import Action  # noqa: E402
from sim.catalog import NUM_CATEGORIES  # noqa: E402

RES = 64
WORLD = {"camera": {"resolution": RES}}


def cpu_seconds() -> float:
    """CPU seconds of this process and of its children that have ended (the env workers, once closed)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def env_only_rate(episodes, n: int, steps: int, with_end: bool) -> tuple[float, float]:
    """(env steps/s, CPU seconds per env step) of ``n`` env processes under random actions."""
    cpu = cpu_seconds()
    envs = gym.vector.AsyncVectorEnv(
        [lambda: InteractiveNavEnv("obsnav", episodes, WORLD)] * n,
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
        context="fork",
    )
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    t = time.perf_counter()
    actions = len(Action) if with_end else int(Action.End)  # End is the last action
    for _ in range(steps // n):
        envs.step(rng.integers(0, actions, n))
    rate = (steps // n) * n / (time.perf_counter() - t)
    envs.close()
    return rate, (cpu_seconds() - cpu) / ((steps // n) * n)


def ours_rate(overrides: list[str], episodes_file: Path, out: Path, n: int, steps: int):
    """Training env steps/s over the PPO updates; seconds per env step waiting on the envs and in the learner;
    CPU seconds per env step of the whole call, the env processes' included."""
    args = [f"episodes={episodes_file}", f"resolution={RES}", f"num_envs={n}", "vector=async", f"total_steps={steps}"]
    args += [f"out={out}", "checkpoint_every=10000", "checkpoint_every_s=1e9", "resume=false", "progress=false"]
    cfg = OmegaConf.to_container(compose("rl_train", [*args, *overrides]), resolve=True)
    cpu = cpu_seconds()
    with contextlib.redirect_stdout(io.StringIO()):
        train(cfg)
    cpu = cpu_seconds() - cpu
    rows = read_metrics(out / "metrics.csv", ("global_step", "env_s", "learner_s"))
    done = int(rows[-1]["global_step"])
    env_s = sum(r["env_s"] for r in rows)
    learner_s = sum(r["learner_s"] for r in rows)
    return done / (env_s + learner_s), env_s / done, learner_s / done, cpu / done


def bf16_instructions() -> str:
    """What this CPU offers for bfloat16 (from /proc/cpuinfo), or that it offers nothing."""
    try:
        flags = set(open("/proc/cpuinfo").read().split())
    except OSError:
        return "unknown (no /proc/cpuinfo)"
    found = sorted(f for f in ("avx512_bf16", "amx_bf16", "amx_tile") if f in flags)
    return ", ".join(found) if found else "none (bf16 is emulated: expect it slower)"


def bf16_skip_reason() -> str | None:
    """Why the amp=bf16 legs cannot run here (rl.train refuses amp=bf16 without the instructions), or None."""
    if native_bf16():
        return None
    return "this CPU has no bfloat16 instructions (avx512_bf16, amx_bf16): rl.train refuses amp=bf16 here"


def learner_ms(model: str, n: int, amp: str, repeats: int = 3) -> float:
    """Milliseconds per PPO update (the paper's 3 epochs, 2 minibatches) on a random 30-step rollout."""
    policy, roll, ppo = learner_inputs(model, n, PPOConfig())
    optimizer = torch.optim.Adam(policy.parameters(), lr=ppo.lr, eps=1e-5, fused=True)
    update(policy, optimizer, roll, ppo, np.random.default_rng(0), amp)  # warm-up: kernels picked, memory taken
    t = time.perf_counter()
    for _ in range(repeats):
        update(policy, optimizer, roll, ppo, np.random.default_rng(0), amp)
    return (time.perf_counter() - t) / repeats * 1e3


def learner_inputs(model: str, n: int, ppo: PPOConfig) -> tuple:
    """(policy, rollout, ppo): the zoo's ``model`` seeded at 0 and a random 30-step rollout of ``n`` envs,
    shaped like a real one, with its advantages."""
    torch.manual_seed(0)
    policy = zoo.build(model, "obsnav", RES)
    g = torch.Generator().manual_seed(0)
    T = ppo.rollout
    obs = {
        "rgb": torch.randint(0, 256, (n, RES, RES, 3), generator=g, dtype=torch.uint8),
        "depth": torch.rand(n, RES, RES, 1, generator=g) * 5,
        "goal": torch.rand(n, 2, generator=g),
        "keypoints": torch.randn(n, NUM_CATEGORIES, NUM_KEYPOINTS, 3, generator=g),
        # as ObsNav frames at 64 px: a few objects in view (0.15 of the 20 slots per frame on average)
        "keypoint_mask": torch.rand(n, NUM_CATEGORIES, generator=g) > 0.99,
    }
    roll = Rollout(T, {k: obs[k] for k in policy.input_keys}, policy.initial_state(n), 0, policy.learns_nie)
    for k, v in roll.obs.items():
        v.copy_(obs[k].expand(T, *obs[k].shape))
    roll.actions.random_(0, len(Action), generator=g)
    roll.rewards.normal_(generator=g)
    roll.starts = (torch.rand(T, n, generator=g) < 0.1).float()  # an untrained policy ends one step in ten
    roll.starts[0] = 1.0
    advantages(roll, ppo)
    return policy, roll, ppo


def learner_report(n: int) -> None:
    print(f"learner only: one PPO update, {n} envs x 30 steps at {RES} px, torch threads {torch.get_num_threads()}")
    print(f"CPU bfloat16 instructions: {bf16_instructions()}")
    skip = bf16_skip_reason()
    for model in ("rgbd", "nie"):
        fp32 = learner_ms(model, n, "none")
        if skip:
            print(f"  {model:5s} float32 {fp32:7.1f} ms   amp=bf16 skipped: {skip}")
            continue
        bf16 = learner_ms(model, n, "bf16")
        print(f"  {model:5s} float32 {fp32:7.1f} ms   amp=bf16 {bf16:7.1f} ms   ({fp32 / bf16:.2f} x)")


class Sb3Obs(gym.ObservationWrapper):
    """rgb as is, depth as uint8 (so sb3 gives it a CNN too), goal as a vector."""

    def __init__(self, env):
        super().__init__(env)
        self.observation_space = gym.spaces.Dict(
            {
                "rgb": env.observation_space["rgb"],
                "depth": gym.spaces.Box(0, 255, (RES, RES, 1), np.uint8),
                "goal": env.observation_space["goal"],
            }
        )

    def observation(self, obs):
        depth = np.clip(obs["depth"] / 5.0 * 255, 0, 255).astype(np.uint8)
        return {"rgb": obs["rgb"], "depth": depth, "goal": obs["goal"]}


def sb3_rate(episodes, n: int, steps: int) -> float:
    from sb3_contrib import RecurrentPPO
    from stable_baselines3.common.vec_env import SubprocVecEnv

    envs = SubprocVecEnv([lambda: Sb3Obs(InteractiveNavEnv("obsnav", episodes, WORLD))] * n, start_method="fork")
    model = RecurrentPPO(
        "MultiInputLstmPolicy",
        envs,
        n_steps=30,
        batch_size=30 * n // 2,
        n_epochs=3,
        clip_range=0.1,
        learning_rate=3e-4,
        gamma=0.99,
        gae_lambda=0.95,
        ent_coef=0.01,
        vf_coef=0.5,
        max_grad_norm=0.5,
        policy_kwargs={"lstm_hidden_size": 512, "features_extractor_kwargs": {"cnn_output_dim": 512}},
        device="cpu",
        seed=0,
        verbose=0,
    )
    t = time.perf_counter()
    model.learn(total_timesteps=steps)
    rate = model.num_timesteps / (time.perf_counter() - t)
    envs.close()
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=960)
    parser.add_argument("--envs", default="4", help="env counts, e.g. 4,8,16: the full table at the first")
    parser.add_argument("--learner-only", action="store_true", help="only the PPO update, float32 beside bf16")
    args = parser.parse_args()
    counts = [int(c) for c in str(args.envs).split(",")]
    torch.set_num_threads(2)
    if args.learner_only:
        learner_report(counts[0])
        return
    n = counts[0]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        episodes, _ = generate("obsnav", "train", "kitchens", 12, 0, GenerationConfig(), RES, progress=False)
        write(tmp / "episodes", "train", episodes, {})
        from train_nie.module import NIEPretraining

        torch.save(NIEPretraining(RES).export(), tmp / "nie.pt")
        (env, env_cpu), (env_no_end, _) = (env_only_rate(episodes, n, args.steps, e) for e in (True, False))
        runs = {
            "ours PPO (rgbd)": ([], "ppo"),
            "ours NIE (+nie=pretrained)": (["+nie=pretrained", f"nie.checkpoint={tmp / 'nie.pt'}"], "nie"),
            "ours NIE joint (+nie=scratch)": (["+nie=scratch"], "joint"),
        }
        skip = bf16_skip_reason()
        if skip is None:
            runs["ours PPO (rgbd), amp=bf16"] = (["amp=bf16"], "ppo-bf16")
        ours = {
            name: ours_rate(overrides, tmp / "episodes" / "train.jsonl", tmp / sub, n, args.steps)
            for name, (overrides, sub) in runs.items()
        }
        sweep = {  # PPO beside env-only at the other env counts
            c: (
                env_only_rate(episodes, c, args.steps, True),
                ours_rate([], tmp / "episodes" / "train.jsonl", tmp / f"ppo{c}", c, args.steps),
            )
            for c in counts[1:]
        }
        sb3 = sb3_rate(episodes, n, args.steps)
    cores = min(n, os.cpu_count() or 1)
    print(f"{n} envs, {RES} px, {args.steps} steps each, torch threads {torch.get_num_threads()}, {cores} cores used")
    print(f"env-only, uniform over {len(Action)} actions  {env:7.1f} steps/s  (the untrained policies' workload)")
    print(f"env-only, no End (long episodes)   {env_no_end:7.1f} steps/s")
    # CPU time one reset adds, from the two rates: one step in ten ends an episode under uniform
    # actions, and the envs' processes share min(envs, cores) cores
    reset_ms = (1 / env - 1 / env_no_end) * cores * len(Action) * 1e3
    print(f"with End / without End             {env / env_no_end:7.2f}  (a reset: about {reset_ms:.1f} ms of CPU)")
    # scene builds stay fresh (a reused scene changes Bullet's results: bench/reset.py): what they cost
    # at the episode lengths trained policies reach (the records: ~80 steps on ObsNav, 2-46 on ObjPlace)
    step_ms = 1e3 * cores / env_no_end
    for length in (80, 30, 5):
        share = reset_ms / (reset_ms + length * step_ms)
        print(f"resets' share of env time at {length:2d}-step episodes: {100 * share:4.1f} %")
    print(f"sb3-contrib RecurrentPPO           {sb3:7.1f} steps/s")
    if skip:
        print(f"ours PPO (rgbd), amp=bf16          skipped: {skip}")
    for name, (rate, env_s, learner_s, _) in ours.items():
        print(
            f"{name:34s} {rate:7.1f} steps/s  {rate / env:.2f} x env-only  {rate / sb3:.2f} x sb3  "
            f"| per step: envs {env_s * 1e3:.2f} ms, learner {learner_s * 1e3:.2f} ms"
        )
    # The most that overlapping the envs with the learner (double-buffered sampling) could give: every
    # core busy all the time, so steps/s = cores / CPU per step. Both CPU figures include start-up.
    print(f"CPU per env step (all processes; start-up included): env-only {env_cpu * 1e3:.2f} ms")
    for name, (rate, _, _, cpu) in ours.items():
        ceiling = cores / cpu
        print(
            f"  {name:32s} {cpu * 1e3:6.2f} ms: with envs and learner perfectly overlapped on {cores} cores, "
            f"at most {ceiling:6.1f} steps/s = {ceiling / env:.2f} x env-only ({ceiling / rate:.2f} x now)"
        )
    for c, ((env_c, _), (rate, env_s, learner_s, _)) in sweep.items():
        print(
            f"{c:2d} envs: env-only {env_c:7.1f} steps/s, ours PPO {rate:7.1f} steps/s = {rate / env_c:.2f} x env-only"
            f" | per step: envs {env_s * 1e3:.2f} ms, learner {learner_s * 1e3:.2f} ms"
        )
    learner_report(n)


if __name__ == "__main__":
    main()

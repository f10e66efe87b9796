"""``python -m rl.train [+nie=pretrained] [model=...] [task=...]``: PPO on ObsNav / ObjPlace.

Without ``+nie`` it trains the zoo's ``model`` (default the RGB-D PPO
baseline); ``+nie=pretrained`` loads ``train_nie``'s engine (frozen unless
``nie.freeze=false``); ``+nie=scratch`` is the paper's joint training with
alpha * L_NIE. Writes ``out``: ``metrics.csv``, TensorBoard events,
``training_curves.png``, ``checkpoint.pt`` (resumable) and ``policy.pt``.

Beyond one process: ``torchrun --nproc_per_node=K -m rl.train ...`` runs K
decentralised PPO workers, each with its own environments, averaging
gradients (gloo on CPU, nccl on GPUs); all start from rank 0's weights, rank 0
writes the outputs, and the run fails if the ranks' weights differ at the end.
"""

from __future__ import annotations

import csv
import os
import sys
import time
from pathlib import Path

import gymnasium as gym
import hydra
import numpy as np
import torch
import torch.distributed as dist
from omegaconf import DictConfig, OmegaConf
from torch.distributions import Categorical
from tqdm import tqdm

from nie_models import zoo
from nie_models.checkpoint import load_nie
from nie_models.policy import ActorCritic
from rl.env import InteractiveNavEnv
from rl.episodes import load_episodes
from rl.ppo import PPOConfig, Rollout, to_tensors, update
from sim.config import CONF_DIR


def model_name(cfg: dict) -> str:
    """The zoo model a config trains: ``+nie=...`` on the default model means the NIE policy."""
    return "nie" if cfg.get("nie") and cfg["model"] == "rgbd" else cfg["model"]


def run_name(cfg: dict) -> str:
    nie = cfg.get("nie")
    return f"{cfg['task']}-{model_name(cfg)}" + (f"-{nie['name']}" if nie else "")


def make_policy(cfg: dict) -> ActorCritic:
    """The zoo's model, or with +nie the NIE policy with its engine loaded/frozen."""
    nie = cfg.get("nie")
    name = model_name(cfg)
    overrides = {}
    if nie:
        if not zoo.model_config(name, cfg["task"], cfg["resolution"]).nie:
            raise ValueError(f"+nie=... needs a model with a NIE (nie, nie_no_vo, nie_alpha1, ...), not model={name}")
        overrides["nie_alpha"] = float(nie["alpha"])
    engine = encoder = None
    if nie and nie.get("checkpoint"):
        engine, encoder, meta = load_nie(nie["checkpoint"])
        if meta["resolution"] != cfg["resolution"]:
            raise ValueError(
                f"{nie['checkpoint']} was pretrained at {meta['resolution']} px; "
                f"train with resolution={meta['resolution']}"
            )
        overrides["nie_config"] = meta["nie_config"]
        overrides["nie_separate_encoder"] = encoder is not None  # the engine keeps the encoder it was trained with
    policy = zoo.build(name, cfg["task"], cfg["resolution"], **overrides)
    if engine is not None:
        policy.nie.load_state_dict(engine.state_dict())
        if encoder is not None:
            policy.nie_encoder.load_state_dict(encoder.state_dict())
        if nie["freeze"]:
            for module in (policy.nie, policy.nie_encoder):
                if module is not None:
                    module.requires_grad_(False)
    return policy


def make_envs(cfg: dict, episodes, rank: int = 0) -> gym.vector.VectorEnv:
    needs = zoo.needs(model_name(cfg))
    world = {"camera": {"resolution": cfg["resolution"]}}

    def factory(i):
        def make():
            return InteractiveNavEnv(cfg["task"], episodes, world, cfg["max_episode_steps"], **needs)

        return make

    fns = [factory(i) for i in range(cfg["num_envs"])]
    mode = gym.vector.AutoresetMode.SAME_STEP
    if cfg["vector"] == "async" and cfg["num_envs"] > 1:
        return gym.vector.AsyncVectorEnv(fns, autoreset_mode=mode, context="fork")
    return gym.vector.SyncVectorEnv(fns, autoreset_mode=mode)


def _step_info(infos: dict, key: str, n: int):
    """Per-env values of an info key, taking ended envs' values from final_info."""
    final = infos.get("final_info", {})
    out = [None] * n
    for i in range(n):
        if final.get(f"_{key}", np.zeros(n, bool))[i]:
            out[i] = final[key][i] if not isinstance(final[key], dict) else {k: v[i] for k, v in final[key].items()}
        elif infos.get(f"_{key}", np.zeros(n, bool))[i]:
            out[i] = infos[key][i]
    return out


def train(cfg: dict) -> Path:
    distributed = int(os.environ.get("WORLD_SIZE", "1")) > 1
    rank = 0
    if distributed:
        dist.init_process_group("nccl" if cfg["device"].startswith("cuda") else "gloo")
        rank = dist.get_rank()
    out = Path(cfg["out"] or f"runs/rl/{run_name(cfg)}")
    out.mkdir(parents=True, exist_ok=True)
    if cfg.get("torch_threads"):
        torch.set_num_threads(cfg["torch_threads"])
    learner_threads = torch.get_num_threads()
    torch.manual_seed(cfg["seed"] + rank)
    rng = np.random.default_rng([cfg["seed"], rank])
    episodes = load_episodes(cfg["episodes"], cfg["task"])
    policy = make_policy(cfg)
    ppo = PPOConfig(**cfg["ppo"])
    params = [p for p in policy.parameters() if p.requires_grad]
    optimizer = torch.optim.Adam(params, lr=ppo.lr, eps=1e-5, fused=True)  # fused: 5x faster steps on CPU
    steps_per_update = ppo.rollout * cfg["num_envs"] * (dist.get_world_size() if distributed else 1)
    num_updates = max(1, cfg["total_steps"] // steps_per_update)
    start_update, global_step = 0, 0
    ckpt_path = out / "checkpoint.pt"
    if cfg["resume"] and ckpt_path.exists():
        ckpt = torch.load(ckpt_path, weights_only=False)
        policy.load_state_dict(ckpt["policy"])
        optimizer.load_state_dict(ckpt["optimizer"])
        start_update, global_step = ckpt["update"], ckpt["global_step"]
        if rank == 0:  # the other ranks keep their own minibatch order
            rng.bit_generator.state = ckpt["rng"]
        print(f"resumed {out} at update {start_update}/{num_updates}")
    if distributed:  # every rank starts from rank 0's weights; only the seeds of sampling differ
        for tensor in policy.state_dict().values():
            dist.broadcast(tensor, 0)
    envs = make_envs(cfg, episodes, rank)
    obs, _ = envs.reset(seed=cfg["seed"] * 1000 + rank * 100)
    obs = to_tensors(obs)
    n = cfg["num_envs"]
    state = policy.initial_state(n)
    start = torch.ones(n)
    metrics_file = writer = None
    if rank == 0:
        metrics_file, writer = open_metrics(out / "metrics.csv")
    tb = None
    if rank == 0:
        from torch.utils.tensorboard import SummaryWriter

        tb = SummaryWriter(out / "tensorboard")
    bar = tqdm(
        total=num_updates * steps_per_update,
        initial=global_step,
        unit="step",
        desc=run_name(cfg),
        disable=not cfg["progress"] or rank != 0,
    )
    recent: list[dict] = []
    for upd in range(start_update, num_updates):
        lr = ppo.lr * (1.0 - upd / num_updates)
        for g in optimizer.param_groups:
            g["lr"] = lr
        rollout = Rollout(ppo.rollout, n, obs, policy.config.hidden)
        rollout.h0 = state.clone()
        t0 = time.perf_counter()
        env_s = 0.0  # time waiting on the envs; the rest of the update's wall time is the learner's
        ep_rewards = []
        if isinstance(envs, gym.vector.AsyncVectorEnv):
            torch.set_num_threads(1)  # idle OpenMP threads spin and would take the env workers' cores
        for t in range(ppo.rollout):
            with torch.no_grad():
                logits, value, state, aux = policy(obs, state, start[None])
            if policy.nie_frozen:  # keep the frozen engine's features: the update need not recompute them
                obs["nie_summary"] = aux["nie_summary"]
                if "nie_summary" not in rollout.obs:
                    rollout.obs["nie_summary"] = torch.zeros(ppo.rollout, n, aux["nie_summary"].shape[-1])
            action = Categorical(logits=logits).sample()
            logprob = Categorical(logits=logits).log_prob(action)
            t_env = time.perf_counter()
            next_obs, reward, term, trunc, infos = envs.step(action.numpy())
            env_s += time.perf_counter() - t_env
            rollout.add(t, obs, start, action, logprob, value, torch.as_tensor(reward, dtype=torch.float32))
            if policy.nie is not None:
                targets = _step_info(infos, "nie_target", n)
                pushed = _step_info(infos, "nie_pushed_slot", n)
                rollout.add_nie(t, np.stack(targets), np.array(pushed))
            for m in _step_info(infos, "metrics", n):
                if m is not None:
                    recent.append(m)
            ep_rewards.append(reward)
            obs = to_tensors(next_obs)
            start = torch.as_tensor(np.logical_or(term, trunc), dtype=torch.float32)
        with torch.no_grad():
            _, next_value, _, _ = policy(obs, state, start[None])
        rollout.advantages(next_value, start, ppo.gamma, ppo.gae_lambda)
        torch.set_num_threads(learner_threads)
        stats = update(policy, optimizer, rollout, ppo, rng)
        global_step += steps_per_update
        wall = time.perf_counter() - t0
        sps = steps_per_update / wall
        recent = recent[-100:]
        sr = float(np.mean([m["success"] for m in recent])) if recent else float("nan")
        spl = float(np.mean([m["spl"] for m in recent])) if recent else float("nan")
        fdt = float(np.mean([m["fdt"] for m in recent])) if recent else float("nan")
        reward_mean = float(np.sum(ep_rewards) / n)
        if rank == 0:
            writer.writerow(
                [
                    upd + 1,
                    global_step,
                    f"{sps:.1f}",
                    f"{env_s:.3f}",
                    f"{wall - env_s:.3f}",
                    len(recent),
                    sr,
                    spl,
                    fdt,
                    reward_mean,
                    lr,
                    stats["policy"],
                    stats["value"],
                    stats["entropy"],
                    stats.get("nie", ""),
                    stats.get("cpca", ""),
                ]
            )
            metrics_file.flush()
            for k, v in stats.items():
                tb.add_scalar(f"loss/{k}", v, global_step)
            tb.add_scalar("train/success", sr, global_step)
            tb.add_scalar("train/spl", spl, global_step)
            tb.add_scalar("train/steps_per_s", sps, global_step)
            bar.update(steps_per_update)
            bar.set_postfix(sps=f"{sps:.0f}", SR=f"{sr:.2f}", eps=len(recent))
            if (upd + 1) % cfg["checkpoint_every"] == 0 or upd + 1 == num_updates:
                save_checkpoint(ckpt_path, policy, optimizer, upd + 1, global_step, rng, cfg)
    bar.close()
    envs.close()
    if distributed:
        check_ranks_agree(policy)
    if rank == 0:
        metrics_file.close()
        torch.save(
            {"config": cfg, "policy_config": policy.config.__dict__, "policy": policy.state_dict()}, out / "policy.pt"
        )
        from rl.report import plot_training

        plot_training(out / "metrics.csv", out / "training_curves.png", run_name(cfg))
        tb.close()
    if distributed:
        dist.destroy_process_group()
    return out


METRICS_COLUMNS = [
    "update",
    "global_step",
    "steps_per_s",
    "env_s",
    "learner_s",
    "episodes",
    "success",
    "spl",
    "fdt",
    "reward",
    "lr",
    "policy_loss",
    "value_loss",
    "entropy",
    "nie_loss",
    "cpca_loss",
]


def open_metrics(path: Path):
    """metrics.csv for appending (a resumed run goes on in the same file).

    A file with other columns (from an older rl.train) is kept under another
    name rather than appended to with misaligned rows.
    """
    if path.exists() and path.stat().st_size:
        with open(path) as f:
            header = f.readline().strip().split(",")
        if header != METRICS_COLUMNS:
            kept = path.with_name("metrics.old-columns.csv")
            path.rename(kept)
            print(f"{path} had other columns; kept it as {kept} and started a new one")
    f = open(path, "a", newline="")
    writer = csv.writer(f)
    if f.tell() == 0:
        writer.writerow(METRICS_COLUMNS)
    return f, writer


def check_ranks_agree(policy: ActorCritic) -> None:
    """Decentralised PPO keeps one model: every rank must end with rank 0's weights."""
    mine = torch.cat([p.detach().flatten() for p in policy.parameters()])
    ref = mine.clone()
    dist.broadcast(ref, 0)
    if not torch.equal(mine, ref):
        raise RuntimeError(
            f"rank {dist.get_rank()}'s weights differ from rank 0's (max {float((mine - ref).abs().max()):.3g})"
        )


def save_checkpoint(path: Path, policy, optimizer, update_index, global_step, rng, cfg) -> None:
    from data.atomic import atomic_path

    with atomic_path(path) as tmp:  # a kill mid-save never leaves a broken checkpoint
        torch.save(
            {
                "policy": policy.state_dict(),
                "optimizer": optimizer.state_dict(),
                "update": update_index,
                "global_step": global_step,
                "rng": rng.bit_generator.state,
                "config": cfg,
            },
            tmp,
        )


@hydra.main(config_path=str(CONF_DIR), config_name="rl_train", version_base="1.3")
def main(cfg: DictConfig) -> None:
    config = OmegaConf.to_container(cfg, resolve=True)
    try:
        out = train(config)
    except (FileNotFoundError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

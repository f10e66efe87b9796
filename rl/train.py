"""``python -m rl.train [+nie=pretrained] [model=...] [task=...]``: PPO on ObsNav / ObjPlace.

Without ``+nie`` it trains the zoo's ``model`` (default the RGB-D PPO
baseline); ``+nie=pretrained`` loads ``train_nie``'s engine (frozen unless
``nie.freeze=false``); ``+nie=scratch`` is the paper's joint training with
alpha * L_NIE. Writes ``out``: ``metrics.csv``, TensorBoard events,
``training_curves.png``, ``checkpoint.pt`` (resumable) and ``policy.pt``.

Rerunning with the same ``out`` resumes from ``checkpoint.pt`` (saved every
``checkpoint_every`` updates, every ``checkpoint_every_s`` seconds, after the
first update and at the end); ``metrics.csv`` and the TensorBoard events then
hold each update once (what a stopped run wrote after its checkpoint is
dropped). Without a checkpoint to resume from, an existing ``metrics.csv`` is
kept under another name and a new one begins. Settings that cannot work
(an unknown task, model or vector mode, ``out`` holding another model's run,
a ``total_steps`` below what the checkpoint reached) are refused in one line
with exit code 2 before anything is written.

Beyond one process: ``torchrun --nproc_per_node=K -m rl.train ...`` runs K
decentralised PPO workers, each with its own environments, averaging
gradients (gloo on CPU, nccl on GPUs); all start from rank 0's weights, rank 0
writes the outputs, and the run fails if the ranks' weights differ at the end.
"""

from __future__ import annotations

import csv
import io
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

from cli import CONF_DIR
from nie_models import zoo
from nie_models.checkpoint import load_nie
from nie_models.policy import ActorCritic
from rl.env import InteractiveNavEnv
from rl.episodes import load_episodes
from rl.ppo import PPOConfig, Rollout, to_tensors, update
from rl.tasks import TASKS

VECTORS = ("sync", "async")
CHECKPOINT_EVERY_S = 60.0  # for configs made without conf/rl_train.yaml (bench/rl.py)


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


def check_config(cfg: dict) -> None:
    """Refuse, in one line naming the valid choices, settings that would fail later or silently do otherwise."""
    choices = {"task": TASKS, "vector": VECTORS, "model": tuple(zoo.MODELS)}
    for key, valid in choices.items():
        if cfg[key] not in valid:
            raise ValueError(f"{key}={cfg[key]!r}; valid: {', '.join(valid)}")
    for key in ("num_envs", "total_steps", "max_episode_steps", "checkpoint_every", "resolution"):
        if isinstance(cfg[key], bool) or not isinstance(cfg[key], int) or cfg[key] < 1:
            raise ValueError(f"{key}={cfg[key]!r}; must be an integer >= 1")
    every_s = cfg.get("checkpoint_every_s", CHECKPOINT_EVERY_S)
    if isinstance(every_s, bool) or not isinstance(every_s, (int, float)) or not every_s > 0:
        raise ValueError(f"checkpoint_every_s={every_s!r}; must be a number of seconds > 0")


def describe(cfg: dict) -> str:
    """What a run is, in the words of its config: what a checkpoint must match to be resumed."""
    nie = f" +nie={cfg['nie']['name']}" if cfg.get("nie") else ""
    return f"model={model_name(cfg)}{nie} task={cfg['task']} resolution={cfg['resolution']}"


def read_checkpoint(out: Path, cfg: dict, num_updates: int) -> dict | None:
    """The checkpoint to resume from, or None for a fresh start; refuses one of another run."""
    path = out / "checkpoint.pt"
    if not cfg["resume"] or not path.exists():
        return None
    ckpt = torch.load(path, weights_only=False)
    if describe(ckpt["config"]) != describe(cfg):
        raise ValueError(
            f"out={out} holds a run of {describe(ckpt['config'])}, not {describe(cfg)}: "
            "use another out= or delete that folder"
        )
    if ckpt["update"] > num_updates:
        # Refused rather than reported finished: that policy trained longer than asked, with a
        # learning rate decaying over its own total_steps, so it is not the run this command describes.
        raise ValueError(
            f"out={out} already holds {ckpt['update']} updates ({ckpt['global_step']} steps), beyond "
            f"total_steps={cfg['total_steps']}: ask for total_steps>={ckpt['global_step']} to go on, "
            "or use another out="
        )
    return ckpt


def load_state(path: Path, module, state: dict, cfg: dict) -> None:
    """load_state_dict, with torch's many-line mismatch report cut to one line."""
    try:
        module.load_state_dict(state)
    except (RuntimeError, ValueError) as err:
        first = str(err).strip().splitlines()[0]
        raise ValueError(f"{path} does not fit {describe(cfg)} ({first}): use another out= or delete it") from err


def train(cfg: dict) -> Path:
    check_config(cfg)
    distributed = int(os.environ.get("WORLD_SIZE", "1")) > 1
    rank = 0
    if distributed:
        dist.init_process_group("nccl" if cfg["device"].startswith("cuda") else "gloo")
        rank = dist.get_rank()
    out = Path(cfg["out"] or f"runs/rl/{run_name(cfg)}")
    if cfg.get("torch_threads"):
        torch.set_num_threads(cfg["torch_threads"])
    learner_threads = torch.get_num_threads()
    torch.manual_seed(cfg["seed"] + rank)
    rng = np.random.default_rng([cfg["seed"], rank])
    ppo = PPOConfig(**cfg["ppo"])
    steps_per_update = ppo.rollout * cfg["num_envs"] * (dist.get_world_size() if distributed else 1)
    num_updates = max(1, cfg["total_steps"] // steps_per_update)
    ckpt_path = out / "checkpoint.pt"
    ckpt = read_checkpoint(out, cfg, num_updates)
    episodes = load_episodes(cfg["episodes"], cfg["task"])
    policy = make_policy(cfg)
    params = [p for p in policy.parameters() if p.requires_grad]
    optimizer = torch.optim.Adam(params, lr=ppo.lr, eps=1e-5, fused=True)  # fused: 5x faster steps on CPU
    start_update, global_step = 0, 0
    if ckpt is not None:
        load_state(ckpt_path, policy, ckpt["policy"], cfg)
        load_state(ckpt_path, optimizer, ckpt["optimizer"], cfg)
        start_update, global_step = ckpt["update"], ckpt["global_step"]
        if rank == 0:  # the other ranks keep their own minibatch order
            rng.bit_generator.state = ckpt["rng"]
        done = " (all of them: nothing left to train)" if start_update == num_updates else ""
        print(f"resumed {out} at update {start_update}/{num_updates}{done}")
    # everything above only reads: a refused setting leaves out as it was
    out.mkdir(parents=True, exist_ok=True)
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
        metrics_file, writer = open_metrics(out / "metrics.csv", start_update if ckpt else None)
    tb = None
    if rank == 0:
        from torch.utils.tensorboard import SummaryWriter

        # readers hide earlier events from this step on: those a stopped run logged after its checkpoint
        tb = SummaryWriter(out / "tensorboard", purge_step=global_step + 1 if ckpt else 0)
    last_save = time.monotonic()
    bar = tqdm(
        total=num_updates * steps_per_update,
        initial=global_step,
        unit="step",
        desc=run_name(cfg),
        disable=not cfg["progress"] or rank != 0,
    )
    recent: list[dict] = []
    try:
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
                due = (upd + 1) % cfg["checkpoint_every"] == 0 or upd + 1 == num_updates
                # also after this process's first update and every checkpoint_every_s: short and slow runs resume too
                late = time.monotonic() - last_save >= cfg.get("checkpoint_every_s", CHECKPOINT_EVERY_S)
                if due or late or upd == start_update:
                    save_checkpoint(ckpt_path, policy, optimizer, upd + 1, global_step, rng, cfg)
                    last_save = time.monotonic()
    finally:  # also when stopped (Ctrl-C, an error): the rows and events logged so far reach the disk
        bar.close()
        envs.close()
        if rank == 0:
            metrics_file.close()
            tb.close()
    if distributed:
        check_ranks_agree(policy)
    if rank == 0:
        torch.save(
            {"config": cfg, "policy_config": policy.config.__dict__, "policy": policy.state_dict()}, out / "policy.pt"
        )
        from rl.report import plot_training

        plot_training(out / "metrics.csv", out / "training_curves.png", run_name(cfg))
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


def open_metrics(path: Path, resumed_at: int | None = None):
    """metrics.csv for appending, so that it holds each update once.

    ``resumed_at``: the checkpoint's update when resuming. Rows past it (what
    a stopped run wrote after its last checkpoint, to be trained again) are
    dropped, keeping the last row of any update written twice. ``None``: a
    fresh start; rows already there are kept under another name. A file with
    other columns (from an older rl.train) is kept aside as well.
    """
    if path.exists() and path.stat().st_size:
        with open(path, newline="") as f:
            header, *rows = list(csv.reader(f))
        if header != METRICS_COLUMNS:
            kept = keep_aside(path, "old-columns")
            print(f"{path} had other columns; kept it as {kept} and started a new one")
        elif resumed_at is None and rows:
            kept = keep_aside(path, "before-restart")
            print(f"{path}: no checkpoint to resume from (or resume=false); kept its {len(rows)} rows as {kept}")
        elif resumed_at is not None:
            drop_rows_after(path, rows, resumed_at)
    f = open(path, "a", newline="")
    writer = csv.writer(f)
    if f.tell() == 0:
        writer.writerow(METRICS_COLUMNS)
    return f, writer


def keep_aside(path: Path, why: str) -> Path:
    """Rename ``metrics.csv`` to ``metrics.<why>.csv`` (or ``...-2.csv``, ...: an older one stays)."""
    kept, k = path.with_name(f"{path.stem}.{why}{path.suffix}"), 1
    while kept.exists():
        k += 1
        kept = path.with_name(f"{path.stem}.{why}-{k}{path.suffix}")
    path.rename(kept)
    return kept


def drop_rows_after(path: Path, rows: list[list[str]], update_index: int) -> None:
    """Rewrite metrics.csv (atomically) with one row per update up to ``update_index``."""
    from data.atomic import write_text_atomic

    whole = [r for r in rows if len(r) == len(METRICS_COLUMNS) and r[0].isdigit()]  # not a row cut by a kill
    last = {int(r[0]): r for r in whole}  # a row written again after a resume replaces the first one
    keep = [last[u] for u in sorted(last) if u <= update_index]
    if keep == rows:
        return
    text = io.StringIO()
    csv.writer(text).writerows([METRICS_COLUMNS, *keep])
    write_text_atomic(path, text.getvalue())
    print(f"{path}: kept one row per update up to the checkpoint's {update_index}, dropped {len(rows) - len(keep)}")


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
    cli(OmegaConf.to_container(cfg, resolve=True))


def cli(config: dict) -> None:
    """Train; a setting that cannot work exits with code 2 and one line on stderr."""
    try:
        out = train(config)
    except (FileNotFoundError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

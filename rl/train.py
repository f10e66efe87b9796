"""``python -m rl.train [+nie=pretrained] [model=...] [task=...]``: PPO on ObsNav / ObjPlace.

Without ``+nie`` it trains the zoo's ``model`` (default the RGB-D PPO
baseline); ``+nie=pretrained`` loads ``train_nie``'s engine into the NIE model
(frozen unless ``nie.freeze=false``); ``+nie=scratch`` is the paper's joint
training with alpha * L_NIE (alpha: the model's). Writes ``out``:
``metrics.csv``, TensorBoard events, ``training_curves.png``,
``checkpoint.pt`` (resumable) and ``policy.pt`` (one format, rl.checkpoint).

``train`` reads top to bottom, as CleanRL's ``ppo_atari_lstm.py``: the setup,
then for each update: anneal the learning rate, collect a rollout, GAE, the
PPO update, log, checkpoint. ``device=cuda`` puts the policy, the rollout
buffers, the NIE and the keypoint computation on the GPU; ``amp=bf16`` runs
the learner's forward passes under bfloat16 autocast.

Rerunning with the same ``out`` resumes from ``checkpoint.pt`` (saved every
``checkpoint_every`` updates, every ``checkpoint_every_s`` seconds, after the
first update and at the end); ``metrics.csv`` and the TensorBoard events then
hold each update once. Settings that cannot work (an unknown vector mode or
device, ``out`` holding another model's run, a ``total_steps`` below what the
checkpoint reached) are refused in one line with exit code 2 before anything
is written.

Beyond one process: ``torchrun --nproc_per_node=K -m rl.train ...`` runs K
decentralised PPO workers, each with its own environments, averaging
gradients (gloo on CPU, nccl on GPUs, one per rank with ``device=cuda``); all
start from rank 0's weights, rank 0 writes the outputs, and the run fails if
the ranks' weights differ at the end.
"""

from __future__ import annotations

import contextlib
import operator
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
import torch.distributed as dist

from cli import UsageError, code_version, fail, hydra_command
from cli.platform_info import platform_info, same_platform
from data.atomic import own_folder
from nie_models import zoo
from nie_models.policy import ActorCritic
from rl import checkpoint, resume_point, stop
from rl.config import TrainConfig, as_train_config, check_train_config
from rl.env import InteractiveNavEnv
from rl.episode_file import load_episodes, split_of
from rl.ppo import PPOConfig, advantages, update
from rl.rollout import collect_rollout, reset
from rl.run_log import RunLog

LONG_RUN_STEPS = 20_000_000  # beyond a day of this machine: the run says how long it would take
PPO_STEPS_PER_S = 200  # measured: obsnav_ladder's PPO, 8 envs in one process, one thread


@dataclass
class Run:
    """A training run's state between updates."""

    cfg: TrainConfig
    out: Path
    device: torch.device
    rank: int
    world_size: int
    ppo: PPOConfig
    num_updates: int
    steps_per_update: int
    policy: ActorCritic
    optimizer: torch.optim.Optimizer
    rng: np.random.Generator  # minibatch order
    episodes: list
    start_update: int = 0
    global_step: int = 0
    resumed: bool = False
    resume_point: dict | None = None  # rl.resume_point.capture's, from the checkpoint resumed
    # Wall clock of the training, summed over the invocations that made it, each counted to its last
    # checkpoint (work redone after a kill counts once): the run's time as if it had not been stopped.
    # None where a run resumed a checkpoint from before this was kept.
    seconds_before: float | None = 0.0  # the earlier invocations'
    invocations: int = 1
    clock_started: float = 0.0  # time.monotonic() when this invocation's training began
    # the platforms it trained on, each once (cli.platform_info; None: one a checkpoint did not record):
    # one, unless it was resumed elsewhere, and then no rerun gives it back bit for bit
    platforms: list = field(default_factory=list)
    # the code it trained at, each once (cli.code_version; None: a checkpoint from before this was kept):
    # a suite record's own code_version is the code that wrote the record, which may be later
    code_versions: list = field(default_factory=list)

    def train_seconds(self) -> float | None:
        if self.seconds_before is None:
            return None
        return round(self.seconds_before + time.monotonic() - self.clock_started, 1)

    def wall(self) -> dict:
        """What policy.pt, checkpoints and rung files say of the time the run took to reach them."""
        return {
            "train_s": self.train_seconds(),
            "invocations": self.invocations,
            "platforms": self.platforms,
            "code_versions": self.code_versions,
        }


def train(cfg: TrainConfig | dict) -> Path:
    """Train the run ``cfg`` describes (a TrainConfig, or its dict: a test's, a checkpoint's) into its ``out``."""
    cfg = as_train_config(cfg)
    run = setup(cfg, announce=False)  # everything in it only reads: a refused setting leaves out as it was
    if run.rank != 0:  # rank 0 owns the folder and says what it resumed
        return _train(run)
    with own_folder(run.out):  # one run per folder; a second gets "out=... is in use by pid N"
        # set up again under the lock: the checkpoint may have moved on since (setup is seeded and cheap)
        return _train(setup(cfg))


def _train(run: Run) -> Path:
    cfg = run.cfg
    run.out.mkdir(parents=True, exist_ok=True)
    run.clock_started = time.monotonic()
    if run.world_size > 1:  # every rank starts from rank 0's weights; only the seeds of sampling differ
        for tensor in run.policy.state_dict().values():
            dist.broadcast(tensor, 0)
    with stop.blocked():  # env processes never take the stop signal (rl.stop)
        envs = make_envs(cfg, run.episodes, run.policy, run.device)
    stopping = stop.listen() if run.world_size == 1 else stop.Request()  # SIGUSR2: checkpoint, then exit
    carry = reset(envs, cfg.seed * 1000 + run.rank * 100, run.policy, run.device)
    log = open_log(run)
    if run.resume_point is not None:  # the envs, the carry and every generator as the checkpoint left them
        carry = resume_point.restore(run.resume_point, envs, log, run.device)
    last_save = time.monotonic()
    stopped = False
    try:
        for upd in range(run.start_update, run.num_updates):
            lr = anneal_lr(run.optimizer, run.ppo, run.global_step, run.num_updates * run.steps_per_update)
            thaw_engine(run)
            t0 = time.perf_counter()
            with env_threads(envs):
                rollout, carry, ended, env_s = collect_rollout(
                    run.policy, envs, carry, run.ppo.rollout, end_targets=bool(run.ppo.end_imitation)
                )
            advantages(rollout, run.ppo)
            diagnose = bool(cfg.diagnostics_every) and upd % cfg.diagnostics_every == 0
            stats = update(run.policy, run.optimizer, rollout, run.ppo, run.rng, cfg.amp, diagnose)
            stats |= rollout_diagnostics(rollout)
            run.global_step += run.steps_per_update
            save_rungs(run, run.global_step - run.steps_per_update)
            if log is not None:
                reward = float(rollout.rewards.sum()) / rollout.N
                timing = (time.perf_counter() - t0, env_s)
                log.record(
                    upd + 1, run.global_step, run.steps_per_update, timing, ended, stats | {"lr": lr, "reward": reward}
                )
                if checkpoint_due(run, upd, time.monotonic() - last_save) or stopping.asked:
                    save_checkpoint(run, upd + 1, resume_point.capture(envs, carry, log))
                    last_save = time.monotonic()
            if stopping.asked and upd + 1 < run.num_updates:
                raise stop.Stopped(upd + 1, run.num_updates)
    except BaseException:
        stopped = True
        raise
    finally:  # also when stopped (Ctrl-C, an error): the rows and events logged so far reach the disk
        stopping.close()
        try:
            envs.close()
        except (BrokenPipeError, EOFError, ConnectionError):
            if not stopped:  # (stopped by Ctrl-C, its env processes got it too and are gone already)
                raise
        finally:
            if log is not None:
                log.close()
    finish(run)
    return run.out


def setup(cfg: TrainConfig | dict, announce: bool = True) -> Run:
    """Check the settings, seed, build the policy and optimizer, and restore a checkpoint; writes nothing.
    ``announce``: say what it found (a resume, a long budget, the weights it starts from)."""
    cfg = as_train_config(cfg)
    device = check_train_config(cfg)
    rank, world_size, device = init_distributed(device)
    if cfg.torch_threads:
        torch.set_num_threads(cfg.torch_threads)
    torch.manual_seed(cfg.seed + rank)
    rng = np.random.default_rng([cfg.seed, rank])
    ppo = cfg.ppo
    steps_per_update = ppo.rollout * cfg.num_envs * world_size
    num_updates = max(1, cfg.total_steps // steps_per_update)
    out = Path(cfg.out or f"runs/rl/{run_name(cfg)}")
    if cfg.total_steps > LONG_RUN_STEPS and rank == 0 and announce:  # say what it means before it starts
        days = cfg.total_steps / PPO_STEPS_PER_S / 86400
        print(
            f"total_steps={cfg.total_steps}: about {days:.0f} days at {PPO_STEPS_PER_S} steps/s (PPO on one core "
            "here; NIE models half that); stop it with Ctrl-C, a rerun resumes it"
        )
    ckpt = read_checkpoint(out, cfg, num_updates)
    episodes = load_episodes(cfg.episodes, cfg.task.name)
    if split_of(cfg.episodes, episodes) == "test":  # the episodes results are tested on: not to be learnt
        if not cfg.train_on_test:
            raise UsageError(
                f"episodes={cfg.episodes} holds test episodes: training on them would make every test of this "
                "run a test on its training data; give a train split's file, or train_on_test=true if meant"
            )
        if announce and rank == 0:
            print(f"training on the test episodes of {cfg.episodes} (train_on_test=true)")
    policy = make_policy(cfg).to(device)
    # a frozen engine that thaws later (nie.unfreeze_at) is in the optimizer from the start: Adam skips
    # parameters without a gradient, and a resumed run's optimizer state then fits whatever the step
    thaws = bool(cfg.nie and cfg.nie.unfreeze_at)
    params = [p for p in policy.parameters() if p.requires_grad or thaws]
    optimizer = torch.optim.Adam(params, lr=ppo.lr, eps=ppo.adam_eps, fused=True)  # fused: 5x faster steps on CPU
    run = Run(cfg, out, device, rank, world_size, ppo, num_updates, steps_per_update, policy, optimizer, rng, episodes)
    run.platforms, run.code_versions = [platform_info()], [code_version()]
    if ckpt is not None:
        restore(run, ckpt, announce)
    elif cfg.init_from:
        start_from(policy, Path(cfg.init_from), cfg, announce)
    return run


def start_from(policy: ActorCritic, path: Path, cfg: TrainConfig, announce: bool = True) -> None:
    """A curriculum's next stage: the weights of another run's policy (the same model, any task's
    episodes); the optimizer starts afresh."""
    blob = checkpoint.load(path)
    if blob["policy_config"] != policy.config.to_dict():
        held = blob["policy_config"]
        differ = [
            f"{k}={held.get(k)!r} there, {v!r} here" for k, v in policy.config.to_dict().items() if held.get(k) != v
        ]
        raise UsageError(f"init_from={path} holds another model ({'; '.join(differ[:3])}): train this one from scratch")
    load_state(path, policy, blob["policy"], cfg)
    if announce:
        print(f"started from the weights of {path}")


def init_distributed(device: torch.device) -> tuple[int, int, torch.device]:
    """(rank, world size, this rank's device) under torchrun; (0, 1, device) otherwise."""
    world_size = int(os.environ.get("WORLD_SIZE", "1"))
    if world_size == 1:
        return 0, 1, device
    if device.type == "cuda":  # one GPU per rank: device=cuda means this node's LOCAL_RANK-th
        device = torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")) if device.index is None else device.index)
        torch.cuda.set_device(device)
    if not dist.is_initialized():  # setup runs twice on rank 0 (again under the folder's lock)
        dist.init_process_group("nccl" if device.type == "cuda" else "gloo")
    return dist.get_rank(), world_size, device


def run_name(cfg: TrainConfig) -> str:
    return f"{cfg.task.name}-{cfg.model.name}" + (f"-{cfg.nie.name}" if cfg.nie else "")


def make_policy(cfg: TrainConfig) -> ActorCritic:
    nie = asdict(cfg.nie) if cfg.nie else None
    return zoo.make_policy(asdict(cfg.model), cfg.task.name, cfg.resolution, nie)


def make_envs(cfg: TrainConfig, episodes, policy: ActorCritic, device: torch.device) -> gym.vector.VectorEnv:
    needs = zoo.needs(policy.config) | {"end_succeeds": bool(cfg.ppo.end_imitation)}  # the End term's target
    rewards = asdict(cfg.task.rewards)

    def make():
        return InteractiveNavEnv(cfg.task.name, episodes, cfg.world, cfg.max_episode_steps, rewards=rewards, **needs)

    fns = [make] * cfg.num_envs
    mode = gym.vector.AutoresetMode.SAME_STEP
    if cfg.vector == "async" and cfg.num_envs > 1:
        # env processes never touch CUDA; with it initialised here they start from a clean forkserver
        context = "fork" if device.type == "cpu" else "forkserver"
        return gym.vector.AsyncVectorEnv(fns, autoreset_mode=mode, context=context)
    return gym.vector.SyncVectorEnv(fns, autoreset_mode=mode)


def open_log(run: Run) -> RunLog | None:
    if run.rank != 0:
        return None
    total = run.num_updates * run.steps_per_update
    resumed_at = run.start_update if run.resumed else None
    return RunLog(run.out, resumed_at, run.global_step, total, run_name(run.cfg), run.cfg.progress)


def anneal_lr(optimizer: torch.optim.Optimizer, ppo: PPOConfig, steps_done: int, run_steps: int) -> float:
    """The learning rate decays linearly to 0 over ``ppo.lr_horizon`` env steps (over the run's own
    length where that is null): with a fixed horizon a long run's first updates are a short run's."""
    horizon = ppo.lr_horizon or run_steps
    lr = ppo.lr * max(0.0, 1.0 - steps_done / horizon)
    for group in optimizer.param_groups:
        group["lr"] = lr
    return lr


@contextlib.contextmanager
def env_threads(envs: gym.vector.VectorEnv):
    """One torch thread while env processes step: idle OpenMP threads spin and would take their cores."""
    threads = torch.get_num_threads()
    if isinstance(envs, gym.vector.AsyncVectorEnv):
        torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


def checkpoint_due(run: Run, upd: int, since_save_s: float) -> bool:
    """Every checkpoint_every updates and at the end; also after this process's first update and every
    checkpoint_every_s, so that short and slow runs resume too."""
    every = (upd + 1) % run.cfg.checkpoint_every == 0 or upd + 1 == run.num_updates
    return every or since_save_s >= run.cfg.checkpoint_every_s or upd == run.start_update


def describe(cfg: dict) -> str:
    """What a run is, in the words of its config (as a checkpoint holds it): what a checkpoint must match
    to be resumed."""
    nie = f" +nie={cfg['nie']['name']}" if cfg.get("nie") else ""
    return f"model={cfg['model']['name']}{nie} task={cfg['task']['name']} resolution={cfg['resolution']}"


# settings a resumed run may change: they change how it runs, not what it computes (total_steps may
# grow: with a fixed lr horizon the longer run's first updates are this one's)
FREE_ON_RESUME = ("out", "resume", "progress", "checkpoint_every", "checkpoint_every_s", "torch_threads", "vector")
FREE_ON_RESUME += ("total_steps", "eval_at", "diagnostics_every")


def changed_settings(held: dict, wanted: dict, prefix: str = "") -> list[str]:
    """The settings (dotted) whose values differ between two resolved configs, free ones left out."""
    out = []
    for key in sorted(set(held) | set(wanted)):
        if (not prefix and key in FREE_ON_RESUME) or key not in held:  # (a setting newer than the checkpoint)
            continue
        a, b = held.get(key), wanted.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            out += changed_settings(a, b, f"{prefix}{key}.")
        elif a != b:
            out.append(f"{prefix}{key}={a!r} there, {b!r} here")
    return out


def read_checkpoint(out: Path, cfg: TrainConfig, num_updates: int) -> dict | None:
    """The checkpoint to resume from, or None for a fresh start; refuses one of another run."""
    path = out / "checkpoint.pt"
    if not cfg.resume or not path.exists():
        return None
    ckpt, wanted = checkpoint.load(path), asdict(cfg)
    if describe(ckpt["config"]) != describe(wanted):
        raise UsageError(
            f"out={out} holds a run of {describe(ckpt['config'])}, not {describe(wanted)}: "
            "use another out= or delete that folder"
        )
    if differ := changed_settings(ckpt["config"], wanted):
        raise UsageError(
            f"out={out} holds a run made with other settings ({'; '.join(differ[:4])}"
            + (f"; and {len(differ) - 4} more" if len(differ) > 4 else "")
            + "): resuming it would not be this run; use another out=, or the settings it was made with"
        )
    reached = ckpt["training"]
    if reached["update"] > num_updates:
        # Refused rather than reported finished: that policy trained longer than asked, with a
        # learning rate decaying over its own total_steps, so it is not the run this command describes.
        raise UsageError(
            f"out={out} already holds {reached['update']} updates ({reached['global_step']} steps), beyond "
            f"total_steps={cfg.total_steps}: ask for total_steps>={reached['global_step']} to go on, "
            "or use another out="
        )
    return ckpt


def _listed_once(before: list, now, trains: bool, same) -> list:
    """What a resumed run lists of where (or at which code) it trained: ``now`` added to ``before``
    when this invocation trains and ``now`` is not there yet (a finished run's rerun adds nothing)."""
    return before if not trains or any(same(b, now) for b in before) else [*before, now]


def restore(run: Run, ckpt: dict, announce: bool = True) -> None:
    path, training = run.out / "checkpoint.pt", ckpt["training"]
    load_state(path, run.policy, ckpt["policy"], run.cfg)
    load_state(path, run.optimizer, training["optimizer"], run.cfg)
    run.start_update, run.global_step, run.resumed = training["update"], training["global_step"], True
    wall = ckpt.get("wall", {})  # none in checkpoints from before runs kept their time: unknown
    trains = run.start_update < run.num_updates  # a rerun of a finished run trains nothing more here
    run.seconds_before, run.invocations = wall.get("train_s"), wall.get("invocations", 1) + trains
    before, now = wall.get("platforms", [None]), run.platforms[0]
    if announce and trains and before[-1] is not None and not same_platform(before[-1], now):
        print(
            f"{path} was trained on {before[-1]['cpu']} (torch kernels {before[-1]['torch_cpu_capability']}, torch "
            f"{before[-1]['torch']}); this is {now['cpu']} ({now['torch_cpu_capability']}, torch {now['torch']}): "
            "the run goes on, but not bit for bit as it would have gone there; its files list both platforms"
        )
    run.platforms = _listed_once(before, now, trains, same_platform)
    codes, code = wall.get("code_versions", [None]), run.code_versions[0]
    if announce and trains and codes[-1] is not None and codes[-1] != code:
        print(f"{path} was trained at {codes[-1]}; this is {code}: the run goes on, and its files list both")
    run.code_versions = _listed_once(codes, code, trains, operator.eq)
    if run.rank == 0:  # the other ranks keep their own minibatch order, and start their envs afresh
        run.rng.bit_generator.state = training["rng"]
        run.resume_point = training.get("resume_point")
    done = " (all of them: nothing left to train)" if run.start_update == run.num_updates else ""
    if announce:
        print(f"resumed {run.out} at update {run.start_update}/{run.num_updates}{done}")


def load_state(path: Path, module, state: dict, cfg: TrainConfig) -> None:
    """load_state_dict, with torch's many-line mismatch report cut to one line."""
    try:
        module.load_state_dict(state)
    except (RuntimeError, ValueError) as err:
        first = str(err).strip().splitlines()[0]
        raise UsageError(
            f"{path} does not fit {describe(asdict(cfg))} ({first}): use another out= or delete it"
        ) from err


def thaw_engine(run: Run) -> None:
    """From ``nie.unfreeze_at`` env steps on, a frozen engine (and its own encoder) trains jointly."""
    at = run.cfg.nie.unfreeze_at if run.cfg.nie else None
    if at is not None and run.global_step >= at and run.policy.nie_frozen:
        for module in (run.policy.nie, run.policy.nie_encoder):
            if module is not None:
                module.requires_grad_(True)
        print(f"engine thawed at {run.global_step} env steps (nie.unfreeze_at={at}): trained jointly from now on")


def rollout_diagnostics(rollout) -> dict:
    """The value function's explained variance of the returns, and the share of transitions whose
    observation holds an observed object (models with keypoints)."""
    var = float(rollout.returns.var())
    out = {
        "explained_variance": 1.0 - float((rollout.returns - rollout.values).var()) / var if var > 0 else float("nan")
    }
    if "keypoint_mask" in rollout.obs:
        out["object_share"] = float(rollout.obs["keypoint_mask"].bool().any(-1).float().mean())
    return out


def rung_file(out: Path, rung: int) -> Path:
    return out / "rungs" / f"step{rung}.pt"


def save_rungs(run: Run, steps_before: int) -> None:
    """Keep the policy for each ``eval_at`` rung this update reached (rank 0), with the step it was at."""
    for rung in run.cfg.eval_at:
        if run.rank == 0 and steps_before < rung <= run.global_step:
            reached = {"update": run.global_step // run.steps_per_update, "global_step": run.global_step}
            training = {"global_step": run.global_step}
            checkpoint.save(rung_file(run.out, rung), run.policy, run.cfg, training, run.wall(), reached)


def save_checkpoint(run: Run, update_index: int, point: dict) -> None:
    training = {
        "optimizer": run.optimizer.state_dict(),
        "update": update_index,
        "global_step": run.global_step,
        "rng": run.rng.bit_generator.state,
        "resume_point": point,
    }
    reached = {"update": update_index, "global_step": run.global_step}
    checkpoint.save(run.out / "checkpoint.pt", run.policy, run.cfg, training, run.wall(), reached)


def finish(run: Run) -> None:
    """The final policy and the curves (rank 0); every rank checks it holds rank 0's weights."""
    if run.world_size > 1:
        check_ranks_agree(run.policy)
    if run.rank == 0:
        from rl.plots import plot_diagnostics, plot_training

        reached = {"update": run.num_updates, "global_step": run.global_step}  # what rl.eval's results cite
        checkpoint.save(run.out / "policy.pt", run.policy, run.cfg, wall=run.wall(), reached=reached)
        plot_training(run.out / "metrics.csv", run.out / "training_curves.png", run_name(run.cfg))
        plot_diagnostics(run.out / "metrics.csv", run.out / "diagnostics.png", run_name(run.cfg))
    if run.world_size > 1:
        dist.destroy_process_group()


def check_ranks_agree(policy: ActorCritic) -> None:
    """Decentralised PPO keeps one model: every rank must end with rank 0's weights."""
    mine = torch.cat([p.detach().flatten() for p in policy.parameters()])
    ref = mine.clone()
    dist.broadcast(ref, 0)
    if not torch.equal(mine, ref):
        raise RuntimeError(
            f"rank {dist.get_rank()}'s weights differ from rank 0's (max {float((mine - ref).abs().max()):.3g})"
        )


def _train_job(cfg: TrainConfig) -> None:
    try:
        print(f"wrote {train(cfg)}")
    except stop.Stopped as stopped:  # (SIGUSR2: a job's time limit, rl.suite stopping its cells)
        print(stopped, flush=True)
        raise SystemExit(stop.STOPPED_EXIT) from None


def _check_argv(argv: list[str]) -> list[str]:
    """``nie.*`` settings exist only once ``+nie=...`` has added the group (Hydra would fail in a traceback)."""
    setting = next((a for a in argv if a.lstrip("+~").startswith("nie.")), None)
    if setting and not any(a.startswith("+nie=") for a in argv):
        fail(f"{setting}: add +nie=pretrained or +nie=scratch first (nie.* are settings of that group)")
    return argv


main = hydra_command("rl_train", _train_job, rewrite_argv=_check_argv, typed=True)

if __name__ == "__main__":
    main()

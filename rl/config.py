"""The settings of ``rl.train``, ``rl.eval`` and ``rl.episodes``, each with its one default, and devices.

``conf/rl_train.yaml``, ``conf/rl_eval.yaml`` and ``conf/episodes.yaml`` compose
these schemas (registered with Hydra's ConfigStore when this module is
imported) with the config groups ``task`` (``conf/task``), ``model``
(``conf/model``, the zoo) and, added by ``+nie=...``, ``nie`` (``conf/nie``);
the YAML files set nothing else. The nested settings are the dataclasses of
the modules that use them: ``ppo.*`` :class:`rl.ppo.PPOConfig`,
``generation.*`` :class:`rl.tasks.GenerationConfig`, ``model.*``
:class:`nie_models.zoo.ZooModel` (``model.nie_config.*``
:class:`nie_models.nie.NIEConfig`), ``world.*`` :class:`sim.config.WorldConfig`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any, TypeVar

import torch
from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from cli import UsageError, checks
from cli.platform_info import native_bf16
from nie_models.zoo import ZooModel
from rl.planner import PlannerConfig
from rl.ppo import PAPER_END_IMITATION, PPOConfig
from rl.tasks import GenerationConfig, TaskConfig
from sim.config import MAX_RESOLUTION, MIN_RESOLUTION, WorldConfig

VECTORS = ("sync", "async")
T = TypeVar("T")
AMP = ("none", "bf16")


@dataclass
class NIESource:
    """``+nie=pretrained|scratch`` (``conf/nie``): where a NIE model's engine comes from.

    Not the weight of L_NIE: that is the model's (``model.nie_alpha``), so that
    ``model=nie_alpha10 +nie=scratch`` trains with alpha = 10.
    """

    # No defaults: each option (conf/nie/<name>.yaml) says all of it.
    name: str = MISSING
    label: str | None = MISSING  # in the tables: "<model label> (<label>)"; null: the model's label alone
    checkpoint: str | None = MISSING  # train_nie's export; null: the engine starts from scratch
    freeze: bool = MISSING  # keep the loaded engine as it is (its features are then cached per rollout)
    unfreeze_at: int | None = None  # a frozen engine (and its encoder) trains jointly from this many env steps on


@dataclass
class TrainConfig:
    """Every setting of ``python -m rl.train`` (conf/rl_train.yaml composes it)."""

    task: TaskConfig = field(default_factory=TaskConfig)
    model: ZooModel = field(default_factory=ZooModel)
    nie: NIESource | None = None
    episodes: str = "episodes/${task.name}/train.jsonl"
    resolution: int = 64  # world.camera.resolution follows it
    num_envs: int = 4
    vector: str = "async"  # async: one process per env; sync: all in this process
    total_steps: int = 20_000
    max_episode_steps: int = 500
    seed: int = 0
    device: str = "cpu"  # cpu | cuda | cuda:N: the policy, rollout buffers, NIE and keypoints
    amp: str = "none"  # bf16: the learner's forward passes under bfloat16 autocast
    torch_threads: int | None = None  # e.g. 1 when several runs share the cores
    out: str | None = None  # default runs/rl/<task>-<model>[-<nie>]
    checkpoint_every: int = 20  # PPO updates between checkpoints (and at the end)
    checkpoint_every_s: float = 60.0  # and at least this often in seconds (and after the first update)
    resume: bool = True  # continue from out/checkpoint.pt if it is there
    progress: bool = True
    # env steps at which the policy is also kept, as out/rungs/step<N>.pt (the first update reaching N):
    # the rungs of a budget ladder, each tested with `rl.eval run=out rung=N`
    eval_at: list[int] = field(default_factory=list)
    # a policy file (policy.pt or a rung's) whose weights this run starts from instead of its seed's
    # initialisation: a curriculum (train on objplace_ahead_small, go on on objplace_small); same model
    init_from: str | None = None
    # updates between gradient diagnostics in metrics.csv (each term's gradient on the encoder and the
    # engine, their cosine, Adam's eps share): two extra backward passes on one minibatch; 0: never
    diagnostics_every: int = 10
    # train on an episode file of the test split (its episodes are the ones results are tested on): refused
    # unless this says it is meant
    train_on_test: bool = False
    ppo: PPOConfig = field(default_factory=PPOConfig)
    world: WorldConfig = field(default_factory=WorldConfig)

    def __post_init__(self):
        """Every range, and the relations between settings: minibatches <= envs, total_steps >= one rollout."""
        checks.choice("vector", self.vector, VECTORS)
        for key in ("num_envs", "total_steps", "max_episode_steps", "checkpoint_every"):
            checks.whole(key, getattr(self, key), 1)
        check_resolution(self.resolution)
        checks.seed("seed", self.seed)
        checks.threads("torch_threads", self.torch_threads)
        checks.whole("diagnostics_every", self.diagnostics_every, 0, why=" (updates; 0: never)")
        checks.note("checkpoint_every_s", "> 0 (seconds)")
        if not (isinstance(self.checkpoint_every_s, (int, float)) and self.checkpoint_every_s > 0):
            raise UsageError(f"checkpoint_every_s={self.checkpoint_every_s!r}; must be a number of seconds > 0")
        checks.choice("amp", self.amp, AMP)
        rungs = self.eval_at
        if any(not isinstance(r, int) or isinstance(r, bool) or not 0 < r <= self.total_steps for r in rungs):
            raise UsageError(f"eval_at={rungs!r}; must be env steps in 1..total_steps={self.total_steps}")
        ppo = self.ppo
        if isinstance(ppo, PPOConfig) and ppo.num_minibatches > self.num_envs:
            raise UsageError(
                f"ppo.num_minibatches={ppo.num_minibatches} with num_envs={self.num_envs}: a minibatch is a group of "
                f"envs (whole sequences), so at most num_envs={self.num_envs} of them"
            )
        if isinstance(ppo, PPOConfig) and self.total_steps < ppo.rollout * self.num_envs:
            raise UsageError(
                f"total_steps={self.total_steps} is less than one rollout (ppo.rollout={ppo.rollout} x "
                f"num_envs={self.num_envs} = {ppo.rollout * self.num_envs} env steps); ask for at least that many"
            )


SPLITS = ("train", "val", "test")
SEGMENTATIONS = ("ground_truth", "learned")  # rl.perception.MODES


@dataclass
class EvalConfig:
    """Every setting of ``python -m rl.eval`` (conf/rl_eval.yaml composes it)."""

    # a folder written by rl.train, "random" (the uniform policy) or "planner" (search over a dynamics
    # model, no policy: planner.*)
    run: str | None = None
    task: TaskConfig = field(default_factory=TaskConfig)  # for run=random|planner only (a trained run knows its task)
    resolution: int = 64  # for run=random|planner only
    # for run=random|planner only: where to write (default runs/rl/<task>-random, runs/rl/<task>-planner-<model>)
    out: str | None = None
    planner: PlannerConfig = field(default_factory=PlannerConfig)  # for run=planner only (rl.planner)
    split: str = "test"  # the test split by default (never val in its place)
    episodes: str | None = None  # default episodes/<task>/<split>.jsonl
    count: int = 100  # at most this many episodes (in file order)
    batch: int = 8  # episodes in flight, one policy forward for all (outcomes do not depend on it)
    workers: int = 1  # processes sharing the episodes, each with its batch (outcomes do not depend on it)
    videos: int = 3  # mp4s of the first episodes: agent view beside the top-down trajectory
    greedy: bool = False  # true: argmax actions; false: sample (seeded)
    rung: int | None = None  # test the policy rl.train kept at this many env steps (eval_at), not the final one
    seed: int = 0
    max_episode_steps: int = 500
    device: str = "cpu"  # cpu | cuda | cuda:N
    # what the policy sees of the objects: ground_truth (the simulator's masks) | learned (rl.perception)
    segmentation: str = "ground_truth"
    segmenter: str = "checkpoints/seg/segmenter.pt"  # for segmentation=learned: train_seg's export
    # e.g. 1 when several runs share the cores: batch-1 steps thrash on shared threads
    # (4 episodes beside two training runs on 2 cores: 9.4 s with 1 thread, 16.7 s with 2)
    torch_threads: int | None = None
    # write over an eval file made by another run or with other settings (count, seed, step limit, ...)
    force: bool = False

    def __post_init__(self):
        checks.choice("split", self.split, SPLITS)
        for key, unit in (("count", "episodes"), ("batch", "episodes"), ("workers", "processes")):
            checks.whole(key, getattr(self, key), 1, why=f" ({unit})")
        checks.whole("max_episode_steps", self.max_episode_steps, 1)
        checks.whole("videos", self.videos, 0)
        checks.whole("rung", self.rung, 1, null=True, why=" (env steps)")
        checks.seed("seed", self.seed)
        checks.threads("torch_threads", self.torch_threads)
        checks.choice("segmentation", self.segmentation, SEGMENTATIONS)
        checks.whole("resolution", self.resolution, POLICY_MIN_RESOLUTION, MAX_RESOLUTION)


@dataclass
class EpisodesConfig:
    """Every setting of ``python -m rl.episodes`` (conf/episodes.yaml composes it)."""

    task: TaskConfig = field(default_factory=TaskConfig)
    split: str = "train"  # train | val | test: scenes (and object variants) of that split
    scenes: Any = "all"  # scene names or groups, as for collect; only the split's scenes are used
    count: int | None = None  # None: the paper's count for the split (rl.episodes.PAPER_COUNTS)
    seed: int = 0
    out: str = "episodes/${task.name}"
    resolution: int = 64  # rendering for the solvability search only
    generation: GenerationConfig = field(default_factory=GenerationConfig)
    progress: bool = True
    workers: int = 1  # processes; the output does not depend on it
    # replace an episode file made with other settings (another count, seed, scenes, generation)
    force: bool = False

    def __post_init__(self):
        checks.choice("split", self.split, SPLITS)
        checks.whole("count", self.count, 1, null=True, why=" (null: the paper's count for the split)")
        checks.seed("seed", self.seed)
        checks.whole("workers", self.workers, 1)
        checks.whole("resolution", self.resolution, MIN_RESOLUTION, MAX_RESOLUTION)
        if not isinstance(self.out, str) or not self.out:
            raise UsageError(f"out={self.out!r}; give a folder, e.g. out=episodes/obsnav")


RANDOM = "random"  # the method name of a suite's untrained uniform policy (random_baseline: true)
PLANNER = "planner"  # rl.eval run=planner, and the policy name of a suite's planners: records (no training)


@dataclass
class SuiteSpec:
    """``conf/suite/<name>.yaml``: a declared grid of methods x seeds on one task, with how to evaluate it."""

    # No defaults: each suite says all of it.
    name: str = MISSING
    task: str = MISSING  # obsnav | objplace (every run's task=)
    seeds: list[int] = MISSING
    methods: dict[str, list[str]] = MISSING  # folder name -> rl.train overrides of that method
    # methods that train nothing: folder name -> rl.eval run=planner overrides (planner.model=..., rl.planner),
    # tested on the same episodes with each seed (their CEM draws), recorded beside the trained ones
    planners: dict[str, list[str]] = field(default_factory=dict)
    # a method's row name in the tables (kept in its records); a method without one is named from what its
    # records hold (the model, the nie option, the engine, reward overrides, init_from: report.tables.row_label)
    labels: dict[str, str] = field(default_factory=dict)
    # methods run with other seeds than `seeds` (e.g. fewer for baselines): method -> its seeds
    method_seeds: dict[str, list[int]] = field(default_factory=dict)
    train: list[str] = MISSING  # rl.train overrides of every run (episodes, total_steps, envs, ...)
    eval: list[str] = MISSING  # rl.eval overrides of every run (episodes, count >= 250, ...)
    # methods evaluated a second time on the same episodes with the learned segmenter's masks
    # (rl.eval segmentation=learned), for those whose inputs use masks; their records hold both
    learned_seg: list[str] = field(default_factory=list)
    segmenter: str = "checkpoints/seg/segmenter.pt"  # the segmenter those evaluations use
    # files the runs need, and the commands (argument lists after `python -m`) that make a missing one
    prepare: dict[str, list[list[str]]] = field(default_factory=dict)
    # env steps at which each run is also tested (rl.train's eval_at; the final policy is always tested):
    # the record holds every rung, the report a sample-efficiency curve
    eval_at: list[int] = field(default_factory=list)
    # also test the uniform random policy (no training) on the same episodes with each seed, recorded
    # as method "random": the floor a learned policy must clear (its rows: "vs Random policy")
    random_baseline: bool = False
    # the suite whose records these runs join (results/<records_in>/), when they share its episodes and
    # budget: one table then compares them all (ablations_small's runs join obsnav_small's PPO and NIEs)
    records_in: str | None = None

    def __post_init__(self) -> None:
        """What the grid's names must be, in one line each, before anything runs."""
        if any(v == MISSING for v in (self.name, self.methods, self.seeds)):
            return  # a schema being composed, not a suite
        methods = list(self.methods) + list(self.planners)
        if RANDOM in methods:
            raise UsageError(f"suite {self.name}: {RANDOM!r} is no method to train; say random_baseline: true")
        if both := sorted(set(self.methods) & set(self.planners)):
            raise UsageError(f"suite {self.name}: {both} both in methods: and planners:; one name, one method")
        if bad := [m for m in methods if not m or "/" in m or "," in m]:
            raise UsageError(f"suite {self.name}: method names {bad} hold '/' or ','; only= could not name them")
        for key in ("method_seeds", "learned_seg"):
            if unknown := [m for m in getattr(self, key) if m not in methods]:
                raise UsageError(f"suite {self.name}: {key} names {unknown}, not methods; valid: {methods}")
        for seeds in [self.seeds, *self.method_seeds.values()]:
            if not seeds or len(set(seeds)) != len(seeds):
                raise UsageError(f"suite {self.name}: seeds {list(seeds)}; must be distinct, at least one")
            for seed in seeds:
                check_seed(seed)


LAUNCHERS = ("threads", "local", "slurm")


@dataclass
class LauncherConfig:
    """``launcher=threads|local|slurm`` (``conf/launcher``) and ``launcher.*``: where rl.suite runs its
    cells, one job per (method, seed) that trains, evaluates and records it (rl.launcher)."""

    # threads: subprocesses of rl.suite itself; local: submitit's local executor (a job per cell, on this
    # machine); slurm: a Slurm job array, one task per cell
    name: str = "threads"
    folder: str | None = None  # submitit's jobs (scripts, pickles, logs); default <runs>/<suite>/submitit
    # a job's time limit (Slurm's --time, whole minutes; local: its timeout); near it the job checkpoints
    # and is requeued, and goes on where it stopped
    time_min: float = 1440.0
    signal_delay_s: int = 120  # SIGUSR2 comes this long before the time limit: time to end an update and save
    max_requeues: int = 30  # times a job may be requeued after its time limit (preemptions do not count)
    partition: str | None = None  # slurm: the partition (null: the cluster's default)
    cpus_per_task: int = 2  # slurm: CPUs of each cell's job
    mem_gb: float = 16.0  # slurm: memory of each cell's job
    # slurm: more sbatch options by their long names, e.g. {account: lab, qos: low, exclusive: true}
    # (on the command line +launcher.sbatch.account=lab; a cluster's settings fit a conf/launcher/<name>.yaml)
    sbatch: dict[str, Any] = field(default_factory=dict)
    setup: list[str] = field(default_factory=list)  # shell lines a job runs first (module load ..., source ...)
    python: str | None = None  # the interpreter jobs run (null: this one, as sys.executable names it)
    wait: bool = False  # slurm: wait for the array to end and report each cell (false: submit and return)

    def __post_init__(self) -> None:
        if self.name not in LAUNCHERS:
            raise UsageError(f"launcher={self.name!r}; valid: {', '.join(LAUNCHERS)}")
        if not self.time_min > 0:
            raise UsageError(f"launcher.time_min={self.time_min!r}; must be minutes > 0")
        if self.name == "slurm" and (self.time_min != int(self.time_min) or self.time_min < 1):
            raise UsageError(f"launcher.time_min={self.time_min!r}: Slurm takes whole minutes, at least 1")
        if not 0 < self.signal_delay_s < 60 * self.time_min:
            raise UsageError(
                f"launcher.signal_delay_s={self.signal_delay_s!r}; must be seconds > 0 and below the time limit "
                f"(launcher.time_min={self.time_min:g} min)"
            )
        for key in ("max_requeues", "cpus_per_task"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < (key == "cpus_per_task"):
                raise UsageError(f"launcher.{key}={value!r}; must be an integer >= {int(key == 'cpus_per_task')}")
        if not self.mem_gb > 0:
            raise UsageError(f"launcher.mem_gb={self.mem_gb!r}; must be > 0")
        if bad := [o for o in self.sbatch if not re.fullmatch(r"[a-z][a-z0-9-]*", str(o))]:
            raise UsageError(f"launcher.sbatch: {bad}; the options are sbatch's long names (account, qos, ...)")


@dataclass
class SuiteConfig:
    """Every setting of ``python -m rl.suite suite=<name>`` (conf/rl_suite.yaml composes it)."""

    suite: SuiteSpec = MISSING  # the config group conf/suite
    # cells (method, seed) run at a time: threads or local jobs on this machine (each run with its own
    # torch_threads), or the Slurm array's parallelism (--array=...%jobs)
    jobs: int = 1
    only: Any = None  # a part of the grid: "method" or "method/seed", or a list of them ([rgbd,nie-pretrained/3])
    runs: str = "runs/suites"  # run folders (checkpoints, logs): git-ignored
    results: str = "results"  # one small committed record per finished run: results/<suite>/<method>/seed<k>.json
    dry_run: bool = False  # print what would run, run nothing
    prepare_only: bool = False  # make the inputs the runs need (prepare:), then stop (on a node, before launcher=slurm)
    launcher: LauncherConfig = field(default_factory=LauncherConfig)

    def __post_init__(self) -> None:
        if isinstance(self.jobs, bool) or not isinstance(self.jobs, int) or self.jobs < 1:
            raise UsageError(f"jobs={self.jobs!r}; must be an integer >= 1")
        parts = self.only if isinstance(self.only, list) else [self.only]
        if self.only is not None and (not parts or not all(isinstance(p, str | int) for p in parts)):
            raise UsageError(f"only={self.only!r}; a method, method/seed, or a list of them")


_store = ConfigStore.instance()
_store.store(name="rl_train_schema", node=TrainConfig)
_store.store(name="rl_eval_schema", node=EvalConfig)
_store.store(name="episodes_schema", node=EpisodesConfig)
_store.store(name="rl_suite_schema", node=SuiteConfig)


def device_from(name: str) -> torch.device:
    """``cpu``, ``cuda`` or ``cuda:N`` as a torch device; one line saying why not where it cannot work."""
    match = re.fullmatch(r"cpu|cuda(?::(\d+))?", str(name))
    if match is None:
        raise UsageError(f"device={name!r}; valid: cpu, cuda, cuda:N")
    if name == "cpu":
        return torch.device("cpu")
    if not torch.cuda.is_available():
        raise UsageError(f"device={name}: no CUDA device here (torch.cuda.is_available() is False); use device=cpu")
    count = torch.cuda.device_count()
    if match.group(1) is not None and int(match.group(1)) >= count:
        raise UsageError(f"device={name}: this machine has {count} CUDA device(s), cuda:0 to cuda:{count - 1}")
    return torch.device(name)


def check_amp(amp: str, device: torch.device) -> None:
    if amp not in AMP:
        raise UsageError(f"amp={amp!r}; valid: {', '.join(AMP)}")
    if amp == "bf16" and device.type == "cuda" and not torch.cuda.is_bf16_supported():
        raise UsageError(f"amp=bf16: {torch.cuda.get_device_name(device)} has no bfloat16; use amp=none")
    if amp == "bf16" and device.type == "cpu" and not native_bf16():
        raise UsageError(
            "amp=bf16: this CPU has no bfloat16 instructions (avx512_bf16, amx_bf16), so autocast would emulate "
            "them (measured: 0.16x the speed of float32); use amp=none"
        )


POLICY_MIN_RESOLUTION = 40  # the smallest images the policies' CNNs take (8/4, 4/2, 3/1 convolutions)


def check_resolution(resolution: int) -> None:
    checks.note("resolution", f"an integer from {POLICY_MIN_RESOLUTION} to {MAX_RESOLUTION}")
    if not POLICY_MIN_RESOLUTION <= resolution <= MAX_RESOLUTION:
        raise UsageError(
            f"resolution={resolution}; must be {POLICY_MIN_RESOLUTION} to {MAX_RESOLUTION} pixels (the policy's CNN "
            "needs 40; beyond 1024 a rollout's images outgrow this machine's memory)"
        )


def check_seed(seed: int) -> None:
    """Seeds go to torch, numpy and Python: 0 to 2**31 - 1 fits all of them."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**31:
        raise UsageError(f"seed={seed!r}; must be an integer from 0 to {2**31 - 1}")


def as_config(schema: type[T], cfg, command: str) -> T:
    """``schema``'s dataclass from itself, from Hydra's DictConfig, or from its plain dict (a test's, a
    checkpoint's), checked against the schema on the way (a wrong type or unknown key is one line)."""
    return checks.typed(schema, cfg, command)


def as_train_config(cfg) -> TrainConfig:
    return as_config(TrainConfig, cfg, "rl.train")


def as_eval_config(cfg) -> EvalConfig:
    return as_config(EvalConfig, cfg, "rl.eval")


def check_train_config(cfg: TrainConfig) -> torch.device:
    """What needs the machine: the device and amp on it, and the world as a whole (its resolution too);
    every range was checked when the config was made (``TrainConfig.__post_init__``). Returns the device."""
    cfg.world.validate()  # the camera, actions and physics settings, before anything is written
    if cfg.ppo.end_imitation is None:  # the paper's code's choice for the task; the run's config holds the number
        cfg.ppo.end_imitation = PAPER_END_IMITATION[cfg.task.name]
    device = device_from(cfg.device)
    check_amp(cfg.amp, device)
    return device

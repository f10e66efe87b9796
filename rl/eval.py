"""``python -m rl.eval run=DIR``: SR, FDT and SPL of a trained policy on a split.

Runs the policy (``policy.pt``, or ``checkpoint.pt`` while the run is still
training: one format, rl.checkpoint) on the split's episodes (test by
default, never val in its place), ``batch`` episodes in flight with one
forward for all of them (each episode's action draws from its own generator,
so its outcome does not depend on its batch), in ``workers`` processes (each
runs every workers-th episode; outcomes do not depend on it either), on
``device``, and writes ``DIR/eval_<split>.json`` (overall and per scene) and
``DIR/videos/<episode>.mp4`` (H.264) for the first few: the agent's view beside
a top-down map with its trajectory, the target and the objects.
"""

from __future__ import annotations

import json
import math
import multiprocessing
from collections.abc import Iterable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path

import av
import cv2
import numpy as np
import torch

from cli import MissingInput, UsageError, fail, hydra_command
from cli.platform_info import platform_info
from data.atomic import atomic_path, own_folder, sha256_of, write_json_atomic
from nie_models import zoo
from nie_models.policy import ActorCritic, PolicyConfig
from rl import checkpoint, episode_file
from rl.config import PLANNER, RANDOM, EvalConfig, as_eval_config, device_from
from rl.env import InteractiveNavEnv
from rl.episode_file import load_episodes
from rl.metrics import EPISODE_METRICS, OBJPLACE_METRICS
from rl.perception import MODES, LearnedMasks
from rl.planner import Agent, PlannerConfig, make_planner
from rl.rollout import observe
from sim.actions import Action
from sim.draw import top_down

SCALE = 60.0  # pixels per metre in the top-down map


UNTRAINED = ("random", "planner")  # run= values that are no trained run's folder


class PlannerPolicy:
    """rl.planner's agents in rl.eval's loop: one per episode in flight, each acting on its own env."""

    nie = True  # the env sends the keypoint inputs: planners read them (and their camera pose)

    def __init__(self, cfg: PlannerConfig, task: str, resolution: int, seed: int = 0):
        self.cfg, self.seed = cfg, seed
        self.config = PolicyConfig(resolution=resolution, task=task, nie=True)
        self.agents: dict[int, Agent] = {}

    def initial_state(self, batch: int) -> torch.Tensor:
        return torch.zeros(1, batch, 1)

    def start(self, slot: int, env: InteractiveNavEnv, obs: dict, index: int) -> None:
        if slot not in self.agents:
            self.agents[slot] = make_planner(self.cfg, env.world.config, self.seed)
        self.agents[slot].reset(env, obs, index)

    def act(self, slot: int, obs: dict) -> int:
        return self.agents[slot].act(obs)

    def episode_ms(self, slot: int) -> float:
        """The mean wall time of a step of the slot's episode so far, in ms (End-by-rule steps included)."""
        return 1000 * float(np.mean(self.agents[slot].step_seconds))

    def close(self) -> None:
        for agent in self.agents.values():
            if hasattr(agent, "close"):
                agent.close()


class RandomPolicy:
    """Uniform over the actions: the floor every learned policy must clear (evaluate seeds its draws)."""

    nie = None  # no engine: the env sends no keypoint inputs

    def __init__(self, task: str, resolution: int, device: torch.device | str = "cpu"):
        self.config = PolicyConfig(resolution=resolution, task=task)  # what it needs from the env: nothing extra
        self.device = torch.device(device)

    def initial_state(self, batch: int) -> torch.Tensor:
        return torch.zeros(1, batch, 1, device=self.device)

    def __call__(self, obs, state, starts):
        return torch.zeros(starts.shape[1], len(Action), device=self.device), None, state, {}


def _frame(env: InteractiveNavEnv, obs: dict, trail: list, caption: str = "", size: int = 320) -> np.ndarray:
    """The agent's view beside the top-down map, ``caption`` (the step and the action that led here)
    written over the view."""
    world = env.world
    view = cv2.resize(obs["rgb"], (size, size), interpolation=cv2.INTER_NEAREST)
    plan = top_down(world, SCALE)
    h = plan.shape[0]

    def px(x, y):
        return int(round(10 + x * SCALE)), int(round(h - 10 - y * SCALE))

    for a, b in zip(trail, trail[1:]):
        cv2.line(plan, px(*a), px(*b), (220, 40, 220), 2)
    tx, ty = env.spec_now.target
    cv2.circle(plan, px(tx, ty), int(0.2 * SCALE), (255, 200, 0), 2)
    s = size / max(plan.shape[:2])
    plan = cv2.resize(plan, (int(plan.shape[1] * s), int(plan.shape[0] * s)))
    canvas = np.full((size, size, 3), 255, np.uint8)
    canvas[: plan.shape[0], : plan.shape[1]] = plan
    if caption:
        cv2.rectangle(view, (0, 0), (size, 22), (0, 0, 0), -1)
        cv2.putText(view, caption, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return np.hstack([view, canvas])


def _write_video(path: Path, frames: list[np.ndarray], fps: int = 4) -> None:
    """RGB frames as an H.264 mp4 that browsers play (yuv420p, moov atom first)."""
    h, w = frames[0].shape[:2]
    pad = ((0, h % 2), (0, w % 2), (0, 0))  # yuv420p needs even sides: repeat the last row / column
    with atomic_path(path) as tmp:  # a killed eval never leaves a broken video under the final name
        with av.open(str(tmp), "w", format="mp4", options={"movflags": "+faststart"}) as container:
            stream = container.add_stream("libx264", rate=fps)
            stream.width, stream.height, stream.pix_fmt = w + w % 2, h + h % 2, "yuv420p"
            stream.options = {"crf": "18"}  # sharp enough for the pixel-level view
            for f in frames:
                frame = av.VideoFrame.from_ndarray(np.pad(f, pad, mode="edge"), format="rgb24")
                container.mux(stream.encode(frame))
            container.mux(stream.encode())  # flush the encoder


@dataclass
class _Episode:
    """One episode in flight in a slot of the batch."""

    index: int  # in the episode list: where its result goes, and its generator's seed
    obs: dict
    generator: torch.Generator  # its own action draws: its outcome does not depend on its batch
    frames: list | None  # video frames, for the first few episodes
    trail: list = field(default_factory=list)
    actions: list = field(default_factory=list)  # the names of the actions taken, for the captions

    def caption(self) -> str:
        return f"step {len(self.actions)}" + (f" after {self.actions[-1]}" if self.actions else ": start")


def episode_generator(seed: int, index: int, device: torch.device) -> torch.Generator:
    """The generator of episode ``index``'s action draws, seeded by (seed, index)."""
    entropy = int(np.random.SeedSequence([seed, index]).generate_state(1, np.uint64)[0] >> 1)
    return torch.Generator(device=device).manual_seed(entropy)


def evaluate(
    policy: ActorCritic | RandomPolicy,
    envs: list[InteractiveNavEnv],
    count: int,
    videos: int = 0,
    video_dir: Path | None = None,
    greedy: bool = False,
    seed: int = 0,
    masks: LearnedMasks | None = None,
) -> dict:
    """Run the first ``count`` episodes of the envs' (common) list, ``len(envs)`` in flight at once,
    one policy forward (and one segmenter forward) for all of them per step; returns
    {'overall': means, 'per_scene': ..., 'episodes': [...]} in episode order.

    Each episode draws its actions from its own generator (:func:`episode_generator`), so its outcome
    does not depend on which episodes share its batch, up to the float rounding of another batch shape.
    ``masks``: the learned segmenter that replaces the simulator's masks in what the policy sees.
    """
    total = range(min(count, len(envs[0].episodes)))
    results = run_episodes(policy, envs, total, videos, video_dir, greedy, seed, masks)
    return summarise([results[k] for k in total])


@torch.no_grad()
def run_episodes(
    policy: ActorCritic | RandomPolicy,
    envs: list[InteractiveNavEnv],
    indices: Iterable[int],
    videos: int = 0,
    video_dir: Path | None = None,
    greedy: bool = False,
    seed: int = 0,
    masks: LearnedMasks | None = None,
) -> dict[int, dict]:
    """The episodes ``indices`` of the envs' list, ``len(envs)`` in flight (as :func:`evaluate`);
    returns each one's metrics by its index. Videos of those with an index below ``videos``."""
    device = policy.initial_state(1).device
    planning = isinstance(policy, PlannerPolicy)  # it acts on each env, no batched forward
    results: dict[int, dict] = {}
    slots: list[_Episode | None] = [None] * len(envs)
    state = policy.initial_state(len(envs))
    starts = torch.ones(len(envs), device=device)
    queue = iter(indices)

    def start(i: int) -> None:
        k = next(queue, None)
        slots[i] = None
        if k is not None:
            obs, _ = envs[i].reset(seed=seed + k, options={"episode": k})
            slots[i] = _Episode(k, obs, episode_generator(seed, k, device), [] if k < videos else None)
            starts[i] = 1.0
            if planning:
                policy.start(i, envs[i], obs, k)

    for i in range(len(envs)):
        start(i)
    while active := [i for i, slot in enumerate(slots) if slot is not None]:
        for i in active:
            a, slot = envs[i].world.agent_pose, slots[i]
            slot.trail.append((a.x, a.y))
            if slot.frames is not None:
                slot.frames.append(_frame(envs[i], slot.obs, slot.trail, slot.caption()))
        if planning:
            for i in active:
                if _take(envs[i], slots[i], policy.act(i, slots[i].obs), results, video_dir):
                    results[slots[i].index]["plan_ms"] = policy.episode_ms(i)
                    start(i)
            continue
        seen = [slots[i].obs for i in active]
        if masks is not None:
            seen = masks.batch(
                seen, [envs[i].world.intrinsics for i in active], [envs[i].world.camera_pose for i in active]
            )
        batch = observe(
            {key: np.stack([np.asarray(o[key]) for o in seen]) for key in seen[0]}, device, policy.nie is not None
        )
        idx = torch.as_tensor(active, device=device)
        logits, _, new_state, _ = policy(batch, state[:, idx], starts[idx][None])
        if new_state is not None:
            state[:, idx] = new_state
        starts[idx] = 0.0
        for j, i in enumerate(active):
            slot = slots[i]
            if greedy:
                action = int(logits[j].argmax())
            else:
                action = int(torch.multinomial(torch.softmax(logits[j].float(), -1), 1, generator=slot.generator))
            if _take(envs[i], slot, action, results, video_dir):
                start(i)
    return results


def _take(env: InteractiveNavEnv, slot: _Episode, action: int, results: dict, video_dir: Path | None) -> bool:
    """Step ``env`` with ``action``; where the episode ends, its metrics into ``results`` (and its video
    written). Whether it ended."""
    slot.obs, _, term, trunc, info = env.step(action)
    slot.actions.append(Action(action).name)
    if not (term or trunc):
        return False
    results[slot.index] = info["metrics"]
    if slot.frames is not None and video_dir is not None:
        outcome = "success" if info["metrics"]["success"] else "failure"
        slot.frames.append(_frame(env, slot.obs, slot.trail, f"{slot.caption()}: {outcome}"))
        _write_video(video_dir / f"{env.spec_now.episode_id}.mp4", slot.frames)
    return True


@dataclass
class EvalJob:
    """What the evaluation of a list of episodes needs, picklable: a worker process builds its own envs
    (and learned masks) from it and runs its share of the episodes."""

    policy: ActorCritic | RandomPolicy
    task: str
    episodes: list
    world: dict
    max_episode_steps: int
    batch: int  # episodes in flight in each process
    videos: int = 0
    video_dir: Path | None = None
    greedy: bool = False
    seed: int = 0
    segmenter: str | None = None  # the learned masks' checkpoint (segmentation=learned), else the simulator's


def run_job(job: EvalJob, indices: list[int]) -> dict[int, dict]:
    """Episodes ``indices`` of ``job``, in this process; each one's metrics by its index."""
    needs = zoo.needs(job.policy.config)
    n = max(1, min(job.batch, len(indices)))
    envs = [
        InteractiveNavEnv(job.task, job.episodes, job.world, job.max_episode_steps, shuffle=False, **needs)
        for _ in range(n)
    ]
    try:
        device = job.policy.initial_state(1).device
        masks = LearnedMasks(job.segmenter, envs[0].world.config.actions.reach_m, device) if job.segmenter else None
        return run_episodes(job.policy, envs, indices, job.videos, job.video_dir, job.greedy, job.seed, masks)
    finally:
        for env in envs:
            env.close()
        if isinstance(job.policy, PlannerPolicy):
            job.policy.close()


def evaluate_job(job: EvalJob, count: int, workers: int = 1, threads: int = 1) -> dict:
    """The first ``count`` episodes of ``job`` in ``workers`` processes (1: this one), as :func:`evaluate`
    returns them. Worker w runs the episodes w, w + workers, ...; since an episode's outcome depends on
    its seed and index only, the results equal one process's."""
    total = min(count, len(job.episodes))
    if workers == 1:
        results = run_job(job, list(range(total)))
    else:  # spawned, not forked: torch's thread pools do not survive a fork
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(
            workers, mp_context=context, initializer=torch.set_num_threads, initargs=(threads,)
        ) as pool:
            shares = [list(range(w, total, workers)) for w in range(workers)]
            results = {k: r for part in pool.map(run_job, [job] * workers, shares) for k, r in part.items()}
    return summarise([results[k] for k in range(total)])


def summarise(results: list[dict]) -> dict:
    def mean(rows):
        names = EPISODE_METRICS + tuple(m for m in OBJPLACE_METRICS if rows and all(m in r for r in rows))
        return {m: float(np.mean([r[m] for r in rows])) for m in names} | {"episodes": len(rows)}

    scenes = sorted({r["scene"] for r in results})
    return {
        "overall": mean(results),
        "per_scene": {s: mean([r for r in results if r["scene"] == s]) for s in scenes},
        "episodes": results,
    }


def trained_runs(folder: Path) -> list[str]:
    """The folders in ``folder`` that hold a policy to evaluate."""
    if not folder.is_dir():
        return []
    return sorted(str(d) for d in folder.iterdir() if any((d / f).exists() for f in checkpoint.FILES))


def check_config(cfg: EvalConfig | dict) -> None:
    """Refuse, in one line naming the valid choices, a run that cannot be evaluated."""
    cfg = as_eval_config(cfg)
    run = cfg.run
    if not run:
        raise UsageError("say which run to evaluate: run=runs/rl/<name>, or run=random|planner task=obsnav|objplace")
    # every range was checked when the config was made (EvalConfig.__post_init__)
    if cfg.workers > 1 and cfg.device != "cpu":
        raise UsageError(f"workers={cfg.workers} is for device=cpu; on {cfg.device} one process batches the episodes")
    if cfg.segmentation not in MODES:
        raise UsageError(f"segmentation={cfg.segmentation!r}; valid: {', '.join(MODES)}")
    if cfg.segmentation == "learned" and not Path(cfg.segmenter).exists():
        raise MissingInput(f"segmenter={cfg.segmenter}: no such file; train one with `python -m train_seg data=DIR`")
    if run == "planner" and cfg.planner.model == "engine" and not Path(cfg.planner.engine).exists():
        raise MissingInput(f"planner.engine={cfg.planner.engine}: no such file; train one with `python -m train_nie`")
    if run not in UNTRAINED and not any((Path(run) / f).exists() for f in checkpoint.FILES):
        runs = trained_runs(Path(run).parent)
        valid = ", ".join(runs[:8] + ["..."] * (len(runs) > 8) + list(UNTRAINED))
        raise MissingInput(f"run={run}: no {' or '.join(checkpoint.FILES)} there; valid runs: {valid}")


@dataclass
class Evaluated:
    """What is evaluated: the policy, its task, the folder its results go to, its world, and what it is."""

    policy: ActorCritic | RandomPolicy
    task: str
    folder: Path
    world: dict
    # the policy file (policy.pt, checkpoint.pt, rungs/step<N>.pt) or "random", and the update and env
    # steps its weights were kept at: what the results say they are of
    about: dict = field(default_factory=dict)
    # what the report names its row by (report.tables.row_label): the run's model, nie, task, init_from
    # and the engine it used
    names: dict = field(default_factory=dict)


def policy_to_evaluate(cfg: EvalConfig, device: torch.device) -> Evaluated:
    if cfg.run == "random":
        task = cfg.task.name
        policy = RandomPolicy(task, cfg.resolution, device)
        folder = Path(cfg.out or f"runs/rl/{task}-random")
        names = {"config": {"policy": RANDOM, "task": {"name": task}}}
        return Evaluated(policy, task, folder, {}, {"policy": RANDOM, "update": None, "global_step": None}, names)
    if cfg.run == "planner":
        task = cfg.task.name
        policy = PlannerPolicy(cfg.planner, task, cfg.resolution, cfg.seed)
        folder = Path(cfg.out or f"runs/rl/{task}-planner-{cfg.planner.model}")
        names = {"config": {"policy": PLANNER, "task": {"name": task}, "planner": asdict(cfg.planner)}}
        return Evaluated(policy, task, folder, {}, {"policy": PLANNER, "update": None, "global_step": None}, names)
    run = Path(cfg.run)
    path = checkpoint.policy_file(run, cfg.rung)
    blob = checkpoint.load(path)
    trained = blob["config"]
    about = {"policy": str(path.relative_to(run))} | checkpoint.reached(blob)
    names = {"config": {k: trained.get(k) for k in ("model", "nie", "task", "init_from")}}
    if blob["policy_config"].get("nie"):
        names["engine"] = (blob["policy_config"].get("nie_config") or {}).get("predictor")
    policy = checkpoint.policy_of(blob, device)
    return Evaluated(policy, trained["task"]["name"], run, trained["world"], about, names)


# what an eval file must hold with the same values for another evaluation to replace it (without force):
# the same kind of policy on the same episodes, in the same way (the weights may have trained on since)
SAME_EVALUATION = ("kind", "split", "episodes_sha256", "episodes_file", "count", "max_episode_steps", "greedy")
SAME_EVALUATION += ("seed", "segmentation", "segmenter", "rung")


def check_replaceable(path: Path, result: dict, force: bool) -> None:
    """Refuse to write over an eval file made by another kind of policy or with other settings: a random
    policy's over a trained run's, another count, seed or step limit (``force`` writes anyway). Files from
    before these fields were kept are compared on those they hold."""
    if force or not path.exists():
        return
    try:
        held = json.loads(path.read_text())
    except (OSError, ValueError):
        return  # unreadable: not a result anyone can use; replaced
    held.setdefault("kind", "trained" if held.get("policy", "") != RANDOM else RANDOM)
    differ = [
        f"{k}={held[k]!r} there, {result.get(k)!r} here"
        for k in SAME_EVALUATION
        if k in held
        and k in result
        and held[k] != result[k]
        and not (k == "episodes_file" and "episodes_sha256" in held)
    ]
    if differ:
        raise UsageError(
            f"{path} holds another evaluation ({'; '.join(differ[:3])}): give the settings it was made with, "
            "evaluate into another folder, or force=true to replace it"
        )


def run_eval(cfg: EvalConfig | dict) -> tuple[dict, Path]:
    """Evaluate as ``cfg`` says (an EvalConfig, or its dict); returns the results and the file they were written to."""
    cfg = as_eval_config(cfg)
    check_config(cfg)
    if cfg.torch_threads:
        torch.set_num_threads(cfg.torch_threads)
    device = device_from(cfg.device)
    target = policy_to_evaluate(cfg, device)
    policy, task, run, world = target.policy, target.task, target.folder, target.world
    path = cfg.episodes or f"episodes/{task}/{cfg.split}.jsonl"
    episodes = load_episodes(path, task)
    held = episode_file.split_of(path, episodes)
    if held != cfg.split:
        raise UsageError(
            f"episodes={path} holds {held} episodes, not {cfg.split}: say split={held} (its results are "
            f"eval_{held}.json), or give the {cfg.split} split's file"
        )
    if cfg.run in UNTRAINED and any((run / f).exists() for f in checkpoint.FILES) and not cfg.force:
        raise UsageError(
            f"out={run} holds a trained run ({' or '.join(checkpoint.FILES)}): the {cfg.run} policy's results "
            "would replace its own; give another out=, or force=true"
        )
    world = world | {"camera": world.get("camera", {}) | {"resolution": policy.config.resolution}}
    learned = cfg.segmentation == "learned"
    job = EvalJob(policy, task, episodes, world, cfg.max_episode_steps, cfg.batch, cfg.videos, None, cfg.greedy)
    job.seed, job.segmenter = cfg.seed, cfg.segmenter if learned else None
    # a world setting the env refuses is refused here, before anything is written
    InteractiveNavEnv(task, episodes, world, cfg.max_episode_steps, shuffle=False, **zoo.needs(policy.config)).close()
    kind = cfg.run if cfg.run in UNTRAINED else "trained"
    about = target.about | {"kind": kind, "episodes_sha256": sha256_of(path)}
    out = run / result_name(cfg, about)
    check_replaceable(out, _identity(cfg, path, about), cfg.force)  # before a minute of evaluation
    run.mkdir(parents=True, exist_ok=True)  # only now: a refused setting writes nothing
    # one evaluation writing into a folder at a time (its own lock: a run still training may be tested)
    with own_folder(run, "run" if cfg.run not in UNTRAINED else "out", lock=".eval.lock", clean=False):
        check_replaceable(out, _identity(cfg, path, about), cfg.force)  # (another may have written meanwhile)
        return _evaluate_into(cfg, job, run, path, out, about | target.names)


def result_name(cfg: EvalConfig, about: dict) -> str:
    """``eval_<split>[_learned_seg][_step<rung>].json``; a run still training (its checkpoint.pt is what
    there is to test) gets ``..._update<N>.json``: the checkpoint's, never taken for the final policy's."""
    learned = "_learned_seg" if cfg.segmentation == "learned" else ""
    rung = f"_step{cfg.rung}" if cfg.rung is not None else ""
    if cfg.rung is None and about.get("policy") == "checkpoint.pt":
        rung = f"_update{about.get('update')}"
    return f"eval_{cfg.split}{learned}{rung}.json"


def _identity(cfg: EvalConfig, path, about: dict) -> dict:
    """What an eval file says it is (beside its results)."""
    identity = {
        "split": cfg.split,
        "episodes_file": str(path),
        "count": cfg.count,
        "max_episode_steps": cfg.max_episode_steps,
        "greedy": cfg.greedy,
        "seed": cfg.seed,
        "segmentation": cfg.segmentation,
    }
    identity |= {"segmenter": cfg.segmenter} if cfg.segmentation == "learned" else {}
    identity |= {"rung": cfg.rung} if cfg.rung is not None else {}
    return identity | about


def _evaluate_into(cfg: EvalConfig, job: EvalJob, run: Path, path, out: Path, about: dict) -> tuple[dict, Path]:
    learned = cfg.segmentation == "learned"
    suffix = out.stem.removeprefix(f"eval_{cfg.split}").removeprefix("_learned_seg")  # beside the final policy's files
    job.video_dir = run / (("videos_learned_seg" if learned else "videos") + suffix)
    workers = min(cfg.workers, cfg.count, len(job.episodes))
    result = evaluate_job(job, cfg.count, workers, cfg.torch_threads or 1)
    batch = min(cfg.batch, -(-min(cfg.count, len(job.episodes)) // workers))
    result |= {"run": str(run), "batch": batch, "workers": workers} | _identity(cfg, path, about)
    result["platform"] = platform_info()
    if isinstance(job.policy, PlannerPolicy):  # what searched, and what a step of it cost
        ms = [e["plan_ms"] for e in result["episodes"]]
        steps = [e["steps"] for e in result["episodes"]]
        result["planner"] = asdict(cfg.planner) | {"step_ms": float(np.average(ms, weights=steps))}
    write_json_atomic(out, result)  # a killed eval leaves no half file that looks whole
    return result, out


def _eval_job(cfg: EvalConfig) -> None:
    result, path = run_eval(cfg)
    o = result["overall"]
    print(
        f"{result['run']} on {cfg.split} ({o['episodes']} episodes): SR {100 * o['success']:.1f} %, "
        f"FDT {o['fdt']:.3f} m, SPL {100 * o['spl']:.1f} %"
    )
    for s, r in result["per_scene"].items():
        print(
            f"  {s}: SR {100 * r['success']:.1f} %, FDT {r['fdt']:.3f} m, SPL {100 * r['spl']:.1f} % ({r['episodes']})"
        )
    if result.get("policy") == "checkpoint.pt":
        print(
            f"{cfg.run} is still training: this tests its checkpoint.pt (update {result.get('update')}, "
            f"{result.get('global_step')} env steps), written as {path.name}, not as the final policy's"
        )
    if math.isfinite(o["fdt"]):
        print(f"wrote {path} and {cfg.videos} videos in {path.parent / 'videos'}")


RANDOM_ONLY = ("task", "resolution", "out")  # settings of run=random|planner: a trained run has its own


def _check_argv(argv: list[str]) -> list[str]:
    """``task=``, ``resolution=`` and ``out=`` with a trained run would be ignored without a word (it knows
    its task and size, and writes into its own folder): refused in one line."""
    run = next((a.partition("=")[2] for a in argv if a.startswith("run=")), None)
    given = [a.partition("=")[0] for a in argv if a.partition("=")[0].lstrip("+") in RANDOM_ONLY]
    if run not in (None, *UNTRAINED) and given:
        fail(
            f"{given[0]}= is for run=random|planner only: {run} was trained with its own (rl.eval tests it as trained "
            "and writes into its folder); drop it"
        )
    return argv


main = hydra_command("rl_eval", _eval_job, rewrite_argv=_check_argv, typed=True)

if __name__ == "__main__":
    main()

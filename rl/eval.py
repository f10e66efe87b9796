"""``python -m rl.eval run=DIR``: SR, FDT and SPL of a trained policy on a split.

Runs the policy (``policy.pt``, or ``checkpoint.pt`` while the run is still
training: one format, rl.checkpoint) on the split's episodes (test by
default, never val in its place), one at a time, on ``device``, and writes ``DIR/eval_<split>.json`` (overall and per
scene) and ``DIR/videos/<episode>.mp4`` (H.264) for the first few: the agent's view
beside a top-down map with its trajectory, the target and the objects.
"""

from __future__ import annotations

import math
from pathlib import Path

import av
import cv2
import numpy as np
import torch
from torch.distributions import Categorical

from cli import hydra_command
from data.atomic import atomic_path, write_json_atomic
from nie_models import zoo
from nie_models.policy import ActorCritic, PolicyConfig
from rl import checkpoint
from rl.config import device_from
from rl.env import InteractiveNavEnv
from rl.episodes import load_episodes
from rl.perception import MODES, LearnedMasks
from rl.rollout import observe
from sim.actions import Action
from sim.draw import top_down

SCALE = 60.0  # pixels per metre in the top-down map


class RandomPolicy:
    """Uniform over the actions: the floor every learned policy must clear (evaluate seeds its draws)."""

    nie = None  # no engine: the env sends no keypoint inputs

    def __init__(self, task: str, resolution: int, device: torch.device | str = "cpu"):
        self.config = PolicyConfig(resolution=resolution, task=task)  # what it needs from the env: nothing extra
        self.device = torch.device(device)

    def initial_state(self, batch: int) -> torch.Tensor:
        return torch.zeros(1, batch, 1, device=self.device)

    def __call__(self, obs, state, starts):
        return torch.zeros(1, len(Action), device=self.device), None, state, {}


def _frame(env: InteractiveNavEnv, obs: dict, trail: list, size: int = 320) -> np.ndarray:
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


@torch.no_grad()
def evaluate(
    policy: ActorCritic | RandomPolicy,
    env: InteractiveNavEnv,
    count: int,
    videos: int = 0,
    video_dir: Path | None = None,
    greedy: bool = False,
    seed: int = 0,
    masks: LearnedMasks | None = None,
) -> dict:
    """Run ``count`` episodes; returns {'overall': means, 'per_scene': ..., 'episodes': [...]}.

    ``masks``: the learned segmenter that replaces the simulator's masks in what the policy sees.
    """
    torch.manual_seed(seed)
    device = policy.initial_state(1).device
    results = []
    for k in range(min(count, len(env.episodes))):
        obs, _ = env.reset(seed=seed + k, options={"episode": k})
        state, start = policy.initial_state(1), torch.ones(1, device=device)
        frames, trail = [], []
        while True:
            a = env.world.agent_pose
            trail.append((a.x, a.y))
            if k < videos:
                frames.append(_frame(env, obs, trail))
            seen = masks(obs, env.world.intrinsics, env.world.camera_pose) if masks else obs
            batch = observe({key: np.asarray(v)[None] for key, v in seen.items()}, device, policy.nie is not None)
            logits, _, state, _ = policy(batch, state, start[None])
            start = torch.zeros(1, device=device)
            action = int(logits.argmax(-1)) if greedy else int(Categorical(logits=logits).sample())
            obs, _, term, trunc, info = env.step(action)
            if term or trunc:
                results.append(info["metrics"])
                break
        if k < videos and video_dir is not None:
            frames.append(_frame(env, obs, trail))
            _write_video(video_dir / f"{env.spec_now.episode_id}.mp4", frames)
    return summarise(results)


def summarise(results: list[dict]) -> dict:
    def mean(rows):
        names = ("success", "fdt", "spl", "steps", "pushes", "objects_disturbed", "displacement_m")
        names += ("effort_efficiency", "ins")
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


def check_config(cfg: dict) -> None:
    """Refuse, in one line naming the valid choices, a run that cannot be evaluated."""
    run = cfg["run"]
    if not run:
        raise ValueError("say which run to evaluate: run=runs/rl/<name>, or run=random task=obsnav|objplace")
    if cfg["torch_threads"] is not None and cfg["torch_threads"] < 1:
        raise ValueError(f"torch_threads={cfg['torch_threads']!r}; must be an integer >= 1, or null")
    if cfg["segmentation"] not in MODES:
        raise ValueError(f"segmentation={cfg['segmentation']!r}; valid: {', '.join(MODES)}")
    if cfg["segmentation"] == "learned" and not Path(cfg["segmenter"]).exists():
        raise FileNotFoundError(
            f"segmenter={cfg['segmenter']}: no such file; train one with `python -m train_seg data=DIR`"
        )
    if run != "random" and not any((Path(run) / f).exists() for f in checkpoint.FILES):
        runs = trained_runs(Path(run).parent)
        valid = ", ".join(runs[:8] + ["..."] * (len(runs) > 8) + ["random"])
        raise FileNotFoundError(f"run={run}: no {' or '.join(checkpoint.FILES)} there; valid runs: {valid}")


def policy_to_evaluate(cfg: dict, device: torch.device) -> tuple[ActorCritic | RandomPolicy, str, Path, dict]:
    """(policy, task, the run folder to write into, the world it was trained in)."""
    if cfg["run"] == "random":
        task = cfg["task"]["name"]
        policy = RandomPolicy(task, cfg["resolution"], device)
        return policy, task, Path(cfg["out"] or f"runs/rl/{task}-random"), {}
    run = Path(cfg["run"])
    policy, train_cfg = checkpoint.load_policy(checkpoint.policy_file(run, cfg["rung"]), device)
    return policy, train_cfg["task"]["name"], run, train_cfg["world"]


def run_eval(cfg: dict) -> tuple[dict, Path]:
    """Evaluate as ``cfg`` says; returns the results and the file they were written to."""
    check_config(cfg)
    if cfg["torch_threads"]:
        torch.set_num_threads(cfg["torch_threads"])
    device = device_from(cfg["device"])
    policy, task, run, world = policy_to_evaluate(cfg, device)
    path = cfg["episodes"] or f"episodes/{task}/{cfg['split']}.jsonl"
    episodes = load_episodes(path, task)
    world = world | {"camera": world.get("camera", {}) | {"resolution": policy.config.resolution}}
    needs = zoo.needs(policy.config)
    env = InteractiveNavEnv(task, episodes, world, cfg["max_episode_steps"], shuffle=False, **needs)
    run.mkdir(parents=True, exist_ok=True)  # only now: a refused setting writes nothing
    learned = cfg["segmentation"] == "learned"
    masks = LearnedMasks(cfg["segmenter"], env.world.config.actions.reach_m, device) if learned else None
    rung = f"_step{cfg['rung']}" if cfg["rung"] is not None else ""  # beside the final policy's files
    videos = run / (("videos_learned_seg" if learned else "videos") + rung)
    result = evaluate(policy, env, cfg["count"], cfg["videos"], videos, cfg["greedy"], cfg["seed"], masks)
    result |= {"split": cfg["split"], "episodes_file": str(path), "run": str(run)}
    result |= {"segmentation": cfg["segmentation"]} | ({"segmenter": cfg["segmenter"]} if learned else {})
    if cfg["rung"] is not None:
        result["rung"] = cfg["rung"]
    out = run / f"eval_{cfg['split']}{'_learned_seg' if learned else ''}{rung}.json"  # beside the ground-truth one
    write_json_atomic(out, result)  # a killed eval leaves no half file that looks whole
    return result, out


def _eval_job(cfg: dict) -> None:
    result, path = run_eval(cfg)
    o = result["overall"]
    print(
        f"{result['run']} on {cfg['split']} ({o['episodes']} episodes): SR {100 * o['success']:.1f} %, "
        f"FDT {o['fdt']:.3f} m, SPL {100 * o['spl']:.1f} %"
    )
    for s, r in result["per_scene"].items():
        print(
            f"  {s}: SR {100 * r['success']:.1f} %, FDT {r['fdt']:.3f} m, SPL {100 * r['spl']:.1f} % ({r['episodes']})"
        )
    if math.isfinite(o["fdt"]):
        print(f"wrote {path} and {cfg['videos']} videos in {path.parent / 'videos'}")


main = hydra_command("rl_eval", _eval_job)

if __name__ == "__main__":
    main()

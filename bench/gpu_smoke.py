"""The GPU paths in a few minutes on one GPU: EGL rendering, a train_nie epoch, rl.train device=cuda.

    python bench/gpu_smoke.py           # on a machine with CUDA (about 3 minutes on one GPU)
    python bench/gpu_smoke.py --cpu     # the same steps, small, on the CPU: checks the script itself

Steps, each timed, in a temporary folder:
1. rendering: frames/s of pybullet's TinyRenderer and of EGL
   (``world.camera.renderer=egl``) at 64 and 224 px, in a kitchen;
2. ``python -m collect``: a tiny dataset (train, val and test scenes), then one
   ``python -m train_nie`` epoch on it with ``trainer.accelerator=gpu``;
3. ``python -m rl.episodes``: tiny ObsNav episodes, then 2,000 steps of
   ``python -m rl.train device=cuda +nie=pretrained`` with the engine of step 2.
A failed step is reported in one line with its command and the end of its
stderr; the others still run; the exit status is 1 if any failed. Without
CUDA (and without ``--cpu``) it says so in one line and exits with 1.
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

NIE_SCENES = "kitchen_02,kitchen_22,kitchen_27"  # one train, one val and one test kitchen


def render_rate(renderer: str, resolution: int, frames: int) -> float:
    """Frames/s of the renderer alone (RGB, depth and segmentation of one view), in a kitchen."""
    import numpy as np

    from sim.config import WorldConfig
    from sim.world import World

    cfg = WorldConfig()
    cfg.camera.resolution, cfg.camera.renderer = resolution, renderer
    with World(cfg) as world:
        world.load_scene("kitchen_01")
        world.place_agent_random(np.random.default_rng(0))
        pose = world.camera_pose
        world.renderer.render(pose)  # the first frame sets the renderer up
        t = time.perf_counter()
        for _ in range(frames):
            world.renderer.render(pose)
        return frames / (time.perf_counter() - t)


def command(name: str, args: list[str], timeout: float, failures: list[str]) -> float:
    """Run ``python -m <args>``; returns its wall time (a failure is noted in ``failures``)."""
    t = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    wall = time.perf_counter() - t
    if done.returncode != 0:
        tail = " | ".join(done.stderr.strip().splitlines()[-3:])
        failures.append(f"{name} (exit {done.returncode}): {' '.join(args)}: {tail}")
    print(f"{name:34s} {wall:7.1f} s" + ("" if done.returncode == 0 else "  FAILED"), flush=True)
    return wall


def rendering(cpu: bool, failures: list[str]) -> None:
    for renderer in ("tiny",) if cpu else ("tiny", "egl"):
        for resolution in (64, 224):
            try:
                rate = render_rate(renderer, resolution, 40 if cpu else 200)
                print(f"render {renderer:4s} {resolution:3d} px              {rate:7.1f} frames/s", flush=True)
            except Exception as err:  # a missing EGL driver says so in one line
                failures.append(f"render {renderer} {resolution} px: {str(err).splitlines()[0]}")
                print(f"render {renderer:4s} {resolution:3d} px              FAILED", flush=True)


def nie_epoch(tmp: Path, cpu: bool, failures: list[str]) -> Path:
    data = tmp / "dataset"
    collect = ["collect", f"scenes={NIE_SCENES}", "episodes_per_scene=2", "steps_per_episode=20"]
    collect += ["resolution=64", "format=parquet", "progress=false", f"out={data}"]
    command("collect (tiny dataset)", collect, 300, failures)
    engine = tmp / "nie.pt"
    train_nie = ["train_nie", f"data={data}", f"out={tmp / 'train_nie'}", f"export={engine}", "max_epochs=1"]
    train_nie += [f"trainer.accelerator={'cpu' if cpu else 'gpu'}", "trainer.enable_progress_bar=false"]
    command(f"train_nie 1 epoch ({'cpu' if cpu else 'gpu'})", train_nie, 600, failures)
    return engine


def rl_steps(tmp: Path, engine: Path, cpu: bool, renderer: str, failures: list[str]) -> None:
    episodes = tmp / "episodes"
    gen = ["rl.episodes", "task=obsnav", "split=train", "scenes=kitchens", "count=8", f"out={episodes}"]
    gen += ["generation.min_distance_m=1.0", "generation.max_distance_m=3.0", "generation.search_depth=1"]
    gen += ["generation.search_cells=2", "resolution=64", "progress=false", f"workers={1 if cpu else 4}"]
    command("rl.episodes (8 ObsNav)", gen, 600, failures)
    steps, envs, rollout = (200, 2, 25) if cpu else (2000, 8, 25)  # 2,000 = 10 updates of 8 envs x 25 steps
    out = tmp / "rl"
    train = ["rl.train", f"device={'cpu' if cpu else 'cuda'}", "+nie=pretrained", f"nie.checkpoint={engine}"]
    train += [f"episodes={episodes / 'train.jsonl'}", f"total_steps={steps}", f"num_envs={envs}", "vector=async"]
    train += [f"ppo.rollout={rollout}", f"world.camera.renderer={renderer}", f"out={out}", "progress=false"]
    command(f"rl.train {steps} steps ({'cpu' if cpu else 'cuda'})", train, 600, failures)
    if (out / "metrics.csv").exists():
        rows = list(csv.DictReader(open(out / "metrics.csv")))
        env_s, learner_s = (sum(float(r[k]) for r in rows) for k in ("env_s", "learner_s"))
        done = int(rows[-1]["global_step"]) if rows else 0
        rate = done / max(env_s + learner_s, 1e-9)
        print(f"  training {rate:.0f} steps/s over {done} steps: envs {env_s:.1f} s, learner {learner_s:.1f} s")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cpu", action="store_true", help="a small dry run on the CPU (no EGL, no CUDA)")
    parser.add_argument("--rl-renderer", default="tiny", choices=("tiny", "egl"), help="rl.train's env renderer")
    args = parser.parse_args()
    import torch

    if not args.cpu and not torch.cuda.is_available():
        print("gpu_smoke: no CUDA device here (torch.cuda.is_available() is False); --cpu for a dry run")
        return 1
    device = "cpu (dry run)" if args.cpu else torch.cuda.get_device_name(0)
    print(f"gpu_smoke on {device}, torch {torch.__version__}", flush=True)
    failures: list[str] = []
    t = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="gpu_smoke-") as tmp:
        rendering(args.cpu, failures)
        engine = nie_epoch(Path(tmp), args.cpu, failures)
        rl_steps(Path(tmp), engine, args.cpu, args.rl_renderer, failures)
    print(f"total {time.perf_counter() - t:.0f} s; " + (f"{len(failures)} failed:" if failures else "all passed"))
    for line in failures:
        print(f"  {line}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())

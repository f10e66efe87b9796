"""Collection and loading speed, and bytes per transition.

    python bench/collect.py [--episodes 24] [--steps 50]

In one run, for 64 and 224 px: the render-only rate (the same random walk's
camera poses rendered with nothing else), the simulator-only rate (the same
episodes stepped without recording), and the collector's transitions/s with
workers=1 and workers=2 (format=parquet, and format=both for workers=1);
then bytes per transition for Parquet and MCAP, DataLoader samples/s (2
workers, batch 32) against the collection rate with 2 workers, and a plain
pyarrow read of the same shards (every column, images flattened to numpy
arrays of their typed shape) as the ceiling a loader can reach.
Targets: workers=1 >= 0.8 x render-only; workers=2 >= 1.7 x workers=1;
DataLoader >= 5 x the collection rate.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

# Run as a script, this file's folder comes first on sys.path and its name
# would shadow the `collect` package; take the folder out.
sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]


import pyarrow as pa  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402

from collect.config import collect_config  # noqa: E402
from collect.episode import run_episode  # noqa: E402
from collect.plan import make_plan  # noqa: E402
from collect.run import collect  # noqa: E402
from collect.shard import episode_config  # noqa: E402
from data.dataset import TransitionDataModule  # noqa: E402
from sim.config import world_config_from  # noqa: E402
from sim.world import World  # noqa: E402

SCENES = "kitchen_01,living_room_02,bedroom_03,bathroom_04,kitchen_22,living_room_27"


def config(out: Path, res: int, episodes: int, steps: int, **kw) -> dict:
    per_scene = max(1, episodes // 6)
    overrides = [f"scenes='{SCENES}'", f"episodes_per_scene={per_scene}", f"steps_per_episode={steps}"]
    # one episode per shard, so two workers share the work evenly
    overrides += [f"resolution={res}", "episodes_per_shard=1", "progress=false", f"out={out}"]
    overrides += [f"{k}={v}" for k, v in kw.items()]
    return collect_config(overrides)


def sim_and_render_rates(cfg: dict) -> tuple[float, float]:
    """Steps/s of the episodes without recording, and render-only over their poses."""
    world = World(world_config_from(cfg["world"]))
    ep_cfg = episode_config(cfg)
    poses, n = [], 0
    t = time.perf_counter()
    for shard in make_plan(cfg["scenes"], None, cfg["episodes_per_scene"], 2, cfg["seed"]):
        for ep in shard.episodes:
            for rec in run_episode(world, ep.scene, ep.episode, ep.seed, ep_cfg, cfg["steps_per_episode"]):
                poses.append(rec["camera_after"])
                n += 1
    sim = n / (time.perf_counter() - t)  # includes loading scenes and spawning, as collection does
    t = time.perf_counter()
    for pose in poses:
        world.renderer.render(pose)
    render = len(poses) / (time.perf_counter() - t)
    world.close()
    return sim, render


def timed_collect(cfg: dict) -> tuple[float, Path]:
    t = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):  # the collector's own messages
        out = collect(cfg)
    rows = json.loads((out / "manifest.json").read_text())["rows"]
    return rows / (time.perf_counter() - t), out


def bytes_per_row(out: Path) -> dict:
    m = json.loads((out / "manifest.json").read_text())
    sizes = {}
    for s in m["shards"]:
        for fmt, f in s["files"].items():
            sizes[fmt] = sizes.get(fmt, 0) + f["bytes"]
    return {k: v / m["rows"] for k, v in sizes.items()}


def loader_rate(out: Path, epochs: int = 3) -> float:
    dm = TransitionDataModule(out, batch_size=32, num_workers=2)
    dm.setup()
    loader = dm.train_dataloader()
    next(iter(loader))  # start the workers
    n, t = 0, time.perf_counter()
    for epoch in range(epochs):
        loader.sampler.set_epoch(epoch)  # as Lightning does: a new shuffle each epoch
        for batch in loader:
            n += len(batch["action"])
    return n / (time.perf_counter() - t)


def plain_read_rate(out: Path, epochs: int = 3) -> float:
    """Rows/s of pyarrow alone: read every column, images to numpy arrays of the shape their type carries."""
    files = sorted((out / "parquet").glob("*.parquet"))
    n, t = 0, time.perf_counter()
    for _ in range(epochs):
        for path in files:
            table = pq.read_table(path)
            for name in ("rgb", "depth", "segmentation"):
                kind, shape, values = table.schema.field(name).type, [], table.column(name).combine_chunks()
                while pa.types.is_fixed_size_list(kind):
                    shape.append(kind.list_size)
                    kind, values = kind.value_type, values.flatten()
                values.to_numpy().reshape(-1, *shape)
            n += table.num_rows
    return n / (time.perf_counter() - t)


def rss_mb() -> float:
    """This process's resident memory now."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def peak_rss_mb() -> tuple[float, float]:
    """Peak resident memory of this process and of its largest child (the collector's workers), MB."""
    return (
        resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024,
    )


def memory_growth(tmp: Path, steps: int, rounds: int = 6, per_round: int = 4) -> list[float]:
    """RSS after each round of ``per_round`` one-episode shards collected in this process (workers=1)."""
    episodes = rounds * per_round
    cfg = config(tmp / "memory", 64, episodes, steps, format="both")
    series = []
    for r in range(rounds):
        cfg["shards"] = f"{r * per_round}:{(r + 1) * per_round}"
        with contextlib.redirect_stdout(io.StringIO()):
            collect(cfg)
        series.append(rss_mb())
    return series


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=24)
    parser.add_argument("--steps", type=int, default=50)
    args = parser.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_collect_"))
    try:
        print(f"{args.episodes} episodes x {args.steps} steps in {SCENES}")
        print(
            f"{'px':>4} {'render/s':>9} {'sim/s':>7} {'w1/s':>7} {'w1 both/s':>10} {'w2/s':>7} "
            f"{'w1/render':>10} {'w1/sim':>7} {'w2/w1':>6}"
        )
        sizes, loaders = {}, {}
        for res in (64, 224):
            episodes = args.episodes if res == 64 else max(12, args.episodes // 2)
            base = config(tmp / f"probe{res}", res, episodes, args.steps)
            sim, render = sim_and_render_rates(base)
            w1, out1 = timed_collect(config(tmp / f"w1_{res}", res, episodes, args.steps, format="parquet"))
            both, out_both = timed_collect(config(tmp / f"both_{res}", res, episodes, args.steps, format="both"))
            w2, _ = timed_collect(config(tmp / f"w2_{res}", res, episodes, args.steps, format="parquet", workers=2))
            print(
                f"{res:>4} {render:>9.1f} {sim:>7.1f} {w1:>7.1f} {both:>10.1f} {w2:>7.1f} "
                f"{w1 / render:>10.2f} {w1 / sim:>7.2f} {w2 / w1:>6.2f}"
            )
            sizes[res] = bytes_per_row(out_both)
            loaders[res] = {"loader": loader_rate(out1), "plain": plain_read_rate(out1), "collect w2": w2}
        print("\nbytes per transition")
        for res, s in sizes.items():
            print(f"{res:>4} px: parquet {s['parquet']:,.0f}  mcap {s['mcap']:,.0f}")
        print("\nDataLoader samples/s (2 workers, batch 32, row-group shuffle) against collection with 2 workers")
        print("and against a plain pyarrow read and decode of the same shards")
        for res, r in loaders.items():
            print(
                f"{res:>4} px: loader {r['loader']:,.0f} = {r['loader'] / r['collect w2']:.1f}x collection, "
                f"{r['loader'] / r['plain']:.2f}x plain pyarrow ({r['plain']:,.0f}/s)"
            )
        series = memory_growth(tmp, args.steps)
        print("\nmemory: RSS (MB) of a workers=1 collector after each 4 more shards (flat = no leak)")
        print(
            "  "
            + "  ".join(f"{m:.0f}" for m in series)
            + f"  (growth over the last 5 rounds: {series[-1] - series[0]:+.1f})"
        )
        main_peak, child_peak = peak_rss_mb()
        print(f"peak RSS: this process {main_peak:.0f} MB, largest worker or loader process {child_peak:.0f} MB")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()

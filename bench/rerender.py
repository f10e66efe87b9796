"""Re-rendering runs at the renderer's speed: collection, re-rendering and bare renders, timed in one run.

    python bench/rerender.py [--episodes 8] [--steps 50] [--resolutions 64 224]

Collects a small dataset (one worker, Parquet only) at the first resolution,
then re-renders it with ``collect.rerender`` at each resolution, and times the
renderer alone on the same states (``World.set_state`` + ``observe``, one
render per stored state, as re-rendering does). Prints rows/s of each and the
ratios: re-rendering against collecting (physics saved), and against the bare
renders (what reading, writing and the statistics add).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

from collect.config import collect_config  # noqa: E402
from collect.rerender import main as rerender_main  # noqa: E402
from collect.run import collect  # noqa: E402
from data.readers import iter_dataset, load_manifest  # noqa: E402
from sim.catalog import CATEGORIES  # noqa: E402
from sim.config import world_config_from  # noqa: E402
from sim.scenes import resolve_scenes  # noqa: E402
from sim.world import World  # noqa: E402


def bare_renders(source: Path, resolution: int) -> tuple[int, float]:
    """(renders, seconds) of each stored before-state of ``source`` at ``resolution`` (scene loads included)."""
    world_cfg = load_manifest(source)["config"]["world"]
    world_cfg["camera"]["resolution"] = resolution
    rows = list(iter_dataset(source))  # read first: only the renders are timed
    with World(world_config_from(world_cfg)) as world:
        start, scene = time.perf_counter(), None
        for row in rows:
            if row["episode_id"] != scene:
                world.load_scene(row["scene"])
                scene = row["episode_id"]
            objects = [(CATEGORIES[int(c)], int(v)) for c, v in zip(row["object_category"], row["object_variant"])]
            world.set_state(objects, row["pose_before"], row["agent_before"])
            world.observe()
        return len(rows), time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=8, help="episodes collected, one per train bedroom (<= 20)")
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--resolutions", type=int, nargs="+", default=[64, 224])
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        source = Path(tmp) / "source"
        scenes = ",".join(resolve_scenes("bedrooms", "train")[: args.episodes])
        cfg = collect_config(
            [f"scenes='{scenes}'", "episodes_per_scene=1", f"steps_per_episode={args.steps}"]
            + [f"resolution={args.resolutions[0]}", "format=parquet", "progress=false", f"out={source}", "workers=1"]
        )
        start = time.perf_counter()
        collect(cfg)
        collect_rate = (collected := load_manifest(source)["rows"]) / (time.perf_counter() - start)
        print(f"collect  {args.resolutions[0]:4d} px: {collect_rate:7.1f} rows/s ({collected} rows, physics + render)")
        for res in args.resolutions:
            out = Path(tmp) / f"rerendered_{res}"
            start = time.perf_counter()
            rerender_main([f"src={source}", f"out={out}", f"resolution={res}", "progress=false"])
            rate = collected / (time.perf_counter() - start)
            n, seconds = bare_renders(source, res)
            render_rate = n / seconds
            print(
                f"rerender {res:4d} px: {rate:7.1f} rows/s = {rate / collect_rate:.2f}x collection at "
                f"{args.resolutions[0]} px; bare renders {render_rate:7.1f}/s, re-rendering at "
                f"{rate / render_rate:.2f}x their speed"
            )


if __name__ == "__main__":
    main()

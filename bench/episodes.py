"""ObsNav episode generation speed: the paper's 10k training episodes, extrapolated.

    python bench/episodes.py [--count 100] [--scenes all] [--workers 2]

Generates ``--count`` train episodes (default settings: start-target 2-6 m,
every stored episode blocked and proven solvable by a push search in the
simulator) with 1 and with ``--workers`` processes, checks that both files
are the same, and prints seconds, episodes/s, skipped seeds and the time the
paper's 10,000 training episodes would take. Target: 100 episodes in <= 18 s
with 2 workers (10k in <= 30 min).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

from rl.episodes import generate  # noqa: E402
from rl.tasks import GenerationConfig  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=100)
    parser.add_argument("--scenes", default="all")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    results = {}
    for workers in (1, args.workers):
        t = time.perf_counter()
        episodes, skipped = generate(
            "obsnav", "train", args.scenes, args.count, 0, GenerationConfig(), progress=False, workers=workers
        )
        results[workers] = (time.perf_counter() - t, episodes, skipped)
    same = results[1][1] == results[args.workers][1]
    print(f"{args.count} ObsNav train episodes from scenes {args.scenes!r}; files identical: {same}")
    for workers, (seconds, episodes, skipped) in results.items():
        print(
            f"  workers={workers}: {seconds:6.1f} s, {len(episodes) / seconds:5.2f} episodes/s, "
            f"{skipped} seeds skipped; 10k episodes: {10_000 / len(episodes) * seconds / 60:5.1f} min"
        )
    pushes = sorted(e.pushes_to_open for e in results[1][1])
    print(f"  pushes that open a path: {', '.join(f'{n}: {pushes.count(n)}' for n in sorted(set(pushes)))}")


if __name__ == "__main__":
    main()

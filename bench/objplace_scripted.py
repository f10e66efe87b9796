"""Scripted ObjPlace policies on an episodes file: what a learnt policy's SR should be read against.

    python bench/objplace_scripted.py episodes/objplace_small/test.jsonl [--count 250]
        [--out results/objplace_ladder/scripted.json]

For every episode, from its start: each of the four pushes followed by End
(a blind "push once, then stop"), and the best of the four (an oracle that
knows which push the target needs). On episodes made with
``generation.target_pushes=1`` the oracle succeeds by construction, and the
mean of the four blind rows is what "push once in a random direction, then
End" gets: a policy that learnt to push and stop but not which way to push.
The uniform random policy's row is in the suite's records (method ``random``).
``--out`` writes the oracle's episodes as the privileged reference that
``python -m report`` draws beside a ladder (the format of ``bench/obsnav_scripted.py``'s).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import numpy as np  # noqa: E402

from rl.env import InteractiveNavEnv  # noqa: E402
from sim.actions import PUSH_DIRECTIONS, Action  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("episodes")
    parser.add_argument("--count", type=int, default=250)
    parser.add_argument("--resolution", type=int, default=64)
    parser.add_argument("--out", type=Path, help="write the oracle's episodes here (a ladder's scripted.json)")
    args = parser.parse_args()
    env = InteractiveNavEnv("objplace", args.episodes, {"camera": {"resolution": args.resolution}}, shuffle=False)
    count = min(args.count, len(env.episodes))
    success, oracle = np.zeros((len(PUSH_DIRECTIONS), count)), []
    for k in range(count):
        outcomes = []
        for d, push in enumerate(PUSH_DIRECTIONS):
            env.reset(options={"episode": k})
            env.step(push)
            *_, info = env.step(Action.End)
            success[d, k] = info["metrics"]["success"]
            outcomes.append(info["metrics"])
        oracle.append(max(outcomes, key=lambda m: (m["success"], m["spl"])))  # the first best push
    env.close()
    print(f"{args.episodes}: {count} episodes, SR in % (each row: that policy from every episode's start)")
    for d, push in enumerate(PUSH_DIRECTIONS):
        print(f"  {push.name} then End: {100 * success[d].mean():5.1f}")
    print(f"  a random push then End (mean of the four): {100 * success.mean():5.1f}")
    print(f"  the right push then End (best of the four, an oracle): {100 * success.max(0).mean():5.1f}")
    if args.out:
        from cli.platform_info import platform_info
        from data.atomic import sha256_of, write_json_atomic

        overall = {key: float(np.mean([m[key] for m in oracle])) for key in ("success", "spl", "fdt", "steps")}
        record = {
            "policy": "scripted (privileged): the right push, then End",
            "episodes_file": str(args.episodes),
            "episodes_sha256": {str(args.episodes): sha256_of(args.episodes)},
            "max_steps": 2,
            "resolution": args.resolution,
            "overall": overall | {"episodes": count},
            "episodes": oracle,
            "platform": platform_info(),
        }
        write_json_atomic(args.out, record)
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

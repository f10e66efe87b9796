"""A privileged scripted ObsNav agent: the reference line a learnt agent's SR and SPL are read against.

    python bench/obsnav_scripted.py episodes/obsnav_small/test.jsonl [--count 250] [--max-steps 100]
        [--resolution 64] [--out results/obsnav_ladder/scripted.json]

The agent reads the simulator's state (its cell, the target, the grid, where
the objects are), which a learnt agent cannot:

- it plans the shortest path on the static grid (movable objects ignored),
  turns the shorter way to face the next cell and moves ahead;
- when a move is blocked (a movable object in that cell) it pushes ahead,
  twice, then twice to one side (the other side on the next try) and once
  more ahead, trying the move after every push that moved something; with
  nothing to push in view it looks down once (a low object right in front is
  below the start horizon's view);
- after a push, or when clearing failed, it re-plans from where it stands:
  around the objects where they are now when such a path exists, else the
  static path crossing the fewest cells objects block, where a step it failed
  to clear costs more each time (so it tries another side, or another object);
- it calls End on the target's cell (within 0.2 m, the success radius) or
  when it has no plan left; the env truncates at ``--max-steps``.

Prints SR, SPL (in %), FDT (m) and mean steps; ``--out`` writes them, with
every episode's metrics and the platform, as JSON.
"""

from __future__ import annotations

import argparse
import heapq
import math
import sys
import time
from collections import Counter
from pathlib import Path

sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import numpy as np  # noqa: E402

from rl.env import InteractiveNavEnv  # noqa: E402
from rl.metrics import SUCCESS_M  # noqa: E402
from sim.actions import Action  # noqa: E402

BLOCKED_COST = 4.0  # moves a cell blocked by a movable object is worth when planning through objects
STUCK_COST = 8.0  # more, for each time clearing the way from one cell into the next failed
HEADINGS = [(1, 0), (0, 1), (-1, 0), (0, -1)]  # cell step of each yaw quarter (0 = +x, RotateLeft adds one)


class _EpisodeOver(Exception):
    """The env ended the episode (End, or truncation at max_steps): carries its metrics."""

    def __init__(self, metrics: dict):
        super().__init__()
        self.metrics = metrics


def _step(env: InteractiveNavEnv, action: Action) -> dict:
    """Take one step; its info. Raises _EpisodeOver when the episode ends."""
    _, _, terminated, truncated, info = env.step(action)
    if terminated or truncated:
        raise _EpisodeOver(info["metrics"])
    return info


def _act(env: InteractiveNavEnv, action: Action) -> bool:
    """Take one step; whether the action happened."""
    return bool(_step(env, action)["action_success"])


def _push(env: InteractiveNavEnv, action: Action) -> bool:
    """Push; whether it moved something. With nothing to push in view, look down and push again:
    a low object right in front of the agent is below the camera's view at the start horizon."""
    info = _step(env, action)
    if info["action_success"]:
        return True
    nothing_in_view = info["pushed_object"] < 0  # (a rolled-back push names its object)
    return nothing_in_view and _act(env, Action.LookDown) and _act(env, action)


def _here(env: InteractiveNavEnv) -> tuple[int, int]:
    a = env.world.agent_pose
    return env.world.grid.cell_of(a.x, a.y)


def _at_target(env: InteractiveNavEnv) -> bool:
    a, (tx, ty) = env.world.agent_pose, env.spec_now.target
    return math.hypot(a.x - tx, a.y - ty) <= SUCCESS_M


def _plan(env: InteractiveNavEnv, with_movables: bool) -> list:
    a = env.world.agent_pose
    return env.world.grid.path((a.x, a.y), env.spec_now.target, with_movables=with_movables)


def _least_blocked_path(env: InteractiveNavEnv, stuck: Counter) -> list:
    """The static path that crosses the fewest cells movable objects block now: each costs
    BLOCKED_COST moves, and a step STUCK_COST more for every time clearing the way along it failed,
    so that the next try goes around a heavy object, or at a blocked target from another side,
    rather than at it again."""
    grid = env.world.grid
    static, open_ = grid.free(with_movables=False), grid.free(with_movables=True)
    start, goal = _here(env), grid.cell_of(*env.spec_now.target)
    best, previous, heap = {start: 0.0}, {}, [(0.0, start)]
    while heap:  # Dijkstra over the 4-connected static grid
        d, cell = heapq.heappop(heap)
        if cell == goal:
            break
        if d > best[cell]:
            continue
        for di, dj in HEADINGS:
            nxt = (cell[0] + di, cell[1] + dj)
            if not grid.in_bounds(*nxt) or not static[nxt]:
                continue
            cost = 1.0 if open_[nxt] else BLOCKED_COST
            nd = d + cost + STUCK_COST * stuck[cell, nxt]
            if nd < best.get(nxt, math.inf):
                best[nxt], previous[nxt] = nd, cell
                heapq.heappush(heap, (nd, nxt))
    if goal not in best:
        return []
    path = [goal]
    while path[-1] != start:
        path.append(previous[path[-1]])
    return path[::-1]


def _replan(env: InteractiveNavEnv, stuck: Counter) -> list:
    """Around the movable objects where they are now if that is possible, else through as few as can be."""
    return _plan(env, with_movables=True) or _least_blocked_path(env, stuck)


def _path_open(env: InteractiveNavEnv) -> bool:
    a = env.world.agent_pose
    return env.world.grid.reachable((a.x, a.y), env.spec_now.target)


def _face(env: InteractiveNavEnv, cell: tuple[int, int]) -> None:
    """Rotate, the shorter way, until the agent faces the neighbouring ``cell``."""
    i, j = _here(env)
    want = HEADINGS.index((cell[0] - i, cell[1] - j))
    have = round(env.world.agent_pose.yaw / (math.pi / 2)) % 4
    turns = (want - have) % 4  # left turns needed; 3 left = 1 right
    for _ in range(turns if turns <= 2 else 1):
        _act(env, Action.RotateLeft if turns <= 2 else Action.RotateRight)


def _clear_way(env: InteractiveNavEnv, tries: int) -> bool:
    """The move ahead is blocked: push, and after every push that moved something, stop when a way
    around opened (the caller re-plans) or try the move again. Whether either happened. Ahead first
    (the object is in the way ahead), then to one side, the other side on the next try (pushes to
    the left and to the right in a row would undo each other)."""
    side = Action.PushLeft if tries % 2 == 0 else Action.PushRight
    for push in (Action.PushAhead, Action.PushAhead, side, side, Action.PushAhead):
        if _push(env, push) and (_path_open(env) or _act(env, Action.MoveAhead)):
            return True
    return False


def _navigate(env: InteractiveNavEnv) -> None:
    """Follow the plan until on the target, or no plan is left. Every pass takes at least one step."""
    stuck = Counter()  # (from, to) steps where clearing the way failed, and how often
    path = _plan(env, with_movables=False)
    while not _at_target(env):
        here = _here(env)
        if here not in path:
            path = _replan(env, stuck)
        if here not in path or path.index(here) + 1 >= len(path):
            return  # no plan left
        ahead = path[path.index(here) + 1]
        _face(env, ahead)
        if _act(env, Action.MoveAhead):
            continue
        if not _clear_way(env, stuck[here, ahead]):
            stuck[here, ahead] += 1
        path = _replan(env, stuck)  # the objects moved: the best way may have changed


def scripted_episode(env: InteractiveNavEnv, k: int) -> dict:
    """Run the agent on episode ``k`` of ``env``; the episode's ``info["metrics"]``."""
    env.reset(options={"episode": k})
    try:
        _navigate(env)
        _act(env, Action.End)
    except _EpisodeOver as over:
        return over.metrics
    raise AssertionError("End always ends the episode")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("episodes")
    parser.add_argument("--count", type=int, default=250)
    parser.add_argument("--max-steps", type=int, default=100)
    parser.add_argument("--resolution", type=int, default=64)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    world = {"camera": {"resolution": args.resolution}}
    env = InteractiveNavEnv("obsnav", args.episodes, world, args.max_steps, shuffle=False)
    count = min(args.count, len(env.episodes))
    start = time.perf_counter()
    episodes = []
    try:
        for k in range(count):
            episodes.append(scripted_episode(env, k))
    finally:
        env.close()
    seconds = time.perf_counter() - start
    overall = {key: float(np.mean([m[key] for m in episodes])) for key in ("success", "spl", "fdt", "steps")}
    overall["episodes"] = count
    print(
        f"{args.episodes}: scripted (privileged) agent, {count} episodes, max_steps {args.max_steps}: "
        f"SR {100 * overall['success']:.1f} %, SPL {100 * overall['spl']:.1f} %, FDT {overall['fdt']:.3f} m, "
        f"steps {overall['steps']:.1f} ({seconds:.0f} s)"
    )
    if args.out:
        from cli.platform_info import platform_info
        from data.atomic import sha256_of, write_json_atomic

        write_json_atomic(
            args.out,
            {
                "policy": "scripted (privileged)",
                "episodes_file": str(args.episodes),
                "episodes_sha256": {str(args.episodes): sha256_of(args.episodes)},
                "max_steps": args.max_steps,
                "resolution": args.resolution,
                "overall": overall,
                "episodes": episodes,
                "platform": platform_info(),
            },
        )
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

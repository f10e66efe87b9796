"""A privileged multi-push ObjPlace agent: the reference line a learnt agent's SR is read against.

    python bench/objplace_pusher.py episodes/objplace_d3/test.jsonl [--count 250] [--max-steps 500]
        [--depth 3] [--resolution 64] [--out results/objplace_d3/scripted.json] [--verbose]

It reads the simulator's state (the poses of the object, the target and every
other object, the grid), which a learnt agent cannot, and tries pushes in the
world itself before it makes one (rl.pushing):

- **choosing a push**: for each of the four world directions a push can take
  (the agent's yaw is a multiple of 90 degrees), it finds the nearest cell it
  can walk to and push from (behind or beside the object, which must be the
  closest object in view there), makes the push in the world, and searches
  on from where the object came to rest, up to ``--depth`` pushes, then puts
  everything back. A sequence's cost is how far it leaves the object from the
  target (the static geodesic, the straight line within a metre), plus a
  little per step of walking and per other object a push moves. A push
  slides an object a fixed 0.3-0.85 m, so the last 0.2 m needs the search:
  depth 2 leaves many objects 0.2-0.5 m off, depth 3 rarely;
- **boxed in**: where no push of the object helps (other objects are nearer
  from every side it could be pushed from), it pushes one of the objects
  within 1.5 m of it, the push after which the object's search does best;
- **making it**: it walks to the cell (around the objects where they are now),
  turns, looks down or up as the search found, and pushes; a push that does
  not move the object (another object was in the way of the view) is not
  tried again from there; it re-plans after every push, a deeper search
  where nothing helps;
- **no going back and forth**: a push that would leave the objects (to 5 cm)
  as they were left twice already is not chosen: the search's later pushes
  read visibility from the geometry, and where that promises a push the
  rendered view refuses, the object would go back and forth until the steps
  run out (going back once is allowed: from there a second search sometimes
  finds the way on);
- it calls End when the object is within the success radius, or when no push
  brings it closer; the env truncates at ``--max-steps``.

Prints SR, SPL (in %), FDT (m), steps, pushes, distractors moved and how often
the object's way is blocked at the end; ``--out`` writes them with every
episode's metrics and the platform as JSON (the format of
``bench/obsnav_scripted.py``, which ``python -m report`` draws beside a ladder).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections import Counter
from pathlib import Path

sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import numpy as np  # noqa: E402

from rl.env import InteractiveNavEnv  # noqa: E402
from rl.metrics import SUCCESS_M  # noqa: E402
from rl.pushing import HEADINGS, Push, make_push, object_cost_to_go, push_from  # noqa: E402
from sim.actions import Action  # noqa: E402

WALK_COST = 0.01  # metres of object-to-target distance one step of walking is worth
DISTURB_COST = 0.15  # ... and each other object a push moves by more than rl.pushing.DISTURBED_M
LAYOUT_VISITS = 2  # a push that would leave the objects as they were left this many times is not chosen


class _EpisodeOver(Exception):
    def __init__(self, metrics: dict):
        super().__init__()
        self.metrics = metrics


def _step(env: InteractiveNavEnv, action: Action) -> dict:
    _, _, terminated, truncated, info = env.step(action)
    if terminated or truncated:
        raise _EpisodeOver(info["metrics"])
    return info


class Pusher:
    """The privileged pusher on one env (its world, its episode)."""

    def __init__(self, env: InteractiveNavEnv, depth: int = 3):
        self.env, self.world, self.depth = env, env.world, depth
        self.tabu: set[tuple] = set()  # pushes that did not move what they were made to move, from here
        # how often each layout of the objects was made so far: a push that would make one a third time
        # is not chosen, so that a search whose cheap later pushes (geometry, not a rendered view) promise
        # more than the world gives cannot send the object back and forth until the steps run out (once
        # back is allowed: a second look from where it was sometimes finds the way on)
        self.layouts: Counter[tuple] = Counter([self.layout()])

    @property
    def object_id(self) -> int:
        return self.env.spec_now.target_object + 1

    def object_xy(self, object_id: int | None = None) -> np.ndarray:
        return self.world.object_poses()[(object_id or self.object_id) - 1, :2]

    def layout(self) -> tuple:
        """Where every object stands, to 5 cm."""
        return tuple(np.round(self.world.object_poses()[:, :2] / 0.05).astype(int).flatten().tolist())

    def distance_to_target(self, xy) -> float:
        return object_cost_to_go(self.world.grid, xy, self.env.spec_now.target)

    def pushes(self, object_id: int, quarter: int, from_cell, render: bool = True) -> Push | None:
        """rl.pushing's push of that object along ``quarter`` from ``from_cell``, but for those that did
        not move it when made from this pose of it."""
        where = tuple(np.round(self.object_xy(object_id) / 0.05).astype(int))
        skip = {(cell, yaw_q) for o, q, cell, yaw_q, at in self.tabu if (o, q, at) == (object_id, quarter, where)}
        return push_from(self.world, object_id, quarter, from_cell, skip, render)

    def _forbid(self, push: Push, xy) -> None:
        where = tuple(np.round(np.asarray(xy) / 0.05).astype(int))
        self.tabu.add((push.object_id, push.quarter, push.cell, push.yaw_quarter, where))

    def _best(self, depth: int, from_cell) -> float:
        """The lowest cost up to ``depth`` more pushes of the object reach from the world as it is, the
        agent on ``from_cell`` (no push at all included)."""
        best = self.distance_to_target(self.object_xy())
        if depth == 0 or best <= SUCCESS_M:
            return best
        for quarter in range(4):
            push = self.pushes(self.object_id, quarter, from_cell, render=False)  # planned again before made
            if push is None:
                continue
            snapshot = self.world.save_objects()
            ok, disturbed = make_push(self.world, push)
            if ok:
                cost = self._best(depth - 1, push.cell) + DISTURB_COST * disturbed + WALK_COST * push.walk
                best = min(best, cost)
            self.world.restore_objects(snapshot)
        return best

    def plan(self, depth: int) -> Push | None:
        """The first push of the best sequence of up to ``depth`` pushes of the object; where the object
        has none that helps (boxed in by others, or no side to push it from), a push of another object
        near it after which it has one. None when nothing improves on leaving it where it is."""
        world = self.world
        home = world.agent_pose
        here = world.grid.cell_of(home.x, home.y)
        snapshot = world.save_objects()
        now = self.distance_to_target(self.object_xy())
        choice, choice_cost = None, now - 0.02
        try:
            for object_id in [self.object_id, *self._neighbours()]:
                for quarter in range(4):
                    push = self.pushes(object_id, quarter, here)
                    if push is None:
                        continue
                    ok, disturbed = make_push(self.world, push)
                    if ok and self.layouts[self.layout()] < LAYOUT_VISITS:
                        more = depth - 1 if object_id == self.object_id else depth
                        cost = self._best(more, push.cell) + DISTURB_COST * disturbed * (object_id == self.object_id)
                        turns = min((push.yaw_quarter - round(home.yaw / (math.pi / 2))) % 4, 2)
                        cost += WALK_COST * (push.walk + turns)
                        if cost < choice_cost:
                            choice, choice_cost = push, cost
                    world.restore_objects(snapshot)
                if choice is not None:  # another object is pushed only where the object itself can't be
                    break
        finally:
            world.restore_objects(snapshot)
            world.place_agent(home.x, home.y, home.yaw, home.horizon, check_free=False)
        return choice

    def _neighbours(self) -> list[int]:
        """The other objects within 1.5 m of the object, nearest first: what may box it in."""
        poses = self.world.object_poses()[:, :2]
        d = np.linalg.norm(poses - poses[self.object_id - 1], axis=1)
        return [int(i) + 1 for i in np.argsort(d) if i != self.object_id - 1 and d[i] <= 1.5]

    # ------------------------------------------------------------ acting ----
    def _face(self, quarter: int) -> None:
        have = round(self.world.agent_pose.yaw / (math.pi / 2)) % 4
        turns = (quarter - have) % 4
        for _ in range(turns if turns <= 2 else 1):
            _step(self.env, Action.RotateLeft if turns <= 2 else Action.RotateRight)

    def _walk_to(self, cell) -> bool:
        """Walk to ``cell`` around the objects where they are now; False if the way is blocked."""
        grid = self.world.grid
        for _ in range(200):
            a = self.world.agent_pose
            here = grid.cell_of(a.x, a.y)
            if here == tuple(cell):
                return True
            path = grid.path((a.x, a.y), grid.center(*cell), with_movables=True)
            if len(path) < 2:
                return False
            step = (path[1][0] - here[0], path[1][1] - here[1])
            self._face(HEADINGS.index(step))
            if not _step(self.env, Action.MoveAhead)["action_success"]:
                return False
        return False

    def _look_to(self, horizon: float) -> None:
        look = math.radians(self.world.config.actions.look_deg)
        for _ in range(4):
            delta = round((horizon - self.world.agent_pose.horizon) / look)
            if delta == 0:
                return
            _step(self.env, Action.LookDown if delta > 0 else Action.LookUp)

    def run(self) -> None:
        """Push until the object is within the success radius (or no push helps), then End."""
        while math.dist(self.object_xy(), self.env.spec_now.target) > SUCCESS_M:
            push = self.plan(self.depth) or self.plan(self.depth + 1)  # deeper where it is stuck
            if push is None:
                return
            steps = self.env.tracker.steps
            if not self._walk_to(push.cell):
                if self.env.tracker.steps == steps:
                    return  # no way there and nothing changed: planning again gives the same
                continue  # the way changed under it (it re-plans from where it stands)
            self._face(push.yaw_quarter)
            self._look_to(push.horizon)
            before = self.object_xy(push.object_id).copy()
            _step(self.env, push.action)
            if math.dist(before, self.object_xy(push.object_id)) < 0.02:  # the world did not make it as tried
                self._forbid(push, before)
            self.layouts[self.layout()] += 1


def pusher_episode(env: InteractiveNavEnv, k: int, depth: int = 3) -> dict:
    """Run the pusher on episode ``k`` of ``env``; the episode's ``info["metrics"]``."""
    env.reset(options={"episode": k})
    try:
        Pusher(env, depth).run()
        _step(env, Action.End)
    except _EpisodeOver as over:
        return over.metrics
    raise AssertionError("End always ends the episode")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("episodes")
    parser.add_argument("--count", type=int, default=250)
    parser.add_argument("--max-steps", type=int, default=500)
    parser.add_argument("--resolution", type=int, default=64)
    parser.add_argument("--depth", type=int, default=3, help="pushes searched ahead")
    parser.add_argument("--out", type=Path)
    parser.add_argument("--verbose", action="store_true", help="a line per episode")
    args = parser.parse_args()
    world = {"camera": {"resolution": args.resolution}}
    env = InteractiveNavEnv("objplace", args.episodes, world, args.max_steps, shuffle=False)
    count = min(args.count, len(env.episodes))
    start = time.perf_counter()
    # Episodes done so far are kept one per line beside --out, so a killed run goes on where it stopped.
    partial = args.out.with_name(args.out.name + ".partial.jsonl") if args.out else None
    episodes = [json.loads(line) for line in partial.read_text().splitlines()] if partial and partial.exists() else []
    if episodes:
        print(f"{partial}: going on after {len(episodes)} episodes")
    try:
        for k in range(len(episodes), count):
            episodes.append(pusher_episode(env, k, args.depth))
            m = episodes[-1]
            if partial:
                with partial.open("a") as f:
                    f.write(json.dumps(m, default=float) + "\n")
            if args.verbose:
                print(f"{k} {m['episode_id']}: success {m['success']:.0f}, fdt {m['fdt']:.2f}, steps {m['steps']}")
    finally:
        env.close()
    seconds = time.perf_counter() - start
    keys = ("success", "spl", "fdt", "steps", "pushes", "objects_disturbed", "distractors_moved", "route_blocked")
    overall = {key: float(np.mean([m[key] for m in episodes])) for key in keys}
    overall["episodes"] = count
    print(
        f"{args.episodes}: privileged pusher, {count} episodes, max_steps {args.max_steps}: "
        f"SR {100 * overall['success']:.1f} %, SPL {100 * overall['spl']:.1f} %, FDT {overall['fdt']:.3f} m, "
        f"steps {overall['steps']:.1f}, pushes {overall['pushes']:.1f}, "
        f"distractors moved {overall['distractors_moved']:.2f}, route blocked at the end "
        f"{100 * overall['route_blocked']:.1f} % ({seconds:.0f} s)"
    )
    if args.out:
        from cli.platform_info import platform_info
        from data.atomic import sha256_of, write_json_atomic

        write_json_atomic(
            args.out,
            {
                "policy": f"scripted (privileged): pushes tried in the world, {args.depth} ahead",
                "seconds": round(seconds, 1),
                "episodes_file": str(args.episodes),
                "episodes_sha256": {str(args.episodes): sha256_of(args.episodes)},
                "max_steps": args.max_steps,
                "resolution": args.resolution,
                "depth": args.depth,
                "overall": overall,
                "episodes": episodes,
                "platform": platform_info(),
            },
        )
        if count == len(env.episodes):  # every episode of the file: nothing left to go on with
            partial.unlink(missing_ok=True)
        kept = f" (the first {count} episodes; {partial} kept to go on)" if partial.exists() else ""
        print(f"wrote {args.out}{kept}")


if __name__ == "__main__":
    main()

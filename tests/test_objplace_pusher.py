"""The paper's ObjPlace (D3): targets some push sequence reaches, pushes the agent can make (rl.pushing),
and the privileged pusher (bench/objplace_pusher.py) that places objects there."""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import RL_RES

from rl.env import InteractiveNavEnv
from rl.pushing import HEADINGS, push_from
from rl.tasks import GenerationConfig

ROOT = Path(__file__).resolve().parents[1]


def _pusher():
    spec = importlib.util.spec_from_file_location("objplace_pusher", ROOT / "bench" / "objplace_pusher.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def d3_env(tmp_path_factory):
    """Three episodes of the paper's setting (the generator's defaults) in bedroom_03, as a file."""
    from rl.episode_file import write
    from rl.tasks import generate_episode
    from sim.config import WorldConfig
    from sim.world import World

    cfg = WorldConfig()
    cfg.camera.resolution = RL_RES
    with World(cfg) as world:  # as rl.episodes makes them: kept only if they rebuild
        made = (generate_episode("objplace", world, "bedroom_03", 100 + i, i, GenerationConfig()) for i in range(40))
        eps = [e for e in made if e][:3]
    assert len(eps) == 3
    path = write(tmp_path_factory.mktemp("d3"), "train", eps, {})
    env = InteractiveNavEnv("objplace", path, {"camera": {"resolution": RL_RES}}, 500, shuffle=False)
    yield env
    env.close()


def test_a_d3_target_is_2_to_6_m_from_the_object_on_a_free_cell_with_one_object_in_the_way(d3_env):
    gen = GenerationConfig()
    assert gen.reachable_target and (gen.distractors, gen.distractors_in_way) == (3, 1)
    for k, spec in enumerate(d3_env.episodes):
        d3_env.reset(options={"episode": k})
        grid, start = d3_env.world.grid, d3_env.world.object_poses()[0, :2]
        assert gen.min_distance_m <= math.dist(start, spec.target) <= gen.max_distance_m
        assert grid.is_free(*grid.cell_of(*spec.target), with_movables=True)
        assert len(spec.objects) == 4
        a = d3_env.world.agent_pose  # the agent can get to a push of the object from its start
        here = grid.cell_of(a.x, a.y)
        assert any(push_from(d3_env.world, 1, q, here) is not None for q in range(4))


def test_a_push_from_is_a_push_the_world_makes_on_that_object(d3_env):
    env, made = d3_env, 0
    for k in range(len(env.episodes)):
        env.reset(options={"episode": k})
        world = env.world
        a = world.agent_pose
        for quarter in range(4):
            push = push_from(world, 1, quarter, world.grid.cell_of(a.x, a.y))
            world.place_agent(a.x, a.y, a.yaw, a.horizon)
            if push is None:
                continue
            x, y = world.grid.center(*push.cell)
            world.place_agent(x, y, push.yaw_quarter * math.pi / 2, push.horizon)
            before = world.object_poses()[0, :2]
            result = world.step(push.action)
            moved = world.object_poses()[0, :2] - before
            assert result.success and result.pushed_object == 1
            assert np.dot(moved, HEADINGS[quarter]) > 0.1  # along the direction it was found for
            made += 1
            break
    assert made == len(env.episodes)


@pytest.mark.slow  # about 30 s alone: three whole episodes of searched pushes
def test_the_pusher_places_the_object_and_says_why_agents_fail(d3_env):
    bench = _pusher()
    results = [bench.pusher_episode(d3_env, k) for k in range(len(d3_env.episodes))]
    for m in results:
        assert m["steps"] <= 500 and m["pushes"] >= 1
        assert set(m) >= {"distractors_moved", "route_blocked"}
        assert m["route_blocked"] in (0.0, 1.0) and 0 <= m["distractors_moved"] <= 3
    # ends (End) with the object where it is in the world: on success within the radius
    assert sum(m["success"] for m in results) >= 2, [(m["episode_id"], m["fdt"], m["steps"]) for m in results]
    for m in results:
        if m["success"]:
            assert 0 < m["spl"] <= 1


def test_the_pushers_search_puts_the_world_back(d3_env):
    """Planning tries pushes in the env's own world: after it, poses, grid and agent are as before."""
    bench = _pusher()
    d3_env.reset(options={"episode": 0})
    world = d3_env.world
    poses, agent = world.object_poses(), world.agent_pose
    cells = {o.id: world.grid.object_cells(o.id).copy() for o in world.objects}
    push = bench.Pusher(d3_env).plan(2)
    assert push is not None
    # (pybullet gives back a reset pose within float rounding: its bodies are kept at their centre of mass)
    assert np.allclose(world.object_poses(), poses, rtol=0, atol=1e-9) and world.agent_pose == agent
    assert all(np.array_equal(world.grid.object_cells(i), c) for i, c in cells.items())


def test_the_pusher_never_chooses_a_push_that_makes_a_layout_a_third_time(d3_env):
    """The layout rule: the push it would choose is passed over once the layout it leaves was made twice."""
    from rl.pushing import make_push

    bench = _pusher()
    d3_env.reset(options={"episode": 0})
    world = d3_env.world
    pusher = bench.Pusher(d3_env)
    first = pusher.plan(2)
    assert first is not None
    snapshot, agent = world.save_objects(), world.agent_pose
    assert make_push(world, first)[0]
    after = pusher.layout()  # where the objects would be left by the push it chose
    world.restore_objects(snapshot)
    world.place_agent(agent.x, agent.y, agent.yaw, agent.horizon, check_free=False)
    pusher.layouts[after] = bench.LAYOUT_VISITS - 1  # made once before: going back once is allowed
    assert pusher.plan(2) == first
    pusher.layouts[after] = bench.LAYOUT_VISITS
    again = pusher.plan(2)
    assert again != first
    if again is not None:  # another push, which leaves the objects elsewhere
        assert make_push(world, again)[0] and pusher.layout() != after
        world.restore_objects(snapshot)

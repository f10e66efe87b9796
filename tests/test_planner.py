"""rl.planner: the cross-entropy search finds a hand-made model's best sequence exactly; the pybullet
model predicts its own world exactly, and planning leaves the env's world as it was."""

import numpy as np
import pytest
import torch
from conftest import RL_RES

from rl.env import InteractiveNavEnv, observation_digest
from rl.planner import SEARCHED, PlannerConfig, cem, make_planner
from sim.actions import Action


def test_cem_finds_the_best_sequence_of_a_hand_made_model_exactly():
    best = torch.tensor([4, 0, 7, 2])

    def evaluate(seqs):  # a cost that is 0 only at `best`, and says how far each step is from it
        return (seqs != best).sum(-1).double() + 0.01 * (seqs - best).abs().sum(-1)

    for seed in range(5):
        found = cem(evaluate, 4, 9, samples=64, iterations=6, elites=8, generator=torch.Generator().manual_seed(seed))
        assert found == best.tolist(), seed


def test_cem_is_a_function_of_its_seed():
    def evaluate(seqs):
        return torch.sin(seqs.double() @ torch.tensor([1.0, 2.0, 3.0], dtype=torch.float64))

    runs = [cem(evaluate, 3, 9, 32, 3, 4, torch.Generator().manual_seed(7)) for _ in range(2)]
    assert runs[0] == runs[1]


def test_bad_planner_settings_are_refused():
    with pytest.raises(ValueError, match="planner.model='oracle'; valid: engine, ego, pybullet"):
        PlannerConfig(model="oracle")
    with pytest.raises(ValueError, match="planner.elites=9 must be <= planner.samples=8"):
        PlannerConfig(samples=8, elites=9)


@pytest.fixture()
def env(episodes_file):
    env = InteractiveNavEnv(
        "objplace", episodes_file, {"camera": {"resolution": RL_RES}}, 50, keypoints=True, shuffle=False
    )
    yield env
    env.close()


SEQUENCE = [Action.PushAhead, Action.RotateLeft, Action.MoveAhead, Action.PushLeft, Action.LookDown, Action.PushAhead]


def test_the_pybullet_model_predicts_its_own_world_exactly(env):
    """The copy, built as the env builds its episode, steps as the env does, bit for bit; after a search
    (saveState ... restoreState around each sequence) what it predicts for a sequence is where the env's
    world goes within a millimetre: pybullet's restoreState does not give back every cache of the solver
    (measured: 0.5 mm after a second push), which is why the planner sets the copy to the env's state
    before every search."""
    obs, _ = env.reset(options={"episode": 0})
    planner = make_planner(PlannerConfig(model="pybullet", samples=4, elites=2, iterations=1), env.world.config)
    try:
        planner.reset(env, obs, 0)
        for action in SEQUENCE:  # the copy stepped as the env: the same poses, bit for bit
            planner.copy.step(action)
            env.step(action)
            assert np.array_equal(planner.copy.object_poses(), env.world.object_poses())
            assert planner.copy.agent_pose == env.world.agent_pose
        obs, _ = env.reset(options={"episode": 0})
        planner.reset(env, obs, 0)
        root = planner._root(obs, planner.observe(obs))  # (synced)
        seq = torch.tensor([[SEARCHED.index(a) for a in SEQUENCE]])
        planner.evaluate(root, seq)  # tried once and put back
        for action in SEQUENCE:
            planner.copy.step(action)
            env.step(action)
        assert np.abs(planner.copy.object_poses() - env.world.object_poses())[:, :3].max() < 1e-3
    finally:
        planner.close()


def test_planning_leaves_the_env_as_it_was_and_an_episode_plays_the_same(env, episodes_file):
    """The same actions with and without planning between them: the same observations at every step."""
    other = InteractiveNavEnv(
        "objplace", episodes_file, {"camera": {"resolution": RL_RES}}, 50, keypoints=True, shuffle=False
    )
    planner = make_planner(PlannerConfig(model="pybullet", samples=4, elites=2, iterations=2), env.world.config)
    try:
        obs, _ = env.reset(options={"episode": 1})
        plain, _ = other.reset(options={"episode": 1})
        planner.reset(env, obs, 1)
        for action in SEQUENCE:
            poses, agent = env.world.object_poses(), env.world.agent_pose
            planner.act(obs)  # plans in its copy, and takes nothing
            assert np.array_equal(env.world.object_poses(), poses) and env.world.agent_pose == agent
            obs, *_ = env.step(action)
            plain, *_ = other.step(action)
            assert observation_digest(obs) == observation_digest(plain)
        root = planner._root(obs, planner.observe(obs))  # the copy set to the env's state
        copy_poses, copy_agent = planner.copy.object_poses(), planner.copy.agent_pose
        cells = {o.id: planner.copy.grid.object_cells(o.id).copy() for o in planner.copy.objects}
        planner.evaluate(root, torch.tensor([[SEARCHED.index(Action.PushAhead)] * 3, [0, 1, 5]]))
        assert np.array_equal(planner.copy.object_poses(), copy_poses)  # restoreState put the copy back
        assert planner.copy.agent_pose == copy_agent
        assert all(np.array_equal(planner.copy.grid.object_cells(i), c) for i, c in cells.items())
    finally:
        planner.close()
        other.close()


def test_objplace_planners_end_where_the_object_they_see_is_on_the_target(env):
    """The End rule: the object whole in view, its keypoints' box centred within end_radius_m."""
    import pybullet as pb

    obs, _ = env.reset(options={"episode": 0})
    planner = make_planner(PlannerConfig(model="ego", samples=8, elites=2, iterations=1), env.world.config)
    planner.reset(env, obs, 0)
    assert planner.act(obs) != Action.End  # the object starts away from its target
    seen = planner.observe(obs)
    if seen["mask"][planner.slot] and planner._whole_in_view(obs):  # move the target onto what it sees
        from rl.planner import centres

        centre = centres(seen["world"][None])[0, planner.slot]
        planner.target = (float(centre[0]), float(centre[1]))
        assert planner.act(obs) == Action.End
    assert pb.isConnected(env.world.client)


def test_the_agents_pose_is_read_from_its_camera(env):
    obs, _ = env.reset(options={"episode": 0})
    planner = make_planner(PlannerConfig(model="ego"), env.world.config)
    for action in (Action.RotateLeft, Action.LookDown, Action.MoveAhead, Action.RotateRight, Action.LookUp):
        obs, *_ = env.step(action)
        a = env.world.agent_pose
        x, y, yaw, horizon = planner.pose(obs)
        assert (x, y, horizon) == pytest.approx((a.x, a.y, a.horizon), abs=1e-9)
        assert np.isclose(np.remainder(yaw - a.yaw + np.pi, 2 * np.pi) - np.pi, 0, atol=1e-9)


def test_an_object_on_its_target_costs_more_where_the_camera_would_not_see_it_whole(env):
    """The view term: End needs the object whole in view, so a world where it lies on the target but
    reaches past the image's edge costs view_weight more than one where the camera sees all of it."""
    from rl.planner import Imagined

    obs, _ = env.reset(options={"episode": 0})
    planner = make_planner(PlannerConfig(model="ego", view_weight=0.5), env.world.config)
    planner.reset(env, obs, 0)
    box = torch.tensor([[dx, dy, dz] for dx in (-0.15, 0.15) for dy in (-0.15, 0.15) for dz in (0.0, 0.3)])
    ahead = torch.tensor([2.0, 0.0, 0.0]) + box  # 2 m straight ahead of an agent at the origin facing +x
    beside = torch.tensor([0.3, 0.6, 0.0]) + box  # close on its left: out of a 90 degree view
    points = torch.zeros(2, 20, 8, 3, dtype=torch.float64)
    points[0, planner.slot], points[1, planner.slot] = ahead, beside
    known = torch.zeros(2, 20, dtype=torch.bool)
    known[:, planner.slot] = True
    agent = torch.tensor([[0.0, 0.0, 0.0, np.radians(30)]] * 2, dtype=torch.float64)  # looking 30 degrees down
    state = Imagined(agent, points, known, known)
    assert planner._in_view(state, points[:, planner.slot]).tolist() == [True, False]
    for k, where in enumerate((ahead, beside)):  # the target under the object: only the view term is left
        planner.target = (float(where[:, 0].mean()), float(where[:, 1].mean()))
        cost = planner.cost(state, points[0])
        reach = env.world.config.actions.reach_m - 0.25
        approach = planner.cfg.approach_weight * max(0.0, float(torch.hypot(*where[:, :2].mean(0))) - reach)
        expected = approach + (0.5 if k == 1 else 0.0)
        assert float(cost[k]) == pytest.approx(expected, abs=1e-6)

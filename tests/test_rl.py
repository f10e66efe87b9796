import csv
import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from conftest import block, room, run_module
from gymnasium.utils.env_checker import check_env

from nie_models import zoo
from rl.env import InteractiveNavEnv
from rl.metrics import EpisodeTracker
from rl.ppo import PPOConfig, advantages, losses, minibatch, update
from rl.rollout import collect_rollout, reset
from rl.tasks import (
    EpisodeSpec,
    GenerationConfig,
    generate_objplace,
    generate_obsnav,
    load_episode,
    pushes_to_open,
    task_rewards,
)
from sim.actions import PUSH_DIRECTIONS, Action
from sim.config import WorldConfig
from sim.world import World

ROOT = Path(__file__).resolve().parents[1]
RES = 40
WORLD = {"camera": {"resolution": RES}}


@pytest.fixture(scope="module")
def sim():
    cfg = WorldConfig()
    cfg.camera.resolution = RES
    w = World(cfg)
    yield w
    w.close()


@pytest.fixture(scope="module")
def obsnav_episodes(sim):
    gen = GenerationConfig()
    eps = [generate_obsnav(sim, "bedroom_02", 1000 + i, i, gen) for i in range(4)]
    eps = [e for e in eps if e is not None]
    assert len(eps) >= 3
    return eps


@pytest.fixture(scope="module")
def objplace_episodes(sim):
    eps = [generate_objplace(sim, "kitchen_03", 2000 + i, i, GenerationConfig()) for i in range(3)]
    return [e for e in eps if e is not None]


def test_every_obsnav_episode_is_blocked_yet_solvable_by_pushing(obsnav_episodes):
    cfg = WorldConfig()
    cfg.camera.resolution = RES
    with World(cfg) as w:
        for spec in obsnav_episodes:
            load_episode(w, spec)
            start = spec.agent[:2]
            assert not w.grid.reachable(start, spec.target), spec.episode_id
            assert np.isfinite(w.grid.geodesic(start, spec.target))  # the static way exists
            assert pushes_to_open(w, start, spec.target, depth=2) is not None
            assert spec.shortest_path_m == pytest.approx(w.grid.geodesic(start, spec.target))


def test_objplace_targets_are_at_least_2m_from_the_object(objplace_episodes):
    assert objplace_episodes
    for spec in objplace_episodes:
        _, _, x, y, _ = spec.objects[spec.target_object]
        assert np.hypot(x - spec.target[0], y - spec.target[1]) >= 2.0 - 0.26  # the object sits within a cell


def test_objplace_episodes_hold_distractors_some_in_the_way(sim, objplace_episodes):
    cfg, w = GenerationConfig(), sim
    for spec in objplace_episodes:
        assert spec.target_object == 0 and len(spec.objects) == 1 + cfg.distractors
        target_category = spec.objects[0][0]
        assert all(o[0] != target_category for o in spec.objects[1:])  # the object to move is unambiguous
        load_episode(w, spec)
        assert w.grid.is_free(*w.grid.cell_of(*spec.target))
        cell = w.grid.nearest_free_cell(*spec.objects[0][2:4])
        path = np.array([w.grid.center(*c) for c in w.grid.path(w.grid.center(*cell), spec.target)])
        near_path = [o for o in spec.objects[1:] if np.linalg.norm(path - o[2:4], axis=1).min() <= 0.3]
        assert len(near_path) >= cfg.distractors_in_way, spec.episode_id


def test_objplace_targets_respect_the_maximum_distance(sim):
    cfg = GenerationConfig(min_distance_m=2.0, max_distance_m=2.5)
    eps = [e for e in (generate_objplace(sim, "kitchen_03", 2000 + i, i, cfg) for i in range(4)) if e is not None]
    assert eps
    for spec in eps:
        _, _, x, y, _ = spec.objects[spec.target_object]
        assert 2.0 <= np.hypot(x - spec.target[0], y - spec.target[1]) <= 2.5


def test_close_objplace_targets_need_no_distractor_in_the_way_and_say_so():
    """Targets <= 1 m away leave little room for a distractor 0.6 m from both ends (only a detour
    does): a generation that finds too few episodes says which setting to change; without one in
    the way, the same targets give episodes with all distractors."""
    from rl.episodes import _why_none, generate

    close = GenerationConfig(min_distance_m=0.5, max_distance_m=1.0)
    assert "set generation.distractors_in_way=0 or generation.max_distance_m >= 1.2" in _why_none("objplace", close)
    assert _why_none("objplace", GenerationConfig()) == "" == _why_none("obsnav", close)
    small = replace(close, distractors_in_way=0, agent_max_distance_m=1.0)  # the object near the agent
    eps, _ = generate("objplace", "test", "bedroom_26", 3, 0, small, 16, False)
    for spec in eps:
        _, _, x, y, _ = spec.objects[spec.target_object]
        assert 0.5 <= np.hypot(x - spec.target[0], y - spec.target[1]) <= 1.0 and len(spec.objects) == 4
        assert np.hypot(x - spec.agent[0], y - spec.agent[1]) <= 1.0  # the object starts near the agent


def test_objplace_targets_one_push_away_are_reached_by_that_push_in_the_env(sim):
    """objplace_small's targets: the agent faces the object and some push, then End, succeeds in the
    env (which rebuilds the episode as every reset does); pushes that miss do not succeed."""
    cfg = GenerationConfig(min_distance_m=0.3, max_distance_m=1.0, distractors_in_way=0, agent_max_distance_m=1.0)
    cfg = replace(cfg, target_pushes=1)
    eps = [e for e in (generate_objplace(sim, "bedroom_26", 300 + i, i, cfg) for i in range(12)) if e is not None]
    assert len(eps) >= 3
    env = InteractiveNavEnv("objplace", eps, WORLD, shuffle=False)
    for k, spec in enumerate(eps):
        _, _, x, y, _ = spec.objects[spec.target_object]
        assert 0.3 <= np.hypot(x - spec.target[0], y - spec.target[1]) <= 1.0 and len(spec.objects) == 4
        successes = []
        for push in PUSH_DIRECTIONS:
            env.reset(options={"episode": k})
            assert env.world.visible_objects()[spec.target_object], spec.episode_id  # it faces the object
            env.step(push)
            _, reward, terminated, _, info = env.step(Action.End)
            successes.append(info["metrics"]["success"])
            assert terminated and (reward > 9) == bool(info["metrics"]["success"])
        assert sum(successes) >= 1, spec.episode_id


def test_objplace_targets_of_a_given_push_are_reached_by_that_push(sim):
    """target_push_actions=[PushAhead]: the target lies straight on past the object, so PushAhead then
    End succeeds in every episode; a name that is no push is refused when the settings are made."""
    cfg = GenerationConfig(min_distance_m=0.3, max_distance_m=1.0, distractors_in_way=0, agent_max_distance_m=1.0)
    cfg = replace(cfg, target_pushes=1, target_push_actions=["PushAhead"])
    eps = [e for e in (generate_objplace(sim, "bedroom_26", 400 + i, i, cfg) for i in range(12)) if e is not None]
    assert len(eps) >= 3
    env = InteractiveNavEnv("objplace", eps, WORLD, shuffle=False)
    for k, spec in enumerate(eps):
        env.reset(options={"episode": k})
        env.step(Action.PushAhead)
        *_, info = env.step(Action.End)
        assert info["metrics"]["success"] == 1.0, spec.episode_id
    with pytest.raises(ValueError, match="target_push_actions=\\['MoveAhead'\\]; valid: a list of"):
        GenerationConfig(target_push_actions=["MoveAhead"])


def test_a_failed_end_costs_what_task_rewards_failed_end_says_and_nothing_by_default(obsnav_episodes):
    from rl.tasks import task_rewards

    assert task_rewards("obsnav")["failed_end"] == 0.0 == task_rewards("objplace")["failed_end"]  # the paper's
    ends = {}
    for cost in (0.0, -1.0):
        env = InteractiveNavEnv("obsnav", obsnav_episodes, WORLD, shuffle=False)
        env.rewards["failed_end"] = cost
        env.reset(options={"episode": 0})
        _, reward, terminated, _, info = env.step(Action.End)  # at the start: metres from the target
        assert terminated and info["metrics"]["success"] == 0.0
        ends[cost] = reward
        env.close()
    assert ends[0.0] == pytest.approx(task_rewards("obsnav")["step"]) and ends[-1.0] == pytest.approx(ends[0.0] - 1)


def test_env_checker_passes(obsnav_episodes, objplace_episodes):
    check_env(
        InteractiveNavEnv("obsnav", obsnav_episodes, WORLD, segmentation=True, keypoints=True), skip_render_check=True
    )
    check_env(InteractiveNavEnv("objplace", objplace_episodes, WORLD), skip_render_check=True)


CORRIDOR = room("corridor", width=4.0, depth=2.0, furniture=[block(1.5, 0.0, 2.0, 1.25)])


def corridor_episode(world):
    world.load_scene(CORRIDOR)
    world.place_agent(0.625, 1.625, yaw=0.0)
    world.spawn_object("Box", 1, 1.75, 1.625)
    spec = EpisodeSpec(
        "obsnav",
        "hand",
        "corridor",
        "train",
        0,
        (0.625, 1.625, 0.0),
        (3.625, 0.375),
        (),
        shortest_path_m=world.grid.geodesic((0.625, 1.625), (3.625, 0.375)),
    )
    return spec, EpisodeTracker(world, spec, task_rewards("obsnav"))


def test_spl_path_length_ignores_looks_turns_failed_moves_and_pushes(sim):
    spec, tracker = corridor_episode(sim)
    for action in (Action.LookDown, Action.LookUp, Action.RotateLeft, Action.RotateRight):
        tracker.step(action, sim.step(action))
    assert tracker.path_m == 0
    moves = 0
    while True:
        r = sim.step(Action.MoveAhead)
        tracker.step(Action.MoveAhead, r)
        if not r.success:
            break
        moves += 1
    r = sim.step(Action.MoveAhead)  # fails again: into the box
    tracker.step(Action.MoveAhead, r)
    tracker.step(Action.PushAhead, sim.step(Action.PushAhead))
    assert tracker.path_m == pytest.approx(0.25 * moves)
    # SPL = S * L / max(P, L): with no success it is 0, with success L / max(P, L)
    assert tracker.metrics()["spl"] == 0.0
    tracker.success = True
    assert tracker.metrics()["spl"] == pytest.approx(1.0)  # P < L


def test_path_opened_bonus_is_given_once_per_opening(sim):
    spec, tracker = corridor_episode(sim)
    assert not tracker.open
    opened, bonuses = 0, []
    for _ in range(10):  # follow the box down the corridor, pushing it
        r = sim.step(Action.PushAhead)
        before = tracker.distance
        reward, _, info = tracker.step(Action.PushAhead, r)
        bonuses.append(reward - (before - tracker.distance) - (-0.01))
        opened += bool(info.get("path_opened"))
        while sim.step(Action.MoveAhead).success:
            pass
    assert opened == 1 and tracker.openings == 1
    assert sorted(np.round(bonuses, 6))[-1] == pytest.approx(0.5) and sum(np.isclose(bonuses, 0.5)) == 1


def test_effort_weighs_the_agents_path_against_the_mass_it_displaced(sim):
    from rl.metrics import AGENT_MASS_KG

    spec, tracker = corridor_episode(sim)
    assert tracker.metrics()["effort_efficiency"] == 1.0  # nothing moved yet
    while sim.step(Action.MoveAhead).success:
        tracker.path_m += 0.25
    tracker.step(Action.PushAhead, sim.step(Action.PushAhead))
    m = tracker.metrics()
    box = sim.objects[0].spec.mass
    own, displaced = AGENT_MASS_KG * tracker.path_m, box * m["displacement_m"]
    assert m["displacement_m"] > 0.05 and tracker.path_m > 0
    assert m["effort_efficiency"] == pytest.approx(own / (own + displaced)) and 0 < m["effort_efficiency"] < 1
    assert m["ins"] == pytest.approx((m["spl"] + m["effort_efficiency"]) / 2)


def test_success_and_fdt(sim):
    spec, tracker = corridor_episode(sim)
    reward, done, _ = tracker.step(Action.End, sim.step(Action.End))
    assert done and not tracker.success and reward == pytest.approx(-0.01)
    assert tracker.metrics()["fdt"] == pytest.approx(spec.shortest_path_m)


def sync_envs(episodes, n, max_steps=500, **needs):
    return gym.vector.SyncVectorEnv(
        [lambda: InteractiveNavEnv("obsnav", episodes, WORLD, max_steps, **needs)] * n,
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
    )


def test_one_ppo_update_lowers_the_clipped_loss_on_a_fixed_batch(obsnav_episodes):
    torch.manual_seed(0)
    envs = sync_envs(obsnav_episodes, 2)
    policy = zoo.build("rgbd", "obsnav", RES)
    roll, _, _, _ = collect_rollout(policy, envs, reset(envs, 0, policy, torch.device("cpu")), 8)
    cfg = PPOConfig(epochs=1, num_minibatches=1, lr=1e-3)
    advantages(roll, cfg)
    mb = minibatch(roll, torch.arange(2))
    before = float(losses(policy, mb, cfg)["total"].detach())
    update(policy, torch.optim.Adam(policy.parameters(), lr=1e-4), roll, cfg, np.random.default_rng(0))
    after = float(losses(policy, mb, cfg)["total"].detach())
    assert after < before
    envs.close()


def test_a_truncated_episode_bootstraps_from_the_value_of_its_final_observation(obsnav_episodes):
    """Episodes cut at 3 steps (actions never End: no termination); V(final obs) is kept where and only
    where the step limit cut one, computed from the GRU state the episode had, and the NIE's ground truth
    of that step comes from the final observation, not from the next episode's first."""
    torch.manual_seed(0)
    envs = sync_envs(obsnav_episodes, 2, max_steps=3, keypoints=True)
    policy = zoo.build("nie", "obsnav", RES)
    with torch.no_grad():
        policy.actor.bias[Action.End] = -1e9  # no termination: every episode end is a truncation
    carry = reset(envs, 0, policy, torch.device("cpu"))
    roll, _, ended, _ = collect_rollout(policy, envs, carry, 7)
    truncated = roll.dones.bool()
    assert truncated[[2, 5]].all() and truncated.sum() == 4 and len(ended) == 4
    assert (roll.final_values[truncated] != 0).all() and (roll.final_values[~truncated] == 0).all()
    assert torch.equal(roll.starts[1:].bool(), truncated[:-1])  # the next episode starts the step after
    # V(final obs) differs from V(the next episode's first obs, fresh memory), which GAE would otherwise use
    assert not torch.allclose(roll.final_values[3], roll.values[3])
    targets_ok = roll.nie_target.abs().sum(dim=(2, 3, 4)) > 0
    assert targets_ok[truncated].any() or not roll.obs["keypoint_mask"][truncated].any()
    policy.nie.requires_grad_(False)  # a frozen engine: L_NIE trains nothing, so no targets are made
    assert collect_rollout(policy, envs, carry, 2)[0].nie_target is None
    assert not zoo.build("rgbd_k", "obsnav", RES).learns_nie  # RGB-D-K: the NIE network, trained by PPO alone
    envs.close()


def test_gru_state_resets_at_episode_starts():
    torch.manual_seed(0)
    policy = zoo.build("rgbd", "obsnav", RES).eval()
    T, B = 6, 2
    obs = {
        "rgb": torch.randint(0, 255, (T * B, RES, RES, 3), dtype=torch.uint8),
        "depth": torch.rand(T * B, RES, RES, 1),
        "goal": torch.rand(T * B, 2),
    }
    starts = torch.zeros(T, B)
    starts[3, 0] = 1.0  # env 0 starts a new episode at t = 3
    h0 = torch.randn(1, B, policy.config.hidden)
    with torch.no_grad():
        logits, _, _, _ = policy(obs, h0, starts)
        tail = {k: v.reshape(T, B, *v.shape[1:])[3:, :1].reshape(-1, *v.shape[1:]) for k, v in obs.items()}
        fresh, _, _, _ = policy(tail, torch.zeros(1, 1, policy.config.hidden), torch.zeros(3, 1))
    torch.testing.assert_close(logits.reshape(T, B, -1)[3:, 0], fresh, rtol=1e-5, atol=1e-5)
    # without the reset the outputs differ (the memory of h0 leaks through)
    with torch.no_grad():
        leaky, _, _, _ = policy(obs, h0, torch.zeros(T, B))
    assert not torch.allclose(leaky.reshape(T, B, -1)[3:, 0], fresh, atol=1e-4)


def test_gru_spans_match_a_step_by_step_loop():
    """The GRU runs once per span between episode starts; outputs and gradients equal a per-step loop."""
    torch.manual_seed(0)
    policy = zoo.build("rgbd", "obsnav", RES)
    T, B, F_ = 12, 3, policy.gru.input_size
    x = torch.randn(T, B, F_)
    h0 = torch.randn(1, B, policy.config.hidden)
    starts = torch.zeros(T, B)
    starts[0, 1] = starts[4, 0] = starts[4, 2] = starts[9, 1] = 1.0

    def step_by_step():
        state, outs = h0, []
        for k in range(T):
            state = state * (1.0 - starts[k]).view(1, -1, 1)
            out, state = policy.gru(x[k : k + 1], state)
            outs.append(out)
        return torch.cat(outs), state

    results = []
    for run in (step_by_step, lambda: policy.recurrent(x, h0, starts)):
        policy.zero_grad()
        out, last = run()
        (out.square().sum() + last.sum()).backward()
        results.append((out.detach(), last.detach(), policy.gru.weight_hh_l0.grad.clone()))
    for a, b in zip(*results):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-5)


def test_the_training_gru_gives_nn_grus_outputs_and_gradients():
    """nie_models.gru's sequence GRU (used with gradients on) against nn.GRU itself: the same outputs
    over a whole sequence, and the same gradients of the input, the state and every weight."""
    from nie_models.gru import gru_sequence

    torch.manual_seed(0)
    gru = torch.nn.GRU(24, 16)
    x = torch.randn(9, 3, 24, requires_grad=True)
    h0 = torch.randn(1, 3, 16, requires_grad=True)
    starts = torch.zeros(9, 3)  # no resets: nn.GRU alone is the reference
    results = []
    for run in (lambda: gru(x, h0), lambda: gru_sequence(gru, x, h0, starts)):
        gru.zero_grad()
        x.grad = h0.grad = None
        out, last = run()
        (out.square().sum() + (last * 3).sum()).backward()
        results.append([out, last, x.grad, h0.grad, *(p.grad for p in gru.parameters())])
    for a, b in zip(*results):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)


def test_rl_train_and_eval_end_to_end(tmp_path, obsnav_episodes):
    from rl.episode_file import write

    eps_dir = tmp_path / "episodes"
    write(eps_dir, "train", obsnav_episodes, {})
    write(eps_dir, "test", obsnav_episodes[:2], {"split": "test"})
    # a (tiny, untrained) pretrained engine for +nie=pretrained
    from train_nie.module import NIEPretraining

    nie_path = tmp_path / "nie.pt"
    torch.save(NIEPretraining(RES).export(), nie_path)
    # and another engine of the dynamics benchmark: the zoo loads any of them by its file
    relational_path = tmp_path / "relational.pt"
    torch.save(NIEPretraining(RES, {"predictor": "relational", "use_visual": False}).export(), relational_path)
    common = [
        f"episodes={eps_dir / 'train.jsonl'}",
        f"resolution={RES}",
        "total_steps=60",
        "num_envs=2",
        "vector=sync",
        "ppo.rollout=15",
        "progress=false",
    ]
    engines = [
        (["+nie=pretrained", f"nie.checkpoint={p}"], name)
        for p, name in ((nie_path, "nie"), (relational_path, "relational"))
    ]
    for extra, name in (([], "ppo"), *engines):
        out = tmp_path / name
        r = run_module("rl.train", *common, *extra, f"out={out}")
        assert r.returncode == 0, r.stderr[-3000:]
        for f in ("policy.pt", "checkpoint.pt", "metrics.csv", "training_curves.png"):
            assert (out / f).exists(), (name, f)
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "rl.eval",
                f"run={out}",
                f"episodes={eps_dir / 'test.jsonl'}",
                "count=2",
                "videos=1",
                "max_episode_steps=20",
            ],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert r.returncode == 0, r.stderr[-3000:]
        result = json.loads((out / "eval_test.json").read_text())
        assert result["overall"]["episodes"] == 2 and set(result["per_scene"]) == {"bedroom_02"}
        assert 0 <= result["overall"]["spl"] <= result["overall"]["success"] <= 1
        assert len(list((out / "videos").glob("*.mp4"))) == 1
    from rl import checkpoint

    final, resumable = (checkpoint.load(tmp_path / "nie" / f) for f in ("policy.pt", "checkpoint.pt"))
    assert final["policy_config"]["nie"] and final["config"]["nie"]["freeze"] is True
    assert final.keys() | {"training"} == resumable.keys() and "training" not in final  # one format
    assert final["policy_config"] == resumable["policy_config"]
    relational = checkpoint.load(tmp_path / "relational" / "policy.pt")["policy_config"]["nie_config"]
    assert relational["predictor"] == "relational" and relational["use_visual"] is False


def test_training_resumes_from_its_checkpoint(tmp_path, obsnav_episodes, capsys):
    from omegaconf import OmegaConf

    from cli import compose
    from rl.episode_file import write
    from rl.train import train

    write(tmp_path / "eps", "train", obsnav_episodes, {})
    base = [
        "vector=sync",
        "num_envs=2",
        "ppo.rollout=10",
        f"resolution={RES}",
        "progress=false",
        f"episodes={tmp_path / 'eps' / 'train.jsonl'}",
        f"out={tmp_path / 'run'}",
        "checkpoint_every=1",
    ]
    cfg = OmegaConf.to_container(compose("rl_train", [*base, "total_steps=20"]), resolve=True)
    train(cfg)
    first = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=False)["training"]
    assert first["update"] == 1 and first["global_step"] == 20
    cfg = OmegaConf.to_container(compose("rl_train", [*base, "total_steps=40"]), resolve=True)
    train(cfg)
    assert "resumed" in capsys.readouterr().out
    second = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=False)["training"]
    assert second["update"] == 2 and second["global_step"] == 40
    rows = list(csv.DictReader(open(tmp_path / "run" / "metrics.csv")))
    assert [r["update"] for r in rows] == ["1", "2"]  # one row per update, none repeated
    for r in rows:  # the update's wall time splits into env wait and learner time
        env_s, learner_s = float(r["env_s"]), float(r["learner_s"])
        assert env_s > 0 and learner_s > 0
        assert 20 / (env_s + learner_s) == pytest.approx(float(r["steps_per_s"]), rel=0.05)


def test_zoo_lists_every_model_and_report_builds_the_tables(tmp_path, capsys):
    from nie_models.zoo import main, model_names
    from report.tables import gather, write_tables

    assert main() == 0
    listing = capsys.readouterr().out
    assert (
        model_names()[:2] == ["rgbd", "rgbd_s"] and len(model_names()) == 10
    )  # the paper's 8 and the two diagnosis variants
    assert all(name in listing for name in model_names())
    for name in model_names():  # every zoo model builds and runs a step
        policy = zoo.build(name, "objplace", RES)
        obs = {
            "rgb": torch.zeros(2, RES, RES, 3, dtype=torch.uint8),
            "depth": torch.ones(2, RES, RES, 1),
            "goal": torch.ones(2, 2),
            "category": torch.tensor([1, 3]),
            "segmentation": torch.zeros(2, RES, RES, dtype=torch.uint8),
            "keypoints": torch.zeros(2, 20, 8, 3),
            "keypoint_mask": torch.zeros(2, 20, dtype=torch.int8),
        }
        logits, values, _, _ = policy(obs, policy.initial_state(2), torch.ones(1, 2))
        assert logits.shape == (2, 10) and values.shape == (2,)

    from omegaconf import OmegaConf

    from cli import compose

    def made(overrides: list[str]) -> dict:  # what rl.eval records of the run it tested
        config = OmegaConf.to_container(compose("rl_train", overrides), resolve=True)
        return {k: config[k] for k in ("model", "nie", "task", "init_from")}

    runs = (("rgbd", [], 0.25), ("nie", ["+nie=pretrained"], 0.5), ("cpca", ["model=cpca", "task=objplace"], 0.0))
    for run, overrides, sr in runs:
        (tmp_path / run).mkdir()  # (the folder's name says nothing: the file says what it is)
        (tmp_path / run / "eval_test.json").write_text(
            json.dumps(
                {"overall": {"success": sr, "fdt": 1.5, "spl": sr / 2, "episodes": 4}, "config": made(overrides)}
            )
        )
    text = write_tables(gather(tmp_path, "test"), tmp_path / "report", "test")
    assert "| PPO | 25.0 | 1.500 | 12.5 | 1 |" in text and "NIE (pretrained, frozen)" in text and "CPC|A" in text
    assert (tmp_path / "report" / "table_test.csv").exists()
    # a second seed's folder: means over the two runs, each run's SR in brackets
    seed1 = tmp_path / "seed1" / "rgbd"
    seed1.mkdir(parents=True)
    seed1.joinpath("eval_test.json").write_text(
        json.dumps({"overall": {"success": 0.75, "fdt": 0.5, "spl": 0.5}, "config": made([])})
    )
    text = write_tables(gather([tmp_path, tmp_path / "seed1"], "test"), tmp_path / "report2", "test")
    assert "| PPO | 50.0 (25 / 75) | 1.000 | 31.2 | 2 |" in text


def test_a_frozen_engine_gives_the_same_features_from_the_rollout_cache():
    torch.manual_seed(0)
    policy = zoo.build("nie", "obsnav", RES, nie_separate_encoder=True)
    policy.nie.requires_grad_(False)
    policy.nie_encoder.requires_grad_(False)
    assert policy.nie_frozen
    obs = {
        "rgb": torch.randint(0, 255, (3, RES, RES, 3), dtype=torch.uint8),
        "depth": torch.rand(3, RES, RES, 1),
        "goal": torch.rand(3, 2),
        "keypoints": torch.randn(3, 20, 8, 3),
        "keypoint_mask": (torch.rand(3, 20) > 0.5).to(torch.int8),
    }
    fresh, aux = policy.features(obs)
    cached, _ = policy.features(obs, nie_features=aux["nie_summary"])
    torch.testing.assert_close(fresh, cached, rtol=0, atol=0)
    policy.nie.requires_grad_(True)  # a trained engine never uses the cache
    assert not policy.nie_frozen


def test_torchrun_decentralised_ppo_keeps_one_model(tmp_path, obsnav_episodes):
    """Two ranks over gloo: gradients averaged, one set of outputs, and rl.train's own
    end-of-run check that every rank holds rank 0's weights passes."""
    from rl.episode_file import write

    write(tmp_path / "eps", "train", obsnav_episodes, {})
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2", "-m", "rl.train"]
    cmd += [f"episodes={tmp_path / 'eps' / 'train.jsonl'}", f"out={tmp_path / 'run'}", f"resolution={RES}"]
    cmd += [
        "vector=sync",
        "num_envs=1",
        "ppo.num_minibatches=1",
        "ppo.rollout=10",
        "total_steps=40",
        "max_episode_steps=20",
    ]
    cmd += ["progress=false", "torch_threads=1"]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    rows = list(csv.DictReader(open(tmp_path / "run" / "metrics.csv")))
    assert [r["global_step"] for r in rows] == ["20", "40"]  # 2 ranks x 1 env x 10 steps per update, one writer
    assert (tmp_path / "run" / "policy.pt").exists()


def test_metrics_with_other_columns_are_kept_aside_not_appended_to(tmp_path):
    from rl.run_log import METRICS_COLUMNS, open_metrics

    old = tmp_path / "metrics.csv"
    old.write_text("update,global_step,steps_per_s\n1,120,99.0\n")
    f, writer = open_metrics(old)
    writer.writerow(range(len(METRICS_COLUMNS)))
    f.close()
    assert (tmp_path / "metrics.old-columns.csv").read_text() == "update,global_step,steps_per_s\n1,120,99.0\n"
    rows = list(csv.DictReader(open(old)))
    assert list(rows[0]) == METRICS_COLUMNS and len(rows) == 1
    f, writer = open_metrics(old, resumed_at=0)  # resuming with the same columns: appended to, no second header
    writer.writerow(range(len(METRICS_COLUMNS)))
    f.close()
    assert len(list(csv.DictReader(open(old)))) == 2

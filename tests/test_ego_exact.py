"""NIE (ego-exact): the camera's motion computed, not learnt (nie_models.ego, NIEConfig.ego_exact).

Navigation steps are exact by construction, a refused MoveAhead is the learnt correction, the variant
trains with train_nie, loads into an RL policy and rolls out imagined steps for a planner."""

import math

import lightning as L
import numpy as np
import pytest
import torch
from conftest import TINY_RES, block, room

from nie_models import ego
from nie_models.imagine import imagine, predict_after
from nie_models.keypoints import rigid_inverse
from nie_models.nie import NUM_ACTIONS, NeuralInteractionEngine, NIEConfig
from sim.actions import NAVIGATION_ACTIONS, PUSH_DIRECTIONS, Action
from sim.camera import camera_pose
from sim.config import WorldConfig
from sim.world import World

PITCHES = (-30.0, 0.0, 30.0, 60.0)
NAVIGATION = [int(a) for a in (*NAVIGATION_ACTIONS, Action.End)]


@pytest.fixture(autouse=True)
def one_thread():
    """Small tensors: one thread is faster than two fighting over a shared machine's cores."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def randomised(engine: NeuralInteractionEngine, seed=1) -> NeuralInteractionEngine:
    """Every weight random (trained engines are not static), the refusal head's bias kept aside."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in engine.parameters():
            p.copy_(0.1 * torch.randn(p.shape, generator=g))
    return engine


def set_refusal(engine: NeuralInteractionEngine, logit: float) -> None:
    """Make the refusal head answer ``logit`` whatever it sees."""
    with torch.no_grad():
        engine.refusal.mlp[-1].weight.zero_()
        engine.refusal.mlp[-1].bias.fill_(logit)


def corridor_episode():
    """An ObsNav episode with a box in a corridor (as tests/test_rl_nie_inputs.py's)."""
    from rl.tasks import EpisodeSpec

    corridor = room("corridor", width=4.0, depth=2.0, furniture=[block(1.5, 0.0, 2.0, 1.25)])
    box = (("Box", 1, 1.75, 1.625, 0),)
    return EpisodeSpec("obsnav", "corridor-box", corridor, "train", 0, (0.625, 1.625, 0.0), (3.625, 0.375), box)


def scene_inputs(b=8, seed=0):
    """Keypoints in front of the camera, some slots observed, cameras at every pitch and random yaws."""
    g = torch.Generator().manual_seed(seed)
    kp = torch.randn(b, 20, 8, 3, generator=g) * 0.3 + torch.tensor([0.0, 0.5, 1.5])
    mask = torch.rand(b, 20, generator=g) > 0.6
    mask[:, 0] = True
    pitch = torch.tensor([PITCHES[i % len(PITCHES)] for i in range(b)])
    yaw = torch.randint(0, 4, (b,), generator=g) * 90.0
    poses = torch.stack(
        [
            torch.from_numpy(camera_pose(float(x), float(y), math.radians(w), math.radians(h), 1.5))
            for x, y, w, h in zip(torch.rand(b, generator=g) * 3, torch.rand(b, generator=g) * 3, yaw, pitch)
        ]
    )
    return kp * mask[..., None, None], mask, torch.randn(b, 512, generator=g), poses


def test_the_commanded_motion_is_the_worlds_at_every_pitch_and_a_blocked_move_leaves_the_camera():
    """commanded_motion(pitch) is camera_after⁻¹ camera_before of the world's own steps (pybullet)."""
    cfg = WorldConfig()
    cfg.camera.resolution = 16
    with World(cfg) as w:
        w.load_scene(room("open", width=4.0, depth=4.0, furniture=[block(3.0, 0.0, 4.0, 4.0)]))
        for pitch in PITCHES:
            for yaw in (0.0, 90.0, 180.0, 270.0):
                for action in (*NAVIGATION_ACTIONS, Action.End, Action.PushAhead):
                    w.place_agent(1.625, 1.875, math.radians(yaw), math.radians(pitch))
                    before = torch.from_numpy(w.camera_pose)[None]
                    w.step(action)
                    truth = rigid_inverse(torch.from_numpy(w.camera_pose)[None]) @ before
                    computed = ego.commanded_motion(ego.horizon_of(before))[:, int(action)]
                    torch.testing.assert_close(computed, truth, rtol=0, atol=1e-12)
                    after = ego.camera_after(before, torch.tensor([int(action)]))
                    torch.testing.assert_close(after, torch.from_numpy(w.camera_pose)[None], rtol=0, atol=1e-12)
        w.place_agent(2.625, 1.875, 0.0, math.radians(30.0))  # facing the block: the next cell is blocked
        before = w.camera_pose
        assert not w.step(Action.MoveAhead).success
        np.testing.assert_array_equal(w.camera_pose, before)  # what the refusal head has to learn


@pytest.mark.parametrize("predictor", ["affine", "rigid"])
def test_navigation_steps_are_the_analytic_transform_to_float_precision(predictor):
    kp, mask, visual, poses = scene_inputs()
    engine = randomised(NeuralInteractionEngine(NIEConfig(predictor=predictor, ego_exact=True)))
    motion = ego.commanded_motion(ego.horizon_of(poses))  # B,A,4,4 float64
    expected = ego.apply(motion[:, None, :, None], kp.double()[:, :, None])  # B,C,A,K,3
    observed = mask[:, :, None].expand(-1, -1, NUM_ACTIONS)
    for logit, ahead in ((-5.0, expected[:, :, 0]), (5.0, kp.double())):  # the move succeeds / is refused
        set_refusal(engine, logit)
        predicted = engine.predict(kp, mask, visual, poses)
        for a in NAVIGATION:
            want = ahead if a == int(Action.MoveAhead) else expected[:, :, a]
            got = predicted[:, :, a]
            torch.testing.assert_close(got[mask].double(), want[mask], rtol=0, atol=2e-6)
        assert (predicted[~observed] == 0).all()
    # pushes: the camera does not move, the learnt object motion does (and differs from "nothing moves")
    pushes = [int(a) for a in PUSH_DIRECTIONS]
    assert (predicted[:, :, pushes] - kp[:, :, None]).abs()[mask].max() > 1e-3


def test_the_refusal_head_learns_a_blocked_move_and_then_predicts_that_the_camera_did_not_move():
    kp, mask, visual, poses = scene_inputs(b=16)
    engine = NeuralInteractionEngine(NIEConfig(ego_exact=True))
    blocked = visual[:, 0] > 0  # what the image shows (here: one feature)
    horizon = ego.horizon_of(poses)
    levelled = torch.einsum("bij,bckj->bcki", ego.levelling(horizon).float(), kp)
    opt = torch.optim.Adam(engine.refusal.parameters(), lr=1e-2)
    for _ in range(60):
        logit = engine.refusal(levelled, mask, visual, horizon)  # what ego_outputs asks it
        loss = torch.nn.functional.binary_cross_entropy_with_logits(logit, blocked.float())
        opt.zero_grad()
        loss.backward()
        opt.step()
    ahead = int(Action.MoveAhead)
    predicted = engine.predict(kp, mask, visual, poses)[:, :, ahead]
    moved = ego.apply(ego.commanded_motion(ego.horizon_of(poses))[:, None, ahead, None], kp.double())
    for row in range(len(kp)):
        want = kp[row].double() if blocked[row] else moved[row]
        torch.testing.assert_close(predicted[row][mask[row]].double(), want[mask[row]], rtol=0, atol=2e-6)
    # for a planner: the refused move leaves the camera where it was
    action = torch.full((len(kp),), ahead)
    _, after = predict_after(engine, kp, mask, action, visual, poses)
    torch.testing.assert_close(after[blocked], poses[blocked])
    assert ((after[~blocked] - poses[~blocked]).abs().amax(dim=(1, 2)) > 0.2).all()


def test_the_other_engines_ignore_the_camera_and_compute_what_they_did():
    kp, mask, visual, poses = scene_inputs()
    for config in (NIEConfig(), NIEConfig(predictor="rigid", use_visual=False)):
        engine = randomised(NeuralInteractionEngine(config))
        without = engine(kp, mask, visual)
        with_camera = engine(kp, mask, visual, poses)
        for a, b in zip(without, with_camera):
            assert torch.equal(a, b)
        assert not engine.needs_camera
    with pytest.raises(ValueError, match="camera_pose"):
        NeuralInteractionEngine(NIEConfig(ego_exact=True)).predict(kp, mask, visual)


def test_imagined_steps_follow_the_camera_and_come_back_after_a_turn_and_its_inverse():
    kp, mask, visual, poses = scene_inputs()
    engine = randomised(NeuralInteractionEngine(NIEConfig(ego_exact=True)))
    set_refusal(engine, -5.0)
    actions = torch.tensor([[int(Action.RotateLeft), int(Action.MoveAhead), int(Action.RotateRight)]] * len(kp))
    points, cameras = imagine(engine, kp, mask, actions, visual, poses)
    assert points.shape == (len(kp), 3, 20, 8, 3) and cameras.shape == (len(kp), 3, 4, 4)
    # every step is a still-world transform: world coordinates of the keypoints never change
    world = ego.apply(poses[:, None, None], kp.double())
    for t in range(3):
        seen = ego.apply(cameras[:, t, None, None], points[:, t].double())
        torch.testing.assert_close(seen[mask], world[mask], rtol=0, atol=1e-5)
    # an engine without the camera input still rolls out (camera poses then unknown)
    plain = NeuralInteractionEngine(NIEConfig(use_visual=False))
    points, cameras = imagine(plain, kp, mask, actions)
    assert cameras is None and torch.equal(points[:, -1], kp)  # a fresh engine: nothing moves


def test_the_variant_trains_with_train_nie_and_lowers_its_loss(tiny_dataset):
    from data.dataset import TransitionDataModule
    from train_nie.module import NIEPretraining

    L.seed_everything(0)
    dm = TransitionDataModule(tiny_dataset, batch_size=32, num_workers=0)
    dm.setup()
    model = NIEPretraining(TINY_RES, {"ego_exact": True}, lr=3e-3)
    trainer = L.Trainer(
        max_epochs=2, logger=False, enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False
    )
    before = trainer.validate(model, dm, verbose=False)[0]
    # at the start it is ego-motion only where the camera moves as commanded: below static already
    assert before["val/l1"] < before["val/static"]
    trainer.fit(model, dm)
    after = trainer.validate(model, dm, verbose=False)[0]
    assert after["val/all_slots"] < 0.9 * before["val/all_slots"] and after["val/l1"] < before["val/l1"]


def test_the_frozen_variant_loads_into_an_rl_policy_and_runs_env_steps(tmp_path):
    import gymnasium as gym

    from nie_models.zoo import make_policy
    from rl.env import InteractiveNavEnv
    from rl.nie_inputs import engine_inputs
    from rl.rollout import collect_rollout, observe, reset
    from train_nie.module import NIEPretraining

    path = tmp_path / "ego_exact.pt"
    torch.save(NIEPretraining(TINY_RES, {"ego_exact": True}).export(), path)
    policy = make_policy("nie", "obsnav", TINY_RES, {"checkpoint": str(path), "freeze": True})
    assert policy.nie.needs_camera and policy.nie_frozen and "camera_pose" in policy.input_keys
    envs = gym.vector.SyncVectorEnv(
        [lambda: InteractiveNavEnv("obsnav", [corridor_episode()], resolution=TINY_RES, keypoints=True)] * 2,
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
    )
    carry = reset(envs, 0, policy, torch.device("cpu"))
    rollout, carry, _, _ = collect_rollout(policy, envs, carry, steps=4)
    assert rollout.obs["camera_pose"].shape == (4, 2, 4, 4) and torch.isfinite(rollout.nie_features).all()
    # what a planner calls on the current observation: the keypoints after an action
    inputs = engine_inputs(carry.obs, policy.nie_encoder)
    after, camera = predict_after(policy.nie, **inputs, action=torch.tensor([int(Action.RotateLeft)] * 2))
    assert after.shape == (2, 20, 8, 3) and camera.shape == (2, 4, 4)
    obs = observe(envs.step(np.array([int(Action.RotateLeft)] * 2))[0], torch.device("cpu"), True)
    torch.testing.assert_close(camera, obs["camera_pose"])
    envs.close()


def test_the_variant_trains_jointly_in_rl_from_scratch():
    """+nie=scratch model.nie_config.ego_exact=true: L_NIE reaches the engine through a PPO update."""
    import gymnasium as gym

    from nie_models.policy import ActorCritic
    from nie_models.zoo import model_config
    from rl.env import InteractiveNavEnv
    from rl.ppo import PPOConfig, advantages, losses, minibatch
    from rl.rollout import collect_rollout, reset

    config = model_config("nie", "obsnav", TINY_RES)
    config.nie_config.ego_exact = True
    policy = ActorCritic(config)
    assert policy.learns_nie and "camera_pose" in policy.input_keys
    envs = gym.vector.SyncVectorEnv(
        [lambda: InteractiveNavEnv("obsnav", [corridor_episode()], resolution=TINY_RES, keypoints=True)] * 2,
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
    )
    carry = reset(envs, 0, policy, torch.device("cpu"))
    rollout, _, _, _ = collect_rollout(policy, envs, carry, steps=4)
    cfg = PPOConfig()
    advantages(rollout, cfg)
    out = losses(policy, minibatch(rollout, torch.arange(2)), cfg)
    assert torch.isfinite(out["nie"])
    out["total"].backward()
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in policy.nie.parameters())
    envs.close()

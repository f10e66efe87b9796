"""The dynamics benchmark's models (nie_models.predictors), its pose error and its records."""

import json
import math
from pathlib import Path

import lightning as L
import pytest
import torch
from conftest import TINY_RES as RES

from cli import compose, generated_block
from nie_models.nie import NUM_ACTIONS, NeuralInteractionEngine, NIEConfig
from train_nie.module import NIEPretraining
from train_nie.pose_error import pose_errors

ROOT = Path(__file__).resolve().parents[1]
PREDICTORS = ["affine", "displacement", "rigid", "relational"]


def inputs(b=4, seed=0):
    g = torch.Generator().manual_seed(seed)
    kp = torch.randn(b, 20, 8, 3, generator=g)
    mask = torch.rand(b, 20, generator=g) > 0.5
    mask[:, :2] = True  # slots 0 and 1 observed in every sample
    mask[:, 2] = False  # slot 2 never
    return kp * mask[..., None, None], mask, torch.randn(b, 512, generator=g)


def randomised(engine: NeuralInteractionEngine, seed=1) -> NeuralInteractionEngine:
    """Every weight random, the zeroed output layers too (trained engines are not static)."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in engine.parameters():
            p.copy_(0.1 * torch.randn(p.shape, generator=g))
    return engine


@pytest.mark.parametrize("use_visual", [True, False])
@pytest.mark.parametrize("predictor", PREDICTORS)
def test_every_predictor_starts_as_the_static_one_for_every_action(predictor, use_visual):
    kp, mask, visual = inputs()
    engine = NeuralInteractionEngine(NIEConfig(predictor=predictor, use_visual=use_visual))
    predicted, features = engine(kp, mask, visual)
    assert predicted.shape == (4, 20, NUM_ACTIONS, 8, 3) and features.shape == (4, engine.out_dim)
    torch.testing.assert_close(predicted, kp[:, :, None].expand_as(predicted), atol=1e-6, rtol=0)


def test_an_unknown_predictor_is_refused_with_the_valid_names():
    with pytest.raises(ValueError, match="valid: affine, displacement, rigid, relational"):
        NeuralInteractionEngine(NIEConfig(predictor="kinet"))


def test_the_affine_engine_keeps_its_weights_names_and_seeded_initialisation():
    """Checkpoints made before there were other predictors load, and a seed gives the same engine."""
    torch.manual_seed(0)
    engine = NeuralInteractionEngine(NIEConfig())
    assert engine.head is None
    assert [k for k in engine.state_dict()][:4] == [
        "keypoint_embed.0.weight",
        "keypoint_embed.0.bias",
        "keypoint_embed.2.weight",
        "keypoint_embed.2.bias",
    ]
    torch.manual_seed(0)
    first = torch.nn.Linear(24, 32).weight  # the first module made, before the change too
    torch.testing.assert_close(engine.keypoint_embed[0].weight, first)


def test_the_rigid_predictor_moves_each_slot_rigidly():
    kp, mask, _ = inputs()
    engine = randomised(NeuralInteractionEngine(NIEConfig(predictor="rigid", use_visual=False)))
    predicted = engine.predict(kp, mask)
    observed = mask[:, :, None].expand(-1, -1, NUM_ACTIONS)
    before = torch.cdist(kp, kp)[:, :, None].expand(-1, -1, NUM_ACTIONS, -1, -1)
    after = torch.cdist(predicted.flatten(0, 2), predicted.flatten(0, 2)).unflatten(0, predicted.shape[:3])
    torch.testing.assert_close(after[observed], before[observed], atol=1e-4, rtol=1e-4)
    assert (predicted - kp[:, :, None]).abs()[observed].max() > 1e-2  # and it does move them


def test_relational_messages_come_from_the_other_observed_slots_only():
    kp, mask, _ = inputs()
    engine = randomised(NeuralInteractionEngine(NIEConfig(predictor="relational", use_visual=False)))
    base = engine.predict(kp, mask)
    hidden = kp.clone()
    hidden[:, 2] += 5.0  # an unobserved slot's (zeroed) keypoints: nobody hears them
    torch.testing.assert_close(engine.predict(hidden, mask), base)
    moved = kp.clone()
    moved[:, 1] += 0.5  # an observed neighbour moves: slot 0's prediction changes
    assert (engine.predict(moved, mask)[:, 0] - base[:, 0]).abs().max() > 1e-4
    lonely = mask.clone()
    lonely[:, 1:] = False  # alone, a slot's prediction depends on its own keypoints only
    alone = engine.predict(kp * lonely[..., None, None], lonely)[:, 0]
    torch.testing.assert_close(engine.predict(moved * lonely[..., None, None], lonely)[:, 0], alone)


def rotation_z(deg: float) -> torch.Tensor:
    a = math.radians(deg)
    return torch.tensor([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0.0, 0.0, 1.0]])


def test_pose_errors_recover_a_known_motion():
    g = torch.Generator().manual_seed(0)
    before = torch.randn(3, 8, 3, generator=g) * 0.2 + torch.tensor([0.0, 0.0, 2.0])
    truth = before @ rotation_z(10.0).T + torch.tensor([0.05, 0.0, 0.0])
    exact = pose_errors(before, truth, truth)
    assert exact["cm"].abs().max() < 1e-4 and exact["deg"].abs().max() < 1e-3
    still = pose_errors(before, before, truth)  # predicting no motion: the motion's size is the error
    centroid_shift = 100 * (truth.mean(1) - before.mean(1)).norm(dim=-1)
    torch.testing.assert_close(still["cm"], centroid_shift)
    torch.testing.assert_close(still["deg"], torch.full((3,), 10.0), atol=1e-3, rtol=0)
    line = before.clone()
    line[:, :, 1:] = 0.0  # collinear keypoints fix no rotation: NaN, the translation still counts
    assert pose_errors(line, line, line)["deg"].isnan().all()


@pytest.mark.parametrize("predictor", ["displacement", "rigid", "relational"])
def test_each_predictor_trains_a_few_steps_and_lowers_its_loss(tiny_dataset, predictor):
    L.seed_everything(0)
    from data.dataset import TransitionDataModule

    dm = TransitionDataModule(tiny_dataset, batch_size=32, num_workers=0)
    dm.setup()
    model = NIEPretraining(RES, {"predictor": predictor, "use_visual": predictor != "rigid"}, lr=3e-3)
    trainer = L.Trainer(max_epochs=4, logger=False, enable_checkpointing=False, enable_progress_bar=False)
    before = trainer.validate(model, dm, verbose=False)[0]
    assert before["val/loss"] == pytest.approx(before["val/static"], rel=1e-5)  # starts static
    trainer.fit(model, dm)
    after = trainer.validate(model, dm, verbose=False)[0]
    assert after["val/loss"] < 0.9 * before["val/loss"]


def test_the_benchmark_records_every_figure_and_the_leaderboard_comes_from_the_records(tiny_dataset, tmp_path):
    from train_nie import leaderboard
    from train_nie.benchmark import run_benchmark

    out, runs = tmp_path / "results", tmp_path / "runs"
    overrides = [f"data={tiny_dataset}", f"out={out}", f"runs={runs}", "only=[rigid]", "rollout_steps=3"]
    overrides += ['train=["max_epochs=1","trainer.enable_progress_bar=false"]']
    cfg = compose("dynamics_benchmark", overrides)
    from omegaconf import OmegaConf

    cfg = OmegaConf.to_container(cfg, resolve=True)
    records = run_benchmark(cfg)
    assert [p.name for p in records] == ["rigid.json"]
    record = json.loads(records[0].read_text())
    assert record["nie_config"]["predictor"] == "rigid" and record["train_seconds"] > 0
    assert record["platform"]["torch_cpu_capability"]  # where it was made
    assert record["train_overrides"][-2:] == ["nie.predictor=rigid", "nie.use_visual=false"]
    for split in ("val", "test"):
        figures = record["splits"][split]
        one, pose = figures["one_step"], figures["pose"]["all"]
        # every push whose object was seen counts once, in the L1 and in the pose error
        assert pose["model"]["pushes"] == one["push"]["slots"] > 0
        assert pose["static"]["cm"] > 0 and 0 < pose["model"]["rotations"] <= pose["model"]["pushes"]
        assert one["navigation"]["egomotion"] < 1e-5  # ego-motion is exact on navigation
        assert sorted(figures["rollout"]["k"]) == ["1", "2", "3"]
        k1 = figures["rollout"]["k"]["1"]
        assert k1["static"] >= k1["egomotion"]
    assert (out / "open_loop.png").stat().st_size > 0
    text = (out / "README.md").read_text()
    assert text.endswith(leaderboard.tables(leaderboard.load_records(out)))
    assert "SE(3) pose predictor" in text and "ego-motion only" in text
    # a second call finds the record and scores nothing again
    before = records[0].read_text()
    run_benchmark(cfg)
    assert records[0].read_text() == before
    with pytest.raises(ValueError, match="not on the leaderboard; valid: nie, nie_no_vo"):
        run_benchmark(cfg | {"only": ["kinet"]})


BENCHMARKS = sorted(p for p in (ROOT / "results").glob("dynamics_*") if p.is_dir())


@pytest.mark.parametrize("folder", BENCHMARKS, ids=[f.name for f in BENCHMARKS])
def test_committed_leaderboards_are_what_their_records_give(folder):
    from train_nie import leaderboard

    text = leaderboard.tables(leaderboard.load_records(folder))
    assert (folder / "README.md").read_text().endswith(text), "rerun: python -m train_nie.benchmark report_only=true"
    readme = (ROOT / "docs" / "nie.md").read_text()
    assert generated_block(readme, f"train_nie.benchmark results/{folder.name}") == text, "docs/nie.md is stale"

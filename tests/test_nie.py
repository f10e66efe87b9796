import json
from pathlib import Path

import lightning as L
import pytest
import torch
from conftest import TINY_RES as RES
from conftest import run_module

from data.dataset import TransitionDataModule, TransitionDataset
from nie_models.nie import NUM_ACTIONS, NeuralInteractionEngine, NIEConfig, nie_loss
from train_nie.eval import evaluate
from train_nie.module import NIEPretraining

ROOT = Path(__file__).resolve().parents[1]


def random_inputs(b=3, seed=0):
    g = torch.Generator().manual_seed(seed)
    kp = torch.randn(b, 20, 8, 3, generator=g)
    mask = torch.rand(b, 20, generator=g) > 0.6
    return kp * mask[..., None, None], mask


def test_identity_initialised_nie_is_the_static_predictor():
    kp, mask = random_inputs()
    for use_visual in (True, False):
        nie = NeuralInteractionEngine(NIEConfig(use_visual=use_visual))
        visual = torch.randn(3, 512) if use_visual else None
        predicted, features = nie(kp, mask, visual)
        assert predicted.shape == (3, 20, NUM_ACTIONS, 8, 3) and features.shape == (3, 640)
        torch.testing.assert_close(predicted, kp[:, :, None].expand_as(predicted), rtol=0, atol=0)


def test_split_first_layer_equals_the_affine_mlp_on_concatenated_inputs():
    """predict() applies the first layer part by part; it must equal the MLP on [visual|kp|cat|act] rows."""
    torch.manual_seed(0)
    kp, mask = random_inputs()
    for use_visual in (True, False):
        nie = NeuralInteractionEngine(NIEConfig(use_visual=use_visual))
        torch.nn.init.normal_(nie.affine[-1].weight, std=0.1)  # away from the identity start
        visual = torch.randn(3, 512) if use_visual else None
        b, c, a = 3, 20, NUM_ACTIONS
        rows = [
            nie.keypoint_embed(kp.reshape(b, c, -1))[:, :, None].expand(-1, -1, a, -1),
            nie.category_embed.weight[None, :, None].expand(b, -1, a, -1),
            nie.action_embed.weight[None, None].expand(b, c, -1, -1),
        ]
        if use_visual:
            rows.insert(0, visual[:, None, None].expand(-1, c, a, -1))
        m = nie.affine(torch.cat(rows, -1)).reshape(b, c, a, 3, 4)
        expected = torch.einsum("bcaij,bckj->bcaki", m[..., :3], kp) + m[..., 3][:, :, :, None]
        expected = expected * mask[:, :, None, None, None]
        torch.testing.assert_close(nie.predict(kp, mask.float(), visual), expected, rtol=1e-5, atol=1e-5)


def test_encode_equals_multihead_attention_over_all_slot_action_tokens():
    """encode() projects part by part and pools before the output projection; check it
    against nn.MultiheadAttention on the full (B*A, C, T) tokens, then averaging."""
    torch.manual_seed(0)
    kp, mask = random_inputs(b=4)
    mask[3] = False  # a scene with nothing in view
    nie = NeuralInteractionEngine(NIEConfig())
    torch.nn.init.normal_(nie.affine[-1].weight, std=0.1)
    predicted = nie.predict(kp, mask.float(), torch.randn(4, 512))
    b, c, a = 4, 20, NUM_ACTIONS
    s = nie.state_encoder(kp.mean(dim=2))
    s_a = nie.state_encoder(predicted.mean(dim=3))
    cat = nie.category_embed.weight.expand(b, -1, -1)
    tokens = torch.cat([s[:, :, None].expand(-1, -1, a, -1), s_a, cat[:, :, None].expand(-1, -1, a, -1)], -1)
    tokens = tokens.permute(0, 2, 1, 3).reshape(b * a, c, -1)
    observed = mask[:, None].expand(-1, a, -1).reshape(b * a, c)
    any_obs = observed.any(dim=1, keepdim=True)
    attended, _ = nie.attention(tokens, tokens, tokens, key_padding_mask=~(observed | ~any_obs), need_weights=False)
    w = observed.float()
    pooled = (attended * w[..., None]).sum(1) / w.sum(1, keepdim=True).clamp(min=1.0)
    expected = nie.summary(pooled).reshape(b, -1) * any_obs.reshape(b, a)[:, :1]
    got = nie.encode(kp, predicted, mask)
    torch.testing.assert_close(got, expected, rtol=1e-5, atol=1e-5)
    assert got[3].abs().sum() == 0 and got[:3].abs().sum() > 0


def test_unobserved_slots_take_no_part_and_their_inputs_change_nothing():
    """predict() and encode() work on the observed slots only (gathered): what an unobserved
    slot holds, even NaN, reaches neither the predictions nor the features nor the gradients."""
    torch.manual_seed(0)
    kp, mask = random_inputs(b=5)
    mask[4] = False  # a frame with nothing in view
    nie = NeuralInteractionEngine(NIEConfig())
    torch.nn.init.normal_(nie.affine[-1].weight, std=0.1)
    visual = torch.randn(5, 512)
    poisoned = kp.clone()
    poisoned[~mask] = float("nan")
    (p1, f1), (p2, f2) = nie(kp, mask, visual), nie(poisoned, mask, visual)
    torch.testing.assert_close(p1, p2, rtol=0, atol=0)
    torch.testing.assert_close(f1, f2, rtol=0, atol=0)
    assert p2[~mask].abs().sum() == 0 and f2[4].abs().sum() == 0 and f2[:4].abs().sum() > 0
    f2.sum().backward()
    assert all(torch.isfinite(p.grad).all() for p in nie.parameters() if p.grad is not None)


def test_loss_ignores_unobserved_objects_and_boundary_crossing_transitions():
    kp, mask = random_inputs(b=4)
    mask[:, 0] = True
    target = kp + 0.1
    action = torch.tensor([0, 1, 2, 3])
    predicted = kp[:, :, None].repeat(1, 1, NUM_ACTIONS, 1, 1).requires_grad_()
    loss, n = nie_loss(predicted, target, mask, action, torch.full((4,), -1))
    assert n == mask.sum() and loss.item() == pytest.approx(0.1, abs=1e-6)
    # huge errors on unobserved slots or on excluded transitions change nothing
    poisoned = target.clone()
    poisoned[~mask] += 100.0
    valid = torch.tensor([True, True, False, True])
    poisoned[2] += 100.0
    loss2, n2 = nie_loss(predicted, poisoned, mask, action, torch.full((4,), -1), valid)
    assert n2 == mask[valid].sum() and loss2.item() == pytest.approx(0.1, abs=1e-5)
    # and counting them would have shown
    loss3, _ = nie_loss(predicted, poisoned, mask, action, torch.full((4,), -1))
    assert loss3.item() > 10


def test_gradients_reach_only_the_executed_action_of_counted_objects():
    kp, mask = random_inputs(b=2)
    mask[:, 3] = True
    predicted = (kp[:, :, None].repeat(1, 1, NUM_ACTIONS, 1, 1) + 0.05).requires_grad_()
    action = torch.tensor([0, 6])  # a move, and a push of the category-3 object
    pushed = torch.tensor([-1, 3])
    loss, _ = nie_loss(predicted, kp, mask, action, pushed)
    loss.backward()
    reached = predicted.grad.abs().sum(dim=(3, 4)) > 0  # B, C, A
    expected = torch.zeros_like(reached)
    expected[0, mask[0], 0] = True
    expected[1, 3, 6] = True  # for a push only the pushed object's slot
    assert torch.equal(reached, expected)


def test_short_training_lowers_the_validation_loss_and_checkpoints_reload(tiny_dataset, tmp_path):
    L.seed_everything(0)
    dm = TransitionDataModule(tiny_dataset, batch_size=32, num_workers=0)
    dm.setup()
    model = NIEPretraining(RES, {}, lr=3e-3)
    trainer = L.Trainer(max_epochs=6, logger=False, enable_checkpointing=False, enable_progress_bar=False)
    before = trainer.validate(model, dm, verbose=False)[0]
    assert before["val/loss"] == pytest.approx(before["val/static"], rel=1e-5)  # identity init
    trainer.fit(model, dm)
    after = trainer.validate(model, dm, verbose=False)[0]
    assert after["val/loss"] < 0.8 * before["val/loss"]
    # an exported engine and a Lightning checkpoint both reload to the same outputs
    torch.save(model.export(), tmp_path / "nie.pt")
    trainer.save_checkpoint(tmp_path / "m.ckpt")
    val = TransitionDataset(tiny_dataset, "val")
    reference = evaluate(model, val, num_workers=0)
    for loaded in (
        NIEPretraining.from_export(tmp_path / "nie.pt"),
        NIEPretraining.load_from_checkpoint(tmp_path / "m.ckpt"),
    ):
        assert evaluate(loaded, val, num_workers=0) == reference
    per_category = {g: row for g, row in reference.items() if g.startswith("push: ")}
    assert per_category and sum(row["slots"] for row in per_category.values()) == reference["push"]["slots"]
    pushed = sum(row["nie"] * row["slots"] for row in per_category.values()) / reference["push"]["slots"]
    assert pushed == pytest.approx(reference["push"]["nie"], rel=1e-5)  # the categories split the push row


def test_train_nie_runs_end_to_end(tiny_dataset, tmp_path):
    out, export = tmp_path / "run", tmp_path / "exported" / "nie.pt"
    args = [f"data={tiny_dataset}", f"out={out}", f"export={export}", "max_epochs=2", "num_workers=0"]
    result = run_module("train_nie", *args, "trainer.enable_progress_bar=false")
    assert result.returncode == 0, result.stderr[-2000:]
    for f in (
        "nie.pt",
        "loss_curves.png",
        "keypoints.png",
        "checkpoints/best.ckpt",
        "checkpoints/last.ckpt",
        "logs/metrics.csv",
        "test_metrics.json",
    ):
        assert (out / f).exists(), f
    assert export.read_bytes() == (out / "nie.pt").read_bytes()
    metrics = json.loads((out / "test_metrics.json").read_text())
    assert {"test/loss", "test/static", "test/egomotion", "test/push/nie"} <= set(metrics)
    bad = run_module("train_nie", f"data={tmp_path / 'nope'}", f"out={tmp_path / 'bad'}", timeout=120)
    assert bad.returncode == 2 and "not a finished dataset" in bad.stderr


def test_learned_masks_score_the_slots_they_find(tiny_dataset, tmp_path):
    """A segmenter that finds nothing scores no slot and misses every one; one that sees a single
    category everywhere makes slots up, found ones counted apart."""
    from conftest import constant_segmenter

    from nie_models.segmenter import load_segmenter
    from sim.catalog import CATEGORIES

    model = NIEPretraining(RES, {}, lr=3e-3)
    val = TransitionDataset(tiny_dataset, "val")
    truth = evaluate(model, val, num_workers=0)
    blind = load_segmenter(constant_segmenter(tmp_path / "blind.pt", None, RES))[0]
    table = evaluate(model, val, num_workers=0, segmenter=blind)
    assert table["all"]["slots"] == 0 and table["detection"]["found"] == table["detection"]["made_up"] == 0
    assert table["detection"]["missed"] >= truth["all"]["slots"] > 0
    box = load_segmenter(constant_segmenter(tmp_path / "box.pt", CATEGORIES.index("Box"), RES))[0]
    table = evaluate(model, val, num_workers=0, segmenter=box)
    assert table["detection"]["made_up"] + table["detection"]["found"] == len(val)  # one Box slot in each
    assert table["navigation"]["slots"] == table["navigation"]["transitions"]
    assert table["all, found"]["slots"] <= min(table["all"]["slots"], truth["all"]["slots"])


def test_open_loop_windows_stay_in_one_episode_and_an_identity_engine_is_static(tiny_dataset):
    from train_nie.open_loop import rollout_errors, window_starts

    val = TransitionDataset(tiny_dataset, "val")
    rows = val[list(range(len(val)))]
    episodes = sorted(set(rows["episode_id"]))
    starts = window_starts(val, 5)
    assert len(starts) == len(episodes) * (30 - 5 + 1)  # 30 steps an episode
    for i in starts:
        assert len({rows["episode_id"][i + j] for j in range(5)}) == 1
        assert rows["step"][i + 4] == rows["step"][i] + 4
    table = rollout_errors(NIEPretraining(RES, {}, lr=3e-3), val, steps=3)  # identity init: keeps keypoints
    assert table["windows"] == len(episodes) * 28 and table["slots"] > 0
    for k in (1, 2, 3):
        assert table[k]["nie"] == pytest.approx(table[k]["static"], rel=1e-5, abs=1e-7)
        assert table[k]["egomotion"] < table[k]["static"]  # the camera moves; most objects do not

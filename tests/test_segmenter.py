"""The learned segmenter (nie_models.segmenter) and its training (python -m train_seg)."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import run_module
from omegaconf import OmegaConf

from cli import compose
from collect.config import collect_config
from collect.run import collect
from data.dataset import RowGroupShuffleSampler, TransitionDataset
from nie_models.segmenter import (
    CLASS_NAMES,
    NUM_CLASSES,
    Segmenter,
    SegmenterConfig,
    category_targets,
    load_segmenter,
    predict_categories,
    save_segmenter,
)
from sim.catalog import CATEGORIES
from train_seg.__main__ import train
from train_seg.config import TrainSegConfig
from train_seg.evaluate import evaluate
from train_seg.module import SegmenterTraining, iou_metric
from train_seg.report import markdown_table, summarise
from training.resume import read_rows

ROOT = Path(__file__).resolve().parents[1]
TINY = {"width": 4, "levels": 2}  # a few thousand weights: steps take milliseconds at 32 px


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    """Two torch threads on two cores other jobs use too run several times slower than one."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    """One 12-step episode at 32 px in a train, a val and a test kitchen."""
    out = tmp_path_factory.mktemp("seg") / "ds"
    overrides = ["episodes_per_scene=1", "steps_per_episode=12", "resolution=32", "format=parquet"]
    return collect(
        collect_config(["scenes='kitchen_02,kitchen_22,kitchen_27'", *overrides, "progress=false", f"out={out}"])
    )


@pytest.fixture(scope="module")
def batch(dataset) -> dict:
    ds = TransitionDataset(dataset, "train")
    return ds[list(range(len(ds)))]


def test_classes_are_background_then_the_catalog():
    assert NUM_CLASSES == 21 and CLASS_NAMES == ("background", *CATEGORIES)


@pytest.mark.parametrize("size", [32, 37])  # 37: not a multiple of 2**levels, padded inside
def test_predicted_map_has_the_image_shape_and_the_21_classes(size):
    rgb = torch.randint(0, 256, (2, 3, size, size), dtype=torch.uint8)
    depth = torch.rand(2, 1, size, size) * 5
    model = Segmenter()
    assert model(rgb, depth).shape == (2, NUM_CLASSES, size, size)
    cats = predict_categories(model, rgb, depth)
    assert cats.shape == (2, size, size) and cats.dtype == torch.int64
    assert 0 <= cats.min() and cats.max() < NUM_CLASSES
    assert predict_categories(Segmenter(SegmenterConfig(use_depth=False)), rgb).shape == (2, size, size)


def test_targets_are_the_category_of_each_pixels_object(batch):
    target = category_targets(batch)
    seg, ids, cats = batch["segmentation"].long(), batch["object_id"], batch["object_category"]
    assert target.shape == seg.shape and target.dtype == torch.int64
    assert ((seg == 0) == (target == 0)).all()
    for b in range(len(seg)):
        for slot in torch.nonzero(batch["object_mask"][b]).flatten():
            assert (target[b][seg[b] == ids[b, slot]] == cats[b, slot] + 1).all()
    assert (target > 0).any(), "the episode should see some object"


def test_a_few_steps_on_real_frames_lower_the_loss(batch):
    torch.manual_seed(0)
    module = SegmenterTraining(32, TINY)
    opt = torch.optim.Adam(module.parameters(), lr=1e-2)
    target = category_targets(batch)

    def loss():
        return module.losses(module(batch["rgb"], batch["depth"]), target)["loss"]

    before = loss().item()
    for _ in range(15):
        opt.zero_grad()
        loss().backward()
        opt.step()
    assert loss().item() < 0.8 * before


def test_load_segmenter_round_trips(tmp_path):
    model = Segmenter(SegmenterConfig(**TINY, use_depth=False))
    torch.nn.init.normal_(model.head.weight)
    save_segmenter(model, tmp_path / "seg.pt", resolution=32)
    back, meta = load_segmenter(tmp_path / "seg.pt")
    assert back.config == model.config and meta["resolution"] == 32 and not back.training
    for k, v in model.state_dict().items():
        assert torch.equal(back.state_dict()[k], v), k
    with pytest.raises(FileNotFoundError, match="train_seg"):
        load_segmenter(tmp_path / "none.pt")
    torch.save({"format": "other"}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="not a pushnav segmenter"):
        load_segmenter(tmp_path / "other.pt")


def test_iou_of_a_known_prediction():
    # 2 x 4 pixels; by hand: background 3/4, class 1 2/4, class 2 1/2, class 3 never seen
    pred = torch.tensor([[[0, 0, 1, 1], [0, 1, 1, 2]]])
    target = torch.tensor([[[0, 0, 1, 2], [0, 0, 1, 2]]])
    metric = iou_metric()
    metric.update(pred, target)
    iou = metric.compute()
    assert iou[:3].tolist() == [0.75, 0.5, 0.5] and iou[3:].isnan().all()
    pixels = dict(zip(CLASS_NAMES, [4, 2, 2] + [0] * 18))
    record = summarise({"iou": dict(zip(CLASS_NAMES, iou.tolist())), "pixels": pixels})
    assert record["miou"] == pytest.approx(1.75 / 3) and record["miou_objects"] == pytest.approx(0.5)
    table = markdown_table(record)
    assert "| background | 75.0 | 50.000 % |" in table and "| Apple | 50.0 |" in table and "| ArmChair | n/a |" in table


def test_training_batches_mix_the_row_groups_of_a_window():
    class Rows:  # 10 row groups of 32 rows (one episode's frames each), as TransitionDataset.index
        index = np.array([(0, g, r) for g in range(10) for r in range(32)])

        def __len__(self):
            return len(self.index)

    sampler = RowGroupShuffleSampler(Rows(), seed=0, window=8)
    order = list(sampler)
    assert sorted(order) == list(range(320))
    assert len(set(Rows.index[order[:32], 1])) >= 5, "a batch should hold frames of several episodes"
    assert list(sampler) == order  # the same for the same seed and epoch (workers ask twice)
    sampler.set_epoch(1)
    assert list(sampler) != order


def test_a_window_of_one_group_is_the_order_train_nie_always_had():
    class Rows:  # uneven groups in two shards
        index = np.array([(s, g, r) for s in range(2) for g in range(5) for r in range(3 + g)])

        def __len__(self):
            return len(self.index)

    rng = np.random.default_rng([7, 2])  # the sampler's order before it took windows, written out
    groups = Rows.index[:, 0] * 1_000_000 + Rows.index[:, 1]
    before = [i for key in rng.permutation(np.unique(groups)) for i in rng.permutation(np.flatnonzero(groups == key))]
    sampler = RowGroupShuffleSampler(Rows(), seed=7)
    sampler.set_epoch(2)
    assert list(sampler) == before


def test_config_composes_to_the_schema_defaults():
    composed = OmegaConf.to_container(compose("train_seg"), resolve=False)
    composed.pop("hydra", None)
    assert composed == OmegaConf.to_container(OmegaConf.structured(TrainSegConfig))


def test_train_selects_on_val_tests_exports_and_resumes(dataset, tmp_path):
    cfg = OmegaConf.to_container(compose("train_seg", [f"data={dataset}", f"out={tmp_path / 'run'}"]), resolve=True)
    cfg |= {"export": str(tmp_path / "ckpt" / "segmenter.pt"), "max_epochs": 1, "model": TINY, "batch_size": 8}
    cfg["trainer"] |= {"enable_progress_bar": False, "enable_model_summary": False}
    record = train(cfg)
    saved = json.loads((tmp_path / "run" / "test_metrics.json").read_text())
    assert set(saved["iou"]) == set(CLASS_NAMES) and 0 <= saved["miou"] <= 1
    assert all(v is None or 0 <= v <= 1 for v in saved["iou"].values())
    assert math.isclose(saved["miou"], record["miou"])
    assert "mean, 20 categories" in (tmp_path / "run" / "test_metrics.md").read_text()
    model, meta = load_segmenter(cfg["export"])
    assert model.config == SegmenterConfig(**TINY) and meta["resolution"] == 32
    # the exported file, evaluated without Lightning, gives the same test figures
    again = evaluate(cfg["export"], dataset, "test")
    assert math.isclose(again["miou"], record["miou"], rel_tol=1e-6) and again["pixels"] == record["pixels"]
    # a rerun resumes from last.ckpt, here for one more epoch
    assert torch.load(tmp_path / "run" / "checkpoints" / "last.ckpt", weights_only=False)["epoch"] == 0
    cfg["max_epochs"] = 2
    train(cfg)
    assert torch.load(tmp_path / "run" / "checkpoints" / "last.ckpt", weights_only=False)["epoch"] == 1
    # one metrics.csv across both parts (training.resume, shared with train_nie): both epochs' validation once
    rows = read_rows(tmp_path / "run" / "logs" / "metrics.csv")
    assert sorted(int(r["epoch"]) for r in rows if r.get("val/miou")) == [0, 1]


def test_data_that_is_a_file_fails_in_one_line(tmp_path):
    file = tmp_path / "not_a_dataset.txt"
    file.write_text("x")
    run = run_module("train_seg", f"data={file}", f"out={tmp_path / 'run'}", timeout=120)
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and "not a directory" in lines[0]

"""``python -m train_nie data=DIR [overrides]``: pretrain the NIE on collected shards.

Writes to ``out`` (default ``runs/train_nie/<dataset>``): Lightning checkpoints
(best by validation loss, and last; rerunning resumes from last, see
training.resume), CSV and TensorBoard logs, ``loss_curves.png``,
``keypoints.png`` (true against predicted keypoints on test transitions),
``test_metrics.json``, and ``nie.pt``, the engine for the RL stage, which is
also copied to ``export`` (default ``checkpoints/nie/pretrained.pt``, where
``python -m rl.train +nie=pretrained`` looks for it).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import lightning as L
import torch
from lightning.pytorch.callbacks import ModelCheckpoint
from lightning.pytorch.loggers import TensorBoardLogger

import train_nie.config  # noqa: F401  (registers the schema conf/train_nie.yaml composes)
from cli import UsageError, hydra_command
from data.atomic import remove_stale_temporaries
from data.dataset import TransitionDataModule
from data.readers import load_manifest
from train_nie.module import NIEPretraining
from train_nie.plots import keypoint_figure, loss_curves, sample_predictions
from training.resume import ROWS_KEY, AtomicCheckpointIO, LogRowsInCheckpoint, MetricsCSV, read_resume_checkpoint


def train(cfg: dict) -> dict:
    data = Path(cfg["data"])
    manifest = load_manifest(data)  # a clear error if DIR is not a finished dataset
    out = Path(cfg["out"])
    last = out / "checkpoints" / "last.ckpt"
    resume = last.exists() and cfg["resume"]
    # metrics.csv rows logged before that checkpoint (0 for one saved before they were counted)
    keep_rows = read_resume_checkpoint(last).get(ROWS_KEY, 0) if resume else 0
    out.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(out / "checkpoints")  # of a save that was killed
    L.seed_everything(cfg["seed"], workers=True)
    dm = TransitionDataModule(data, cfg["batch_size"], cfg["num_workers"], cfg["max_objects"], cfg["seed"])
    dm.setup()
    for split in ("train", "val"):
        if not len(dm.datasets[split]):
            raise UsageError(
                f"{data} has no {split} transitions; collect scenes of every split (e.g. --scenes kitchens)"
            )
    model = NIEPretraining(manifest["config"]["resolution"], cfg["nie"], cfg["lr"], cfg["weight_decay"])
    best = ModelCheckpoint(out / "checkpoints", "best", monitor="val/loss", mode="min")
    # its own callback: with save_last, Lightning renews last.ckpt only in epochs that beat the best
    every_epoch = ModelCheckpoint(out / "checkpoints", "last", enable_version_counter=False)
    metrics_log = MetricsCSV(out, keep_rows)
    trainer = L.Trainer(
        max_epochs=cfg["max_epochs"],
        default_root_dir=out,
        logger=[metrics_log, TensorBoardLogger(out, name="tensorboard", version="")],
        callbacks=[best, every_epoch, LogRowsInCheckpoint(metrics_log)],
        plugins=[AtomicCheckpointIO()],
        deterministic="warn",
        **cfg["trainer"],
    )
    trainer.fit(model, dm, ckpt_path=last if resume else None)
    model = NIEPretraining.load_from_checkpoint(best.best_model_path)
    metrics = {}
    if len(dm.datasets["test"]):
        metrics = {k: float(v) for k, v in trainer.test(model, dm, verbose=False)[0].items()}
    (out / "test_metrics.json").write_text(json.dumps(metrics, indent=2, sort_keys=True) + "\n")
    if trainer.is_global_zero:
        loss_curves(metrics_log.path, out / "loss_curves.png")
        split = "test" if len(dm.datasets["test"]) else "val"
        samples = sample_predictions(model, dm.datasets[split], cfg["plots"]["samples"], cfg["seed"])
        if samples:
            keypoint_figure(samples, out / "keypoints.png")
        export = model.export() | {"dataset": str(data), "dataset_fingerprint": manifest["fingerprint"]}
        torch.save(export, out / "nie.pt")
        if cfg["export"]:
            Path(cfg["export"]).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(out / "nie.pt", cfg["export"])
    return metrics


def _train(config: dict) -> None:
    metrics = train(config)
    for k in sorted(metrics):
        print(f"{k}: {metrics[k]:.4f}")
    print(f"wrote {config['out']} and {config['export']}")


main = hydra_command("train_nie", _train)

if __name__ == "__main__":
    main()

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

from dataclasses import asdict
from pathlib import Path

import torch
from lightning.pytorch.loggers import TensorBoardLogger

from cli import UsageError, checks, hydra_command
from data.atomic import atomic_path, write_json_atomic
from data.dataset import TransitionDataModule
from data.readers import load_manifest
from nie_models import ego
from nie_models.checkpoint import FORMAT
from train_nie.config import TrainNIEConfig  # (importing it registers the schema conf/train_nie.yaml composes)
from train_nie.module import NIEPretraining
from train_nie.plots import keypoint_figure, loss_curves, sample_predictions
from training.run_folder import RunFolder, check_export, resumable_run
from training.trainer import fit_stoppably, require_splits, resumable_trainer

# the settings that change what is learnt: a run folder resumes only a run made with the same ones
RESULT_KEYS = ("seed", "batch_size", "max_objects", "lr", "weight_decay", "nie")


def train(cfg: TrainNIEConfig | dict) -> dict:
    """Pretrain as ``cfg`` says (a TrainNIEConfig, or its dict: a test's); returns the test metrics."""
    cfg = checks.typed(TrainNIEConfig, cfg, "train_nie")
    fingerprint = load_manifest(cfg.data)["fingerprint"]  # (a clear error if data is no finished dataset)
    same = {"dataset_fingerprint": fingerprint, "nie_config": asdict(cfg.nie)}
    check_export(cfg.export, FORMAT, "NIE engine", same, cfg.force)  # before an hour of training
    with resumable_run(cfg, RESULT_KEYS) as run:  # the dataset, the folder's lock, threads and seeds
        return _fit(cfg, run)


def _fit(cfg: TrainNIEConfig, run: RunFolder) -> dict:
    data, manifest, out, last, resume = run.data, run.manifest, run.out, run.last, run.resume
    dm = TransitionDataModule(data, cfg.batch_size, cfg.num_workers, cfg.max_objects, cfg.seed)
    dm.setup()
    require_splits(dm.datasets, data, example="scenes=kitchens")
    if cfg.nie.ego_exact:
        require_ego_geometry(manifest, data)
    model = NIEPretraining(manifest["config"]["resolution"], asdict(cfg.nie), cfg.lr, cfg.weight_decay)
    tensorboard = TensorBoardLogger(out, name="tensorboard", version="")
    fit = resumable_trainer(run, cfg, "val/loss", "min", loggers=(tensorboard,), deterministic="warn")
    trainer, best, metrics_log = fit.trainer, fit.best, fit.metrics_log
    fit_stoppably(trainer, model, dm, ckpt_path=last if resume else None)
    if not best.best_model_path:  # no epoch ran (e.g. trainer.limit_train_batches=0): nothing to export
        raise UsageError(f"train_nie trained no epoch into {out} (see trainer.* settings): nothing to test or export")
    model = NIEPretraining.load_from_checkpoint(best.best_model_path)
    metrics = {}
    if len(dm.datasets["test"]):
        metrics = {k: float(v) for k, v in trainer.test(model, dm, verbose=False)[0].items()}
    write_json_atomic(out / "test_metrics.json", metrics)
    if trainer.is_global_zero:
        loss_curves(metrics_log.path, out / "loss_curves.png")
        split = "test" if len(dm.datasets["test"]) else "val"
        samples = sample_predictions(model, dm.datasets[split], cfg.plots.samples, cfg.seed)
        if samples:
            keypoint_figure(samples, out / "keypoints.png")
        export = model.export() | {"dataset": str(data), "dataset_fingerprint": manifest["fingerprint"]}
        for path in [out / "nie.pt"] + ([Path(cfg.export)] if cfg.export else []):
            with atomic_path(path) as tmp:  # a killed export leaves the old file, never a torn one
                torch.save(export, tmp)
    return metrics


def require_ego_geometry(manifest: dict, data) -> None:
    """The ego-exact engine computes the camera's motion with sim.config.ActionConfig's geometry: refuse a
    dataset collected with other moves, looks or pitch limits."""
    actions = manifest["config"].get("world", {}).get("actions", {})
    if ego.EgoGeometry.of(actions) != ego.GEOMETRY:
        raise UsageError(
            f"{data}: collected with actions {ego.EgoGeometry.of(actions)}; nie.ego_exact=true computes the "
            f"camera's motion for {ego.GEOMETRY} only"
        )


def _train(cfg: TrainNIEConfig) -> None:
    metrics = train(cfg)
    for k in sorted(metrics):
        print(f"{k}: {metrics[k]:.4f}")
    print(f"wrote {cfg.out}" + (f" and {cfg.export}" if cfg.export else ""))


main = hydra_command("train_nie", _train, typed=True)

if __name__ == "__main__":
    main()

"""The Lightning trainer both trainers build (``train_nie``, ``train_seg``), and its default settings.

One place for what they share: the ``trainer.*`` settings a config exposes (devices, strategy,
precision, limits: multi-GPU and multi-node by config alone), the best and last checkpoints (the
last renewed every epoch, both written atomically), and the ``metrics.csv`` that holds every step
once across kills.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from cli import UsageError, checks


def trainer_defaults(**extra: Any) -> dict[str, Any]:
    """The ``trainer.*`` settings passed to ``lightning.Trainer``, with a trainer's own ``extra`` ones."""
    return {
        "accelerator": "auto",
        "devices": 1,
        "num_nodes": 1,
        "strategy": "auto",  # e.g. ddp
        "precision": "32-true",
        "log_every_n_steps": 10,
        "enable_progress_bar": True,
        "limit_train_batches": 1.0,
        "limit_val_batches": 1.0,
    } | extra


def check_training(cfg) -> None:
    """The ranges train_nie's and train_seg's configs share (docs/settings.md gives each)."""
    for key in ("batch_size", "max_epochs", "max_objects"):
        checks.whole(key, getattr(cfg, key), 1)
    checks.whole("num_workers", cfg.num_workers, 0)
    checks.number("lr", cfg.lr, 0, why=" (0 keeps the weights)")
    checks.number("weight_decay", cfg.weight_decay, 0)
    checks.seed("seed", cfg.seed)
    checks.whole("torch_threads", cfg.torch_threads, 0, null=True, why=" (0 or null: torch's default)")
    for key in ("data", "out"):
        if not isinstance(getattr(cfg, key), str) or not getattr(cfg, key):
            raise UsageError(f"{key}={getattr(cfg, key)!r}; give a folder")
    if not isinstance(cfg.trainer, dict):
        raise UsageError(f"trainer={cfg.trainer!r}; give lightning.Trainer settings, e.g. trainer.devices=1")


@dataclass
class Fit:
    trainer: Any  # lightning.Trainer
    best: Any  # its ModelCheckpoint of the best epoch (best_model_path, best_model_score)
    metrics_log: Any  # training.resume.MetricsCSV (its path: logs/metrics.csv)


def resumable_trainer(run, cfg, monitor: str, mode: str, loggers: tuple = (), **options: Any) -> Fit:
    """A ``lightning.Trainer`` for the run folder ``run`` (training.run_folder.RunFolder): checkpoints of
    the best epoch by ``monitor`` (``mode`` min or max) and of the last, every epoch."""
    import lightning as L
    from lightning.pytorch.callbacks import ModelCheckpoint

    from training.resume import AtomicCheckpointIO, LogRowsInCheckpoint, MetricsCSV

    best = ModelCheckpoint(run.out / "checkpoints", "best", monitor=monitor, mode=mode)
    # its own callback: with save_last, Lightning renews last.ckpt only in epochs that beat the best
    latest = ModelCheckpoint(run.out / "checkpoints", "last", enable_version_counter=False)
    metrics_log = MetricsCSV(run.out, run.keep_rows)
    trainer = L.Trainer(
        max_epochs=cfg.max_epochs,
        default_root_dir=run.out,
        logger=[metrics_log, *loggers],
        callbacks=[best, latest, LogRowsInCheckpoint(metrics_log)],
        plugins=[AtomicCheckpointIO()],
        **options,
        **cfg.trainer,
    )
    return Fit(trainer, best, metrics_log)


def require_splits(datasets: dict, data, example: str) -> None:
    """Training needs train and validation transitions: a dataset of one split's scenes is refused."""
    for split in ("train", "val"):
        if not len(datasets[split]):
            raise UsageError(f"{data} has no {split} transitions; collect scenes of every split (e.g. {example})")


def fit_stoppably(trainer, *args, **kwargs) -> None:
    """``trainer.fit``; stopped by Ctrl-C or SIGTERM, Lightning saves what it can and exits 1 in its
    place: the stop goes on as the interrupt it was, for the command's one line ("stopped ...")."""
    try:
        trainer.fit(*args, **kwargs)
    except SystemExit as err:
        if isinstance(err.__context__, KeyboardInterrupt):
            raise err.__context__ from None
        raise

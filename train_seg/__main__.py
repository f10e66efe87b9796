"""``python -m train_seg data=DIR [overrides]``: train the segmenter used at test time.

Trains on the dataset's train split, keeps the epoch with the best validation
mean IoU (unseen scenes) and tests it on the test split (unseen scenes,
unseen variant 5). Writes to ``out`` (default ``runs/train_seg/<dataset>``):
Lightning checkpoints (best and last, written atomically; rerunning resumes
from last, see training.resume), ``logs/metrics.csv`` (every step once, across
resumes), ``test_metrics.json``
and ``test_metrics.md`` (IoU per category), and ``segmenter.pt`` (weights +
config, ``nie_models.segmenter.load_segmenter`` reads it without Lightning),
also copied to ``export`` (default ``checkpoints/seg/segmenter.pt``).
"""

from __future__ import annotations

from pathlib import Path

import lightning as L
from lightning.pytorch.callbacks import ModelCheckpoint

import train_seg.config  # noqa: F401  (registers the schema conf/train_seg.yaml composes)
from cli import UsageError, hydra_command
from data.atomic import write_text_atomic
from nie_models.segmenter import save_segmenter
from train_seg.data import SegmentationData
from train_seg.module import SegmenterTraining
from train_seg.report import markdown_table, summarise, write_json
from training.resume import AtomicCheckpointIO, LogRowsInCheckpoint, MetricsCSV
from training.run_folder import RunFolder, resumable_run

# the settings that change what is learnt: a run folder resumes only a run made with the same ones
RESULT_KEYS = ("seed", "batch_size", "max_objects", "lr", "weight_decay", "model", "dice_weight", "shuffle_window")


def train(cfg: dict) -> dict:
    with resumable_run(cfg, RESULT_KEYS) as run:  # the dataset, the folder's lock, threads and seeds
        return _fit(cfg, run)


def _fit(cfg: dict, run: RunFolder) -> dict:
    data, manifest, out, last, resume, keep_rows = run.data, run.manifest, run.out, run.last, run.resume, run.keep_rows
    dm = SegmentationData(
        data, cfg["batch_size"], cfg["num_workers"], cfg["max_objects"], cfg["seed"], cfg["shuffle_window"]
    )
    dm.setup()
    for split in ("train", "val"):
        if not len(dm.datasets[split]):
            raise UsageError(f"{data} has no {split} transitions; collect scenes of every split (e.g. scenes=all)")
    resolution = manifest["config"]["resolution"]
    model = SegmenterTraining(resolution, cfg["model"], cfg["lr"], cfg["weight_decay"], cfg["dice_weight"])
    best = ModelCheckpoint(out / "checkpoints", "best", monitor="val/miou", mode="max")
    # its own callback: Lightning's save_last renews last.ckpt only in epochs that improve on the best
    latest = ModelCheckpoint(out / "checkpoints", "last", enable_version_counter=False)
    metrics_log = MetricsCSV(out, keep_rows)
    trainer = L.Trainer(
        max_epochs=cfg["max_epochs"],
        default_root_dir=out,
        logger=metrics_log,
        callbacks=[best, latest, LogRowsInCheckpoint(metrics_log)],
        plugins=[AtomicCheckpointIO()],
        **cfg["trainer"],
    )
    trainer.fit(model, dm, ckpt_path=last if resume else None)
    model = SegmenterTraining.load_from_checkpoint(best.best_model_path)
    record = {"dataset": str(data), "val_miou": float(best.best_model_score)}
    if len(dm.datasets["test"]):
        trainer.test(model, dm, verbose=False)
        record |= summarise(model.test_report)
        write_json(record, out / "test_metrics.json")
        write_text_atomic(out / "test_metrics.md", markdown_table(record, f"Segmenter, test split of {data.name}"))
    if trainer.is_global_zero:
        meta = {"resolution": resolution, "dataset": str(data), "dataset_fingerprint": manifest["fingerprint"]}
        for path in [out / "segmenter.pt"] + ([Path(cfg["export"])] if cfg["export"] else []):
            save_segmenter(model.segmenter, path, **meta, metrics=record)  # each written atomically
    return record


def _train(config: dict) -> None:
    record = train(config)
    for key in ("val_miou", "miou", "miou_objects"):
        if key in record:
            print(f"{key}: {record[key]:.4f}")
    print(f"wrote {config['out']} and {config['export']}")


main = hydra_command("train_seg", _train)

if __name__ == "__main__":
    main()

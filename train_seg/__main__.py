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

from dataclasses import asdict
from pathlib import Path

from cli import UsageError, checks, hydra_command
from data.atomic import write_text_atomic
from data.readers import load_manifest
from nie_models.segmenter import FORMAT, save_segmenter
from train_seg.config import TrainSegConfig  # (importing it registers the schema conf/train_seg.yaml composes)
from train_seg.data import SegmentationData
from train_seg.module import SegmenterTraining
from train_seg.report import markdown_table, summarise, write_json
from training.run_folder import RunFolder, check_export, resumable_run
from training.trainer import fit_stoppably, require_splits, resumable_trainer

# the settings that change what is learnt: a run folder resumes only a run made with the same ones
RESULT_KEYS = ("seed", "batch_size", "max_objects", "lr", "weight_decay", "model", "dice_weight", "shuffle_window")


def train(cfg: TrainSegConfig | dict) -> dict:
    """Train as ``cfg`` says (a TrainSegConfig, or its dict: a test's); returns the test record."""
    cfg = checks.typed(TrainSegConfig, cfg, "train_seg")
    fingerprint = load_manifest(cfg.data)["fingerprint"]  # (a clear error if data is no finished dataset)
    same = {"dataset_fingerprint": fingerprint, "config": asdict(cfg.model)}
    check_export(cfg.export, FORMAT, "segmenter", same, cfg.force)  # before the training
    with resumable_run(cfg, RESULT_KEYS) as run:  # the dataset, the folder's lock, threads and seeds
        return _fit(cfg, run)


def _fit(cfg: TrainSegConfig, run: RunFolder) -> dict:
    data, manifest, out, last, resume = run.data, run.manifest, run.out, run.last, run.resume
    dm = SegmentationData(data, cfg.batch_size, cfg.num_workers, cfg.max_objects, cfg.seed, cfg.shuffle_window)
    dm.setup()
    require_splits(dm.datasets, data, example="scenes=all")
    resolution = manifest["config"]["resolution"]
    model = SegmenterTraining(resolution, asdict(cfg.model), cfg.lr, cfg.weight_decay, cfg.dice_weight)
    fit = resumable_trainer(run, cfg, "val/miou", "max")
    trainer, best = fit.trainer, fit.best
    fit_stoppably(trainer, model, dm, ckpt_path=last if resume else None)
    if not best.best_model_path:  # no epoch ran (e.g. trainer.limit_train_batches=0): nothing to export
        raise UsageError(f"train_seg trained no epoch into {out} (see trainer.* settings): nothing to test or export")
    model = SegmenterTraining.load_from_checkpoint(best.best_model_path)
    record = {"dataset": str(data), "val_miou": float(best.best_model_score)}
    if len(dm.datasets["test"]):
        trainer.test(model, dm, verbose=False)
        record |= summarise(model.test_report)
        write_json(record, out / "test_metrics.json")
        write_text_atomic(out / "test_metrics.md", markdown_table(record, f"Segmenter, test split of {data.name}"))
    if trainer.is_global_zero:
        meta = {"resolution": resolution, "dataset": str(data), "dataset_fingerprint": manifest["fingerprint"]}
        for path in [out / "segmenter.pt"] + ([Path(cfg.export)] if cfg.export else []):
            save_segmenter(model.segmenter, path, **meta, metrics=record)  # each written atomically
    return record


def _train(cfg: TrainSegConfig) -> None:
    record = train(cfg)
    for key in ("val_miou", "miou", "miou_objects"):
        if key in record:
            print(f"{key}: {record[key]:.4f}")
    print(f"wrote {cfg.out}" + (f" and {cfg.export}" if cfg.export else ""))


main = hydra_command("train_seg", _train, typed=True)

if __name__ == "__main__":
    main()

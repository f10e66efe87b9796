"""IoU per category of an exported segmenter on one split of any dataset.

    python -m train_seg.evaluate data=DIR [checkpoint=checkpoints/seg/segmenter.pt] [split=val] [out=DIR]

Prints the markdown table; with ``out=DIR`` also writes ``<split>_metrics.json``
and ``<split>_metrics.md`` there. ``python -m train_seg`` reports the test
split itself; this gives the others (val: unseen scenes, seen variants), or
another dataset's.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch

from cli import UsageError, run_main
from cli.args import settings
from data.atomic import write_text_atomic
from data.dataset import TransitionDataset, batch_loader
from nie_models.segmenter import CLASS_NAMES, category_targets, load_segmenter, predict_categories
from train_seg.module import iou_metric
from train_seg.report import markdown_table, summarise, write_json


@torch.no_grad()
def evaluate(checkpoint: str | Path, data: str | Path, split: str, batch_size: int = 64) -> dict:
    model, _ = load_segmenter(checkpoint)
    dataset = TransitionDataset(data, split)
    if not len(dataset):
        raise UsageError(f"{data} has no {split} transitions")
    metric = iou_metric()
    for batch in batch_loader(dataset, batch_size):
        metric.update(predict_categories(model, batch["rgb"], batch["depth"]), category_targets(batch))
    per_class, pixels = metric.compute(), metric.confmat.sum(1)
    report = {"iou": dict(zip(CLASS_NAMES, per_class.tolist())), "pixels": dict(zip(CLASS_NAMES, pixels.tolist()))}
    return {"dataset": str(data), "split": split, "checkpoint": str(checkpoint)} | summarise(report)


SPLITS = ("train", "val", "test")


@dataclass
class EvaluateConfig:
    """Every setting of ``python -m train_seg.evaluate``."""

    data: str = "???"  # a dataset directory
    checkpoint: str = "checkpoints/seg/segmenter.pt"  # train_seg's export
    split: str = "val"  # train | val | test
    batch_size: int = 64
    out: str | None = None  # also write <split>_metrics.json and .md there


def main(argv: list[str] | None = None) -> None:
    args = settings(EvaluateConfig, argv, "train_seg.evaluate", positional="data")
    if args.split not in SPLITS:
        raise UsageError(f"split={args.split!r}; valid: {', '.join(SPLITS)}")
    record = evaluate(args.checkpoint, args.data, args.split, args.batch_size)
    table = markdown_table(record, f"Segmenter, {args.split} split of {Path(args.data).name}")
    print(table, end="")
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        write_json(record, out / f"{args.split}_metrics.json")
        write_text_atomic(out / f"{args.split}_metrics.md", table)


if __name__ == "__main__":
    run_main(main)

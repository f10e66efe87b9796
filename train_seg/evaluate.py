"""IoU per category of an exported segmenter on one split of any dataset.

    python -m train_seg.evaluate DATA [--checkpoint checkpoints/seg/segmenter.pt] [--split val] [--out DIR]

Prints the markdown table; with ``--out`` also writes ``<split>_metrics.json``
and ``<split>_metrics.md`` there. ``python -m train_seg`` reports the test
split itself; this gives the others (val: unseen scenes, seen variants), or
another dataset's.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from cli import UsageError, run_main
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("data")
    parser.add_argument("--checkpoint", default="checkpoints/seg/segmenter.pt")
    parser.add_argument("--split", default="val", choices=["train", "val", "test"])
    parser.add_argument("--batch-size", type=int, default=64)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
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

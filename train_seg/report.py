"""The test record of a trained segmenter: ``test_metrics.json`` and a markdown table."""

from __future__ import annotations

import json
import math
from pathlib import Path

from data.atomic import write_text_atomic
from nie_models.segmenter import CLASS_NAMES


def summarise(report: dict) -> dict:
    """Per-class IoU and pixels -> the record, with the two means (NaN classes left out)."""
    iou = report["iou"]
    defined = [name for name in CLASS_NAMES if not math.isnan(iou[name])]
    objects = [name for name in defined if name != "background"]
    return {
        "miou": sum(iou[n] for n in defined) / len(defined),
        "miou_objects": sum(iou[n] for n in objects) / len(objects) if objects else float("nan"),
        "iou": iou,
        "pixels": report["pixels"],
    }


def _no_nan(v):
    if isinstance(v, dict):
        return {k: _no_nan(x) for k, x in v.items()}
    return None if isinstance(v, float) and math.isnan(v) else v


def write_json(record: dict, path: Path) -> None:
    """JSON has no NaN: an undefined IoU (class neither present nor predicted) becomes null."""
    write_text_atomic(path, json.dumps(_no_nan(record), indent=2) + "\n")


def markdown_table(record: dict, title: str = "Segmenter, test split") -> str:
    iou, pixels = record["iou"], record["pixels"]
    total = sum(pixels.values()) or 1
    lines = [f"### {title}", "", "| class | IoU | share of the pixels |", "|---|---:|---:|"]
    for name in CLASS_NAMES:
        value = "n/a" if math.isnan(iou[name]) else f"{100 * iou[name]:.1f}"
        lines.append(f"| {name} | {value} | {100 * pixels[name] / total:.3f} % |")
    lines += [
        f"| **mean, 21 classes** | **{100 * record['miou']:.1f}** | |",
        f"| **mean, 20 categories** | **{100 * record['miou_objects']:.1f}** | |",
    ]
    return "\n".join(lines) + "\n"

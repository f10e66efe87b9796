"""``python -m data.inspect dataset=DIR [out=samples.png]``: a summary and a look.

Prints what the manifest and stats say (rows, splits, actions, pushes, sizes)
and draws sample transitions: the view before the action beside the view
after it, with the action and its outcome, and arrows from each object's
position before to its position after, projected into the image.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from cli import UsageError, run_main
from cli.args import settings
from data.atomic import write_image_atomic
from data.card import format_bytes
from data.readers import iter_shard, load_manifest, shard_files
from sim.actions import Action
from sim.camera import Intrinsics, project
from sim.vocab import CATEGORIES

TILE = 192


def summary(root: Path) -> str:
    manifest = load_manifest(root)
    stats = json.loads((root / "stats.json").read_text())
    cfg = manifest["config"]
    lines = [
        f"{root}: {manifest['rows']} transitions, {stats['episodes']} episodes, {len(manifest['shards'])} shards, "
        f"schema v{manifest['schema_version']}, {cfg['resolution']} px, scenes {cfg['scenes']}",
        "splits: "
        + ", ".join(f"{k} {v['rows']} rows / {len(v['scenes'])} scenes" for k, v in manifest["splits"].items()),
        "actions: " + ", ".join(f"{k} {v['count']}" for k, v in stats["actions"].items() if v["count"]),
        f"pushes: {stats['push_steps']} steps, {stats['share_of_pushes_that_moved_something']:.0%} moved an object",
    ]
    for fmt in ("parquet", "mcap"):
        size = sum(s["files"][fmt]["bytes"] for s in manifest["shards"] if fmt in s["files"])
        if size:
            per = format_bytes(size / manifest["rows"])
            lines.append(f"{fmt}: {format_bytes(size)}, {per} per transition")
    return "\n".join(lines)


def _pick(records: list[dict], count: int, rng: np.random.Generator) -> list[int]:
    """Mostly pushes that moved something, some navigation steps, each with a next frame."""
    has_next = [i for i in range(len(records) - 1) if records[i + 1]["episode_id"] == records[i]["episode_id"]]
    moved = [i for i in has_next if np.abs(records[i]["pose_after"] - records[i]["pose_before"])[:, :3].max() > 0.01]
    nav = [i for i in has_next if i not in set(moved)]
    n_push = min(len(moved), (2 * count) // 3)
    picks = list(rng.choice(moved, n_push, replace=False)) if n_push else []
    picks += list(rng.choice(nav, min(len(nav), count - n_push), replace=False)) if nav else []
    return sorted(int(i) for i in picks)


def draw_transition(before: dict, after_rgb: np.ndarray) -> np.ndarray:
    """Before | after views (RGB) with the action, outcome and object motion arrows."""
    fx, fy, cx, cy = before["intrinsics"]
    h, w = before["depth"].shape
    K = Intrinsics(w, h, fx, fy, cx, cy)
    scale = TILE / w
    left = cv2.resize(before["rgb"], (TILE, TILE), interpolation=cv2.INTER_NEAREST)
    right = cv2.resize(after_rgb, (TILE, TILE), interpolation=cv2.INTER_NEAREST)
    cam = before["camera_before"]
    for k in range(len(before["object_id"])):
        a, b = before["pose_before"][k, :3], before["pose_after"][k, :3]
        if np.linalg.norm(b - a) < 0.01:
            continue
        pa, pb_ = ((np.stack([a, b]) - cam[:3, 3]) @ cam[:3, :3]).T.T
        if pa[2] <= 0.05 or pb_[2] <= 0.05:
            continue
        (u0, v0), (u1, v1) = project(np.stack([pa, pb_]), K) * scale
        cv2.arrowedLine(left, (int(u0), int(v0)), (int(u1), int(v1)), (255, 40, 40), 2, tipLength=0.25)
        cat = CATEGORIES[before["object_category"][k]]
        cv2.putText(
            left,
            f"{cat} {np.linalg.norm(b - a):.2f}m",
            (int(u0) + 3, int(v0) - 3),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.35,
            (255, 255, 0),
            1,
        )
    tile = np.hstack([left, np.full((TILE, 4, 3), 255, np.uint8), right])
    bar = np.full((20, tile.shape[1], 3), 255, np.uint8)
    action = Action(before["action"]).name
    label = f"{before['episode_id']} step {before['step']}: {action} {'ok' if before['success'] else 'failed'}"
    cv2.putText(bar, label, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
    return np.vstack([bar, tile])


def sample_sheet(root: Path, count: int = 8, seed: int = 0, columns: int = 2) -> np.ndarray:
    rng = np.random.default_rng(seed)
    files = shard_files(root, "parquet") if (root / "parquet").exists() else shard_files(root, "mcap")
    records = list(iter_shard(files[int(rng.integers(len(files)))]))
    tiles = [draw_transition(records[i], records[i + 1]["rgb"]) for i in _pick(records, count, rng)]
    if not tiles:
        raise UsageError(f"{root}: no transitions with a following frame to show")
    while len(tiles) % columns:
        tiles.append(np.full_like(tiles[0], 255))
    rows = [
        np.hstack(
            [t for c in range(columns) for t in (tiles[r + c], np.full((tiles[0].shape[0], 8, 3), 255, np.uint8))]
        )
        for r in range(0, len(tiles), columns)
    ]
    return np.vstack(rows)


@dataclass
class InspectConfig:
    """Every setting of ``python -m data.inspect``."""

    dataset: str = "???"  # dataset directory (holds manifest.json)
    out: str | None = None  # PNG of sample transitions (default <dataset>/samples.png)
    count: int = 8  # transitions drawn
    seed: int = 0  # which transitions


def main(argv: list[str] | None = None) -> int:
    args = settings(InspectConfig, argv, "data.inspect", positional="dataset")
    root = Path(args.dataset)
    print(summary(root))
    sheet = sample_sheet(root, args.count, args.seed)
    out = Path(args.out) if args.out else root / "samples.png"
    write_image_atomic(out, sheet[..., ::-1])
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    run_main(main)

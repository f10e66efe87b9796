"""Pictures of a training run: loss curves, and keypoints on images."""

from __future__ import annotations

import csv
from pathlib import Path

import cv2
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from data.atomic import save_figure_atomic, write_image_atomic
from sim.actions import Action  # noqa: E402
from sim.camera import Intrinsics, project  # noqa: E402
from sim.catalog import CATEGORIES  # noqa: E402


def loss_curves(metrics_csv: Path, out: Path) -> dict[str, tuple]:
    """Train loss per step, validation loss per epoch, and the reference predictors.
    Returns the steps drawn, by column."""
    rows = list(csv.DictReader(open(metrics_csv)))

    def series(col):
        pts = [(int(r["step"]), float(r[col])) for r in rows if r.get(col) not in (None, "")]
        return zip(*pts) if pts else ((), ())

    fig, (ax, push) = plt.subplots(1, 2, figsize=(12, 4))
    drawn = {}
    steps, values = series("train/loss")
    ax.plot(steps, values, lw=0.8, alpha=0.6, label="train NIE")
    drawn["train/loss"] = steps
    # every transition (navigation steps are most: there ego-motion alone is exact), and the pushes
    # alone, where what the engine learnt about objects shows
    panels = (
        (ax, "", "NIE pretraining: every validation transition"),
        (push, "push/", "pushes only: where objects move"),
    )
    for axis, part, title in panels:
        for col, style, label in (
            (f"val/{part}loss" if not part else f"val/{part}nie", "o-", "val NIE"),
            (f"val/{part}static", "--", "val static"),
            (f"val/{part}egomotion", ":", "val ego-motion only"),
        ):
            steps, values = series(col)
            if steps:
                axis.plot(steps, values, style, label=label)
                drawn[col] = steps
        axis.set_xlabel("step")
        axis.set_ylabel("keypoint L1 per coordinate (m)")
        axis.set_yscale("log")
        axis.grid(alpha=0.3)
        axis.legend()
        axis.set_title(title)
    fig.tight_layout()
    save_figure_atomic(fig, out, dpi=120)
    return drawn


def _draw(img: np.ndarray, pts: np.ndarray, K: Intrinsics, colour, scale: float, marker: int) -> None:
    ok = pts[:, 2] > 0.05
    for (u, v), good in zip(project(pts, K), ok):
        if good:
            cv2.drawMarker(img, (int(u * scale), int(v * scale)), colour, marker, 8, 1)


def keypoint_figure(samples: list[dict], out: Path, size: int = 224) -> None:
    """For each sample: the view before with the keypoints, and the view after
    with the true (green) and predicted (red) keypoints of the counted slots.

    ``samples`` items hold numpy arrays: rgb_before, rgb_after, intrinsics,
    keypoints (C,8,3), target (C,8,3), predicted (C,8,3), slots (list of C
    indices to draw), action, error (m).
    """
    tiles = []
    for s in samples:
        h, w = s["rgb_before"].shape[:2]
        fx, fy, cx, cy = s["intrinsics"]
        K = Intrinsics(w, h, fx, fy, cx, cy)
        scale = size / w
        before = cv2.resize(s["rgb_before"], (size, size), interpolation=cv2.INTER_NEAREST).copy()
        after = cv2.resize(s["rgb_after"], (size, size), interpolation=cv2.INTER_NEAREST).copy()
        for c in s["slots"]:
            _draw(before, s["keypoints"][c], K, (255, 255, 0), scale, cv2.MARKER_CROSS)
            _draw(after, s["target"][c], K, (0, 230, 0), scale, cv2.MARKER_CROSS)
            _draw(after, s["predicted"][c], K, (255, 0, 0), scale, cv2.MARKER_TILTED_CROSS)
        cats = ",".join(CATEGORIES[c] for c in s["slots"])
        tile = np.hstack([before, np.full((size, 4, 3), 255, np.uint8), after])
        bar = np.full((22, tile.shape[1], 3), 255, np.uint8)
        text = f"{Action(s['action']).name} {cats}  L1 {s['error']:.3f} m"
        cv2.putText(bar, text, (4, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1)
        tiles.append(np.vstack([bar, tile]))
    legend = np.full((22, tiles[0].shape[1], 3), 255, np.uint8)
    cv2.putText(
        legend,
        "before: keypoints (yellow) | after: true (green +) vs NIE (red x)",
        (4, 15),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.42,
        (0, 0, 0),
        1,
    )
    sheet = np.vstack([legend, *tiles])
    write_image_atomic(out, sheet[..., ::-1])


@torch.no_grad()
def sample_predictions(module, dataset, count: int, seed: int = 0) -> list[dict]:
    """Pick test transitions (mostly pushes that moved something) with a next frame, and predict."""
    from torch.utils.data import default_collate

    rng = np.random.default_rng(seed)
    order = rng.permutation(len(dataset))
    picked, nav = [], []
    for i in order:
        if len(picked) >= count:
            break
        if i + 1 >= len(dataset):
            continue
        rec, nxt = dataset.record(int(i)), dataset.record(int(i) + 1)
        if nxt["episode_id"] != rec["episode_id"] or not rec["visible_before"].any():
            continue
        moved = np.abs(rec["pose_after"] - rec["pose_before"])[:, :3].max() > 0.05
        if rec["pushed_object"] >= 0 and moved and len(picked) < count - count // 3:
            picked.append((int(i), nxt))
        elif rec["action"] in (0, 1, 2) and rec["success"] and len(nav) < count // 3:
            nav.append((int(i), nxt))
    picked = (picked + nav)[:count]
    module.eval()
    out = []
    for i, nxt in picked:
        batch = default_collate([dataset[i]])
        batch = {k: v.to(module.device) if torch.is_tensor(v) else v for k, v in batch.items()}
        p = module.prepare(batch)
        predicted, _ = module(batch, p)
        a = int(batch["action"][0])
        mask = p["mask"][0]
        pc = int(p["pushed_category"][0])
        slots = [pc] if a in (5, 6, 7, 8) and pc >= 0 else torch.nonzero(mask).flatten().tolist()
        pred = predicted[0, :, a].cpu().numpy()
        target = p["target"][0].cpu().numpy()
        err = float(np.abs(pred[slots] - target[slots]).mean()) if slots else 0.0
        rec = dataset.record(i)
        out.append(
            {
                "rgb_before": rec["rgb"],
                "rgb_after": nxt["rgb"],
                "intrinsics": rec["intrinsics"],
                "keypoints": p["keypoints"][0].cpu().numpy(),
                "target": target,
                "predicted": pred,
                "slots": slots,
                "action": a,
                "error": err,
            }
        )
    return out


def rollout_plot(table: dict, out: Path, title: str = "") -> None:
    """Keypoint error against the number of open-loop steps k (train_nie.open_loop's table)."""
    steps = [k for k in table if isinstance(k, int)]
    fig, ax = plt.subplots(figsize=(5, 3.5))
    lines = (("nie", "o-", "NIE"), ("static", "s--", "static"), ("egomotion", "^:", "ego-motion only"))
    for name, style, label in lines:
        ax.plot(steps, [table[k][name] for k in steps], style, label=label)
    ax.set_xlabel("open-loop steps k")
    ax.set_ylabel("keypoint L1 (m per coordinate)")
    ax.set_xticks(steps)
    ax.set_title(title, fontsize=9)
    ax.legend()
    fig.tight_layout()
    save_figure_atomic(fig, out, dpi=120)

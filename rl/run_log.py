"""What ``rl.train`` logs per PPO update: ``metrics.csv``, TensorBoard and the progress bar.

``metrics.csv`` holds each update once, also across stops and resumes: resuming
drops the rows a stopped run wrote after its checkpoint, and TensorBoard
readers hide that run's later events (``purge_step``). Without a checkpoint to
resume from, an existing ``metrics.csv`` is kept under another name.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np
from tqdm import tqdm

METRICS_COLUMNS = [
    "update",
    "global_step",
    "steps_per_s",
    "env_s",
    "learner_s",
    "episodes",
    "success",
    "spl",
    "fdt",
    "reward",
    "lr",
    "policy_loss",
    "value_loss",
    "entropy",
    "nie_loss",
    "cpca_loss",
    "end_loss",  # the End term (ppo.end_imitation), blank without it
    # diagnostics (rl.ppo.update): every update
    "grad_norm",  # of the summed gradient, before the clip
    "clip_factor",  # what the clip multiplied it by (1: not clipped)
    "explained_variance",  # of the returns by the rollout's values
    "object_share",  # transitions whose observation holds an observed object (NIE models)
    # and every diagnostics_every updates (blank between): each term's gradient norm on the shared
    # encoder and on the engine, their cosine on the encoder, the share of Adam steps eps dominates
    "ppo_grad_encoder",
    "nie_grad_encoder",
    "ppo_grad_engine",
    "nie_grad_engine",
    "grad_cosine_encoder",
    "adam_eps_share",
]
DIAGNOSTICS = METRICS_COLUMNS[METRICS_COLUMNS.index("grad_norm") :]
RECENT_EPISODES = 100  # train SR, SPL, FDT are means over the last this many episodes


class RunLog:
    """Rank 0's logs of a run (the other ranks keep none)."""

    def __init__(self, out: Path, resumed_at: int | None, global_step: int, total_steps: int, desc: str, show: bool):
        """``resumed_at``: the checkpoint's update when resuming, None for a fresh start."""
        from torch.utils.tensorboard import SummaryWriter

        self.file, self.writer = open_metrics(out / "metrics.csv", resumed_at)
        # readers hide earlier events from this step on: those a stopped run logged after its checkpoint
        self.tb = SummaryWriter(out / "tensorboard", purge_step=global_step + 1 if resumed_at is not None else 0)
        self.bar = tqdm(total=total_steps, initial=global_step, unit="step", desc=desc, disable=not show)
        self.recent: list[dict] = []

    def record(self, update: int, global_step: int, steps: int, timing: tuple, episodes: list, values: dict):
        """One update: ``timing`` (wall, env) seconds, ``episodes`` the metrics of those that ended,
        ``values`` the losses with ``lr`` and ``reward`` (summed over the rollout, per env)."""
        wall, env_s = timing
        self.recent = (self.recent + episodes)[-RECENT_EPISODES:]
        sr, spl, fdt = (
            float(np.mean([m[k] for m in self.recent])) if self.recent else float("nan")
            for k in ("success", "spl", "fdt")
        )
        sps = steps / wall
        losses = [values["policy"], values["value"], values["entropy"]]
        losses += [values.get("nie", ""), values.get("cpca", ""), values.get("end", "")]
        row = [update, global_step, f"{sps:.1f}", f"{env_s:.3f}", f"{wall - env_s:.3f}", len(self.recent), sr, spl, fdt]
        diagnostics = [values.get(k, "") for k in DIAGNOSTICS]
        self.writer.writerow([*row, values["reward"], values["lr"], *losses, *diagnostics])
        self.file.flush()
        for k, v in values.items():
            if k in DIAGNOSTICS:
                self.tb.add_scalar(f"diagnostics/{k}", v, global_step)
            elif k not in ("lr", "reward"):
                self.tb.add_scalar(f"loss/{k}", v, global_step)
        self.tb.add_scalar("train/success", sr, global_step)
        self.tb.add_scalar("train/spl", spl, global_step)
        self.tb.add_scalar("train/steps_per_s", sps, global_step)
        self.bar.update(steps)
        self.bar.set_postfix(sps=f"{sps:.0f}", SR=f"{sr:.2f}", eps=len(self.recent))

    def close(self) -> None:
        self.bar.close()
        self.file.close()
        self.tb.close()


def read_metrics(path: Path, columns=METRICS_COLUMNS) -> list[dict[str, float | None]]:
    """metrics.csv's rows as numbers: ``columns`` of each (an older file's missing ones and blank or
    non-finite cells are None: no episode had ended yet, or the column was not logged that update)."""
    with open(path, newline="") as f:
        return [{k: _number(row.get(k)) for k in columns} for row in csv.DictReader(f)]


def _number(cell: str | None) -> float | None:
    if cell in (None, ""):
        return None
    value = float(cell)
    return value if math.isfinite(value) else None


def open_metrics(path: Path, resumed_at: int | None = None):
    """metrics.csv for appending, so that it holds each update once.

    ``resumed_at``: the checkpoint's update when resuming. Rows past it (what
    a stopped run wrote after its last checkpoint, to be trained again) are
    dropped, keeping the last row of any update written twice. ``None``: a
    fresh start; rows already there are kept under another name. A file with
    other columns (from an older rl.train) is kept aside as well.
    """
    if path.exists() and path.stat().st_size:
        with open(path, newline="") as f:
            header, *rows = list(csv.reader(f))
        if header != METRICS_COLUMNS:
            kept = keep_aside(path, "old-columns")
            print(f"{path} had other columns; kept it as {kept} and started a new one")
        elif resumed_at is None and rows:
            kept = keep_aside(path, "before-restart")
            print(f"{path}: no checkpoint to resume from (or resume=false); kept its {len(rows)} rows as {kept}")
        elif resumed_at is not None:
            drop_rows_after(path, rows, resumed_at)
    f = open(path, "a", newline="")
    writer = csv.writer(f)
    if f.tell() == 0:
        writer.writerow(METRICS_COLUMNS)
    return f, writer


def keep_aside(path: Path, why: str) -> Path:
    """Rename ``metrics.csv`` to ``metrics.<why>.csv`` (or ``...-2.csv``, ...: an older one stays)."""
    kept, k = path.with_name(f"{path.stem}.{why}{path.suffix}"), 1
    while kept.exists():
        k += 1
        kept = path.with_name(f"{path.stem}.{why}-{k}{path.suffix}")
    path.rename(kept)
    return kept


def drop_rows_after(path: Path, rows: list[list[str]], update_index: int) -> None:
    """Rewrite metrics.csv (atomically) with one row per update up to ``update_index``."""
    from data.atomic import write_text_atomic

    whole = [r for r in rows if len(r) == len(METRICS_COLUMNS) and r[0].isdigit()]  # not a row cut by a kill
    last = {int(r[0]): r for r in whole}  # a row written again after a resume replaces the first one
    keep = [last[u] for u in sorted(last) if u <= update_index]
    if keep == rows:
        return
    text = io.StringIO()
    csv.writer(text).writerows([METRICS_COLUMNS, *keep])
    write_text_atomic(path, text.getvalue())
    print(f"{path}: kept one row per update up to the checkpoint's {update_index}, dropped {len(rows) - len(keep)}")

"""What lets a training run be killed at any moment and resumed from ``last.ckpt``.

- Checkpoints are written atomically (:class:`AtomicCheckpointIO`), so a kill
  never leaves a torn ``last.ckpt``; one damaged otherwise is refused in one
  line before Lightning reads it (:func:`read_resume_checkpoint`).
- ``logs/metrics.csv`` (:class:`MetricsCSV`) is written a row at a time, and
  each checkpoint records how many rows precede it (:class:`LogRowsInCheckpoint`).
  A resumed run keeps those rows and drops the ones logged after the
  checkpoint, which it logs again: no row is lost or doubled. (Lightning's
  CSVLogger deletes the file when a run starts in its folder, and buffers rows.)
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import torch
from lightning.pytorch.callbacks import Callback
from lightning.pytorch.core.saving import save_hparams_to_yaml
from lightning.pytorch.loggers.logger import Logger
from lightning.pytorch.plugins.io import TorchCheckpointIO
from lightning.pytorch.utilities.rank_zero import rank_zero_only

from cli import UsageError
from data.atomic import atomic_path, write_text_atomic
from data.torch_file import TorchFileError, load_torch_file

ROWS_KEY = "metrics_csv_rows"  # in a checkpoint: how many metrics.csv rows were logged before it


class CheckpointError(UsageError):
    pass


class AtomicCheckpointIO(TorchCheckpointIO):
    """Each checkpoint goes to a temporary name beside its final one, is fsynced and renamed.

    Lightning's own save stages the file in the system temp folder and moves it,
    which is a copy, not a rename, when that is another filesystem (a tmpfs /tmp).
    """

    def save_checkpoint(self, checkpoint, path, storage_options=None) -> None:
        with atomic_path(path) as tmp:
            torch.save(checkpoint, tmp)


def read_resume_checkpoint(path: Path) -> dict:
    """The checkpoint a run resumes from, checked whole (every zip member's CRC) and loaded.

    A damaged one is not recovered from automatically: resuming from best.ckpt
    would silently drop the epochs after it, starting over would silently drop
    the run. The error says how to do either.
    """
    fix = f"to start over, delete the run folder {path.parent.parent}"
    if path.with_name("best.ckpt").exists():
        fix += f"; to resume from the best epoch instead, copy best.ckpt over {path.name}"
    try:  # as Lightning loads it to resume (weights_only=False): nothing refused that it would accept
        return load_torch_file(path, fix)
    except TorchFileError as err:
        raise CheckpointError(str(err).replace("truncated or corrupt (", "truncated or corrupt checkpoint (")) from None


class MetricsCSV(Logger):
    """``<out>/logs/metrics.csv``: each row written as it is logged, the first ``keep`` rows
    of an existing file kept. Columns as Lightning's CSVLogger: epoch, step and the metrics,
    sorted; a new metric rewrites the file (atomically) with the wider header."""

    def __init__(self, out: str | Path, keep: int = 0):
        super().__init__()
        self._out = Path(out)
        self.path = self._out / "logs" / "metrics.csv"
        self._keep = keep
        self._rows: list[dict] | None = None  # read on first use, when the trainer has set the rank
        self._columns: list[str] = []

    @property
    def name(self) -> str:
        return "logs"

    @property
    def version(self) -> str:
        return ""

    @property
    def save_dir(self) -> str:
        return str(self._out)

    @property
    def log_dir(self) -> str:
        return str(self.path.parent)

    @property
    def rows(self) -> list[dict]:
        if self._rows is None:
            self._load()
        return self._rows

    def _load(self) -> None:
        self._rows = read_rows(self.path)[: self._keep]
        self._columns = sorted(set().union(*self._rows))
        if rank_zero_only.rank == 0:
            self._rewrite()

    @rank_zero_only
    def log_hyperparams(self, params, *args, **kwargs) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        save_hparams_to_yaml(self.path.parent / "hparams.yaml", params)

    @rank_zero_only
    def log_metrics(self, metrics: dict, step: int | None = None) -> None:
        row = {**metrics, "step": step}
        self.rows.append(row)
        if set(row) <= set(self._columns):
            with open(self.path, "a", newline="") as f:
                csv.DictWriter(f, self._columns, lineterminator="\n").writerow(row)
        else:
            self._columns = sorted(set(self._columns) | set(row))
            self._rewrite()

    @rank_zero_only
    def finalize(self, status: str) -> None:
        if self._rows is None:
            self._load()  # trims the file, also when this run logged nothing

    def _rewrite(self) -> None:
        text = io.StringIO()
        if self._columns:
            writer = csv.DictWriter(text, self._columns, lineterminator="\n")
            writer.writeheader()
            writer.writerows(self._rows)
        write_text_atomic(self.path, text.getvalue())


def read_rows(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


class LogRowsInCheckpoint(Callback):
    """Stores in each checkpoint how many metrics.csv rows were logged before it."""

    def __init__(self, metrics_log: MetricsCSV):
        self.metrics_log = metrics_log

    def on_save_checkpoint(self, trainer, pl_module, checkpoint: dict) -> None:
        checkpoint[ROWS_KEY] = len(self.metrics_log.rows)

"""The preamble every resumable Lightning run shares (``train_nie``, ``train_seg``): its folder has one
owner, knows what made it, and resumes only the run it holds.

``out/run.json`` records the dataset (its manifest's fingerprint) and the settings that change the
result. A rerun with the same ``out`` and other values of them is refused, naming each difference,
instead of resuming a checkpoint trained on something else; so is a ``max_epochs`` below what the
checkpoint reached. Settings outside ``result_keys`` (epochs, progress bars, workers, export paths)
may change between runs.
"""

from __future__ import annotations

import contextlib
import json
from dataclasses import asdict, dataclass, is_dataclass
from pathlib import Path

from cli import UsageError
from data.atomic import own_folder, remove_stale_temporaries, write_json_atomic
from training.resume import ROWS_KEY, read_resume_checkpoint

IDENTITY_FILE = "run.json"


@dataclass
class RunFolder:
    data: Path  # the dataset trained on
    manifest: dict  # its manifest
    out: Path
    last: Path  # the checkpoint a rerun resumes from
    resume: bool  # whether this run resumes it
    keep_rows: int  # metrics.csv rows logged before that checkpoint


@contextlib.contextmanager
def resumable_run(cfg, result_keys: tuple[str, ...]):
    """Read ``cfg.data``'s manifest (a clear error if it is no finished dataset), hold ``cfg.out``
    for the run (a second process gets "in use by pid N"), check it holds this run, say whether and
    from where it resumes, and set the torch threads and the seeds as every trainer does. ``cfg``: the
    command's dataclass (TrainNIEConfig, TrainSegConfig)."""
    import lightning as L
    import torch

    from data.readers import load_manifest

    data = Path(cfg.data)
    manifest = load_manifest(data)
    out = Path(cfg.out)
    identity = {"dataset": str(cfg.data), "dataset_fingerprint": manifest["fingerprint"]}
    identity["settings"] = {k: _plain(getattr(cfg, k)) for k in result_keys}
    with own_folder(out):
        check_identity(out, identity)
        last = out / "checkpoints" / "last.ckpt"
        resume = last.exists() and cfg.resume
        keep_rows = 0
        if resume:  # a damaged checkpoint is refused here, in one line
            ckpt = read_resume_checkpoint(last)
            keep_rows = ckpt.get(ROWS_KEY, 0)  # 0 for one saved before rows were counted
            reached = ckpt.get("epoch", -1) + 1
            if reached > cfg.max_epochs:
                raise UsageError(
                    f"out={out} already holds {reached} epochs, beyond max_epochs={cfg.max_epochs}: ask for "
                    f"max_epochs>={reached} to go on, or use another out="
                )
        remove_stale_temporaries(out / "checkpoints")  # of a save that was killed
        write_json_atomic(out / IDENTITY_FILE, identity)
        if cfg.torch_threads:
            torch.set_num_threads(cfg.torch_threads)
        L.seed_everything(cfg.seed, workers=True)
        yield RunFolder(data, manifest, out, last, resume, keep_rows)


def _plain(value):
    """A setting as run.json holds it: a nested dataclass as its dict."""
    return asdict(value) if is_dataclass(value) else value


def check_identity(out: Path, identity: dict) -> None:
    """Refuse a folder whose run.json says it holds a run of another dataset or other settings."""
    path = out / IDENTITY_FILE
    if not path.exists() or not (out / "checkpoints").exists():
        return
    try:
        held = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return  # unreadable: a kill during its first write; the checkpoint's own check still applies
    differ = []
    if held.get("dataset_fingerprint") != identity["dataset_fingerprint"]:
        differ.append(
            f"dataset {held.get('dataset')} (fingerprint {str(held.get('dataset_fingerprint'))[:12]}), "
            f"not {identity['dataset']} ({identity['dataset_fingerprint'][:12]})"
        )
    for key, value in identity["settings"].items():
        if key in held.get("settings", {}) and held["settings"][key] != value:
            differ.append(f"{key}={held['settings'][key]!r}, not {value!r}")
    if differ:
        raise UsageError(
            f"out={out} holds a run made with {'; '.join(differ)}: use another out=, or delete that folder to "
            "start this run there"
        )


def check_export(path, fmt: str, what: str, same: dict, force: bool) -> None:
    """Refuse, before anything is trained, to write an export over a file this command did not make for
    the same thing: another format (an rl policy where an engine goes), or one of another dataset or
    architecture (``same``: the fields the file must hold with these values). ``force`` writes anyway."""
    from data.torch_file import TorchFileError, load_torch_file

    path = Path(path) if path else None
    if force or path is None or not path.exists():
        return
    if path.is_dir():
        raise UsageError(f"export={path} is a folder; give a file's path, e.g. export={path / 'model.pt'}")
    fix = "give another export=, or force=true to replace it"
    try:
        blob = load_torch_file(path, fix)
    except TorchFileError:
        raise UsageError(f"export={path} holds something that is no torch file of this project; {fix}") from None
    found = blob.get("format") if isinstance(blob, dict) else type(blob).__name__
    if found != fmt:
        raise UsageError(f"export={path} holds a {found} file, not a {what} ({fmt}); {fix}")
    differ = [f"{k}={blob.get(k)!r} there, {v!r} here" for k, v in same.items() if blob.get(k) != v]
    if differ:
        raise UsageError(f"export={path} holds a {what} of another run ({'; '.join(differ)}); {fix}")

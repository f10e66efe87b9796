"""Reading a torch file a user named, so that a damaged one is one line naming it and saying what to do.

``torch.load`` checks no CRC (flipped bytes load as other weights) and fails on a truncated or
foreign file with one of many exceptions (UnpicklingError, "PytorchStreamReader failed", EOFError,
"unsupported pickle protocol", a bare [Errno 22]), none naming the file. Every project reader of a
model, a policy or a checkpoint goes through :func:`load_torch_file`.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import torch

from cli import MissingInput, UsageError


class TorchFileError(UsageError):
    """A torch file is missing, truncated, corrupt or not one torch wrote."""


def load_torch_file(path: str | Path, fix: str, map_location="cpu") -> object:
    """``torch.load(path)`` with every zip member's CRC checked first; a damaged file raises
    :class:`TorchFileError` naming the file, what is wrong and ``fix`` (what the user can do)."""
    path = Path(path)
    if not path.is_file():
        raise MissingInput(f"{path}: no such file; {fix}")
    try:
        with zipfile.ZipFile(path) as archive:
            bad = archive.testzip()
        if bad is not None:
            raise zipfile.BadZipFile(f"bad CRC-32 in {bad.split('/', 1)[-1]}")
        return torch.load(path, map_location=map_location, weights_only=False)
    except Exception as err:  # zipfile, pickle and torch raise many kinds; each means a damaged file
        reason = str(err).strip().splitlines()[0].split(". ")[0] if str(err).strip() else type(err).__name__
        raise TorchFileError(f"{path}: truncated or corrupt ({reason}); {fix}") from None

"""Read transition records from either format, shard by shard or whole datasets.

Both formats give back identical records (see data.schema); which one a
caller reads is a matter of speed (Parquet) or convenience (MCAP).
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

from cli import MissingInput
from data.atomic import held_by
from data.errors import DatasetError, ShardError
from data.mcap_io import iter_mcap_records
from data.parquet_io import ParquetShard

FORMAT_OF_SUFFIX = {".parquet": "parquet", ".mcap": "mcap"}
MANIFEST = "manifest.json"


def iter_shard(path: str | Path) -> Iterator[dict]:
    """Records of one shard, by file suffix."""
    path = Path(path)
    fmt = FORMAT_OF_SUFFIX.get(path.suffix)
    if fmt == "parquet":
        yield from ParquetShard(path)
    elif fmt == "mcap":
        yield from iter_mcap_records(path)
    else:
        raise ShardError(path, f"unknown shard type {path.suffix!r}", "expected .parquet or .mcap")


def load_manifest(root: str | Path) -> dict:
    """A finished dataset's manifest.json; every way it can be wrong is a one-line error naming the path."""
    root = Path(root)
    path = root / MANIFEST
    if root.exists() and not root.is_dir():
        raise DatasetError(root, "not a directory", "pass a dataset directory, one made by `python -m collect`")
    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError:
        if pids := collectors(root):
            raise DatasetError(
                root,
                f"being collected by pid {', '.join(map(str, pids))} (no {MANIFEST} until every shard is done)",
                "wait for it to finish",
            ) from None
        raise MissingInput(
            f"{root} has no {MANIFEST}: it is not a finished dataset; rerun the collect command that made it"
        ) from None
    except ValueError as err:  # JSON syntax, or bytes that are not UTF-8
        raise DatasetError(path, f"truncated or corrupt ({err})") from None
    if not isinstance(manifest, dict) or not isinstance(manifest.get("shards"), list):
        raise DatasetError(path, "corrupt (no list of shards)")
    return manifest


def collectors(root: Path) -> list[int]:
    """The pids of the collectors working on a dataset now (each holds its shard's lock)."""
    held = (held_by(lock) for lock in sorted((root / "shards").glob(".shard-*.lock")))
    return sorted({pid for pid in held if pid is not None})


def shard_files(root: str | Path, fmt: str) -> list[Path]:
    """The shard files of one format that a dataset's manifest lists, in order;
    a one-line error when the dataset is not a finished one or has none."""
    root = Path(root)
    manifest = load_manifest(root)
    listed = [s["files"][fmt] for s in manifest["shards"] if fmt in s["files"]]
    files = [root / f["path"] for f in listed]
    for path, entry in zip(files, listed):  # a shard replaced or cut since (cheap: sizes; data.validate: hashes)
        if entry.get("bytes") is not None and path.is_file() and path.stat().st_size != entry["bytes"]:
            raise ShardError(
                path,
                f"{path.stat().st_size} bytes, the manifest says {entry['bytes']}: not the shard it lists",
                "run `python -m data.validate dataset=DIR` and rerun the command that made the dataset",
            )
    if not files:
        have = sorted({f for s in manifest["shards"] for f in s["files"]})
        hint = "; add them with `python -m data.convert dataset=DIR`" if fmt == "parquet" and "mcap" in have else ""
        raise MissingInput(f"{root} has no {fmt} shards (it has: {', '.join(have) or 'none'}){hint}")
    return files


def iter_dataset(root: str | Path, fmt: str = "parquet") -> Iterator[dict]:
    """Every record of a dataset, shard by shard."""
    for path in shard_files(root, fmt):
        yield from iter_shard(path)

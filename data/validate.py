"""``python -m data.validate DATASET``: check a dataset against its manifest.

Checks: the manifest's schema version is known; every listed shard exists with
the listed size and sha256; Parquet files open, have the schema's columns and
the listed row count and decode with page checksums verified; MCAP files read
with CRC validation and hold the listed rows; no unlisted or partial files.
Exits 0 when everything holds, 1 with one line per problem otherwise.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from data.atomic import TMP_SUFFIX, sha256_of
from data.errors import ShardError
from data.mcap_io import validate_mcap
from data.parquet_io import ParquetShard
from data.readers import load_manifest
from data.schema import SchemaError, check_version


def validate_dataset(root: str | Path) -> tuple[list[str], dict]:
    """Returns (problems, summary)."""
    root = Path(root)
    problems: list[str] = []
    try:
        manifest = load_manifest(root)
        check_version(manifest.get("schema_version"), str(root / "manifest.json"))
    except (FileNotFoundError, ValueError, SchemaError) as err:
        return [str(err)], {}
    listed = set()
    rows = {"parquet": 0, "mcap": 0}
    for shard in manifest["shards"]:
        for fmt, info in shard["files"].items():
            path = root / info["path"]
            listed.add(path.resolve())
            if not path.exists():
                problems.append(f"{path}: missing (listed in the manifest)")
                continue
            if path.stat().st_size != info["bytes"]:
                problems.append(f"{path}: {path.stat().st_size} bytes, the manifest says {info['bytes']} (truncated?)")
            elif sha256_of(path) != info["sha256"]:
                problems.append(f"{path}: sha256 differs from the manifest (corrupted)")
            try:
                n = _read_all(path, fmt)
            except (ShardError, SchemaError) as err:
                problems.append(str(err))
                continue
            if n != shard["rows"]:
                problems.append(f"{path}: {n} rows, the manifest says {shard['rows']}")
            rows[fmt] += n
    for sub in ("parquet", "mcap"):
        for path in sorted((root / sub).glob("*")) if (root / sub).exists() else []:
            if path.name.endswith(TMP_SUFFIX):
                problems.append(f"{path}: partial file of an interrupted run (the collector removes it on rerun)")
            elif path.resolve() not in listed:
                problems.append(f"{path}: not listed in the manifest")
    summary = {
        "shards": len(manifest["shards"]),
        "rows": manifest["rows"],
        **{f"{k}_rows_read": v for k, v in rows.items()},
    }
    return problems, summary


def _read_all(path: Path, fmt: str) -> int:
    if fmt == "parquet":
        shard = ParquetShard(path)
        for g in range(shard.num_row_groups):
            shard.read_table(g)  # decompresses every page, verifying its CRC
        return shard.num_rows
    return validate_mcap(path)["rows"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m data.validate", description=__doc__.split("\n\n")[0])
    parser.add_argument("dataset", help="dataset directory (holds manifest.json)")
    args = parser.parse_args(argv)
    problems, summary = validate_dataset(args.dataset)
    for p in problems:
        print(f"problem: {p}")
    if problems:
        print(f"{args.dataset}: {len(problems)} problem(s)")
        return 1
    print(
        f"{args.dataset}: ok ({summary['shards']} shards, {summary['rows']} rows; "
        + ", ".join(
            f"{k.removesuffix('_rows_read')} {v} rows read"
            for k, v in summary.items()
            if k.endswith("_rows_read") and v
        )
        + ")"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

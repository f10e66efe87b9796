"""``python -m data.validate dataset=DIR``: check a dataset against its manifest.

Checks: the manifest's schema version is known; every listed shard exists with
the listed size and sha256; Parquet files open, have the schema's columns and
the listed row count and decode with page checksums verified; MCAP files read
with CRC validation and hold the listed rows; each shard's completion record
(``shards/shard-NNNNN.json``) is present, readable and agrees with the
manifest (fingerprint, rows, files, episodes); the dataset card (README.md)
is present and stats.json reads; no unlisted or partial files.
Exits 0 when everything holds, 1 with one line per problem otherwise (also
when DIR is not a dataset directory).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from cli import UsageError, run_main
from cli.args import settings
from data.atomic import TMP_SUFFIX, sha256_of
from data.errors import ShardError
from data.mcap_io import validate_mcap
from data.parquet_io import ParquetShard
from data.readers import load_manifest
from data.schema import SchemaError, check_version

# Rewrites whatever the collector writes: shard files and their records are
# collected again when they do not match; manifest, stats and card are rebuilt.
RERUN = "rerun the collect command that made the dataset to rewrite it"


def validate_dataset(root: str | Path) -> tuple[list[str], dict]:
    """Returns (problems, summary)."""
    root = Path(root)
    try:
        manifest = load_manifest(root)
        check_version(manifest.get("schema_version"), str(root / "manifest.json"))
    except (FileNotFoundError, ValueError, SchemaError) as err:
        return [str(err)], {}
    listed: set[Path] = set()
    problems, rows = _check_shard_files(root, manifest, listed)
    problems += _check_sidecars(root, manifest, listed)
    problems += _check_card_and_stats(root)
    for sub in ("parquet", "mcap", "shards"):
        for path in sorted((root / sub).glob("*")) if (root / sub).exists() else []:
            if path.name.endswith(TMP_SUFFIX):
                problems.append(f"{path}: partial file of an interrupted run (the collector removes it on rerun)")
            elif path.name.startswith("."):
                continue  # not data: e.g. a collector's lock, shards/.shard-00003.lock
            elif path.resolve() not in listed:
                problems.append(f"{path}: not listed in the manifest")
    summary = {
        "shards": len(manifest["shards"]),
        "rows": manifest["rows"],
        **{f"{k}_rows_read": v for k, v in rows.items()},
    }
    return problems, summary


def _check_shard_files(root: Path, manifest: dict, listed: set[Path]) -> tuple[list[str], dict]:
    """Each listed shard file: size, sha256, and every row readable. Returns (problems, rows read per format)."""
    problems: list[str] = []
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
    return problems, rows


def _check_sidecars(root: Path, manifest: dict, listed: set[Path]) -> list[str]:
    """Each shard's completion record agrees with the manifest: the collector trusts
    these records on resume and rebuilds the manifest from them."""
    problems = []
    for shard in manifest["shards"]:
        path = root / "shards" / f"shard-{shard['index']:05d}.json"  # as collect.shard.sidecar_path names it
        listed.add(path.resolve())
        try:
            record = _read_json(path, f"the completion record of shard {shard['index']}")
        except ValueError as err:
            problems.append(str(err))
            continue
        if record.get("fingerprint") != manifest.get("fingerprint"):
            problems.append(
                f"{path}: fingerprint {record.get('fingerprint')!r}, the manifest says "
                f"{manifest.get('fingerprint')!r}; {RERUN}"
            )
        for key in ("rows", "files", "episodes"):
            if record.get(key) != shard.get(key):
                problems.append(f"{path}: {key} differ from the manifest's entry; {RERUN}")
    return problems


def _check_card_and_stats(root: Path) -> list[str]:
    problems = []
    if not (root / "README.md").is_file():
        problems.append(f"{root / 'README.md'}: missing (the dataset card); {RERUN}")
    try:
        _read_json(root / "stats.json", "the dataset's statistics")
    except ValueError as err:
        problems.append(str(err))
    return problems


def _read_json(path: Path, what: str) -> dict:
    """A JSON object, or a ValueError naming the file and saying what is wrong with it."""
    try:
        obj = json.loads(path.read_text())
    except FileNotFoundError:
        raise UsageError(f"{path}: missing ({what}); {RERUN}") from None
    except ValueError as err:  # JSON syntax, or bytes that are not UTF-8
        raise UsageError(f"{path}: truncated or corrupt ({err}); {RERUN}") from None
    if not isinstance(obj, dict):
        raise UsageError(f"{path}: corrupt (not a JSON object); {RERUN}")
    return obj


def _read_all(path: Path, fmt: str) -> int:
    if fmt == "parquet":
        shard = ParquetShard(path)
        for g in range(shard.num_row_groups):
            shard.read_table(g)  # decompresses every page, verifying its CRC
        return shard.num_rows
    return validate_mcap(path)["rows"]


@dataclass
class ValidateConfig:
    """Every setting of ``python -m data.validate``."""

    dataset: str = "???"  # dataset directory (holds manifest.json)


def main(argv: list[str] | None = None) -> int:
    args = settings(ValidateConfig, argv, "data.validate", positional="dataset")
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
    run_main(main)

"""``python -m data.convert dataset=DIR [force=true]``: add Parquet shards made from the MCAP shards.

For a dataset collected with ``format=mcap``, each MCAP shard is read (CRCs
checked) and written as a Parquet shard with the same records; the shard's
sidecar and the manifest are updated to list the new files. Shards that
already have Parquet are left alone unless ``force=true``.
"""

from __future__ import annotations

import contextlib
import json
from dataclasses import dataclass
from pathlib import Path

from cli import run_main
from cli.args import settings
from data.atomic import atomic_path, sha256_of, write_json_atomic
from data.card import write_card
from data.errors import ShardError
from data.mcap_io import iter_mcap_records
from data.parquet_io import ParquetShardWriter
from data.readers import load_manifest


def convert(root: str | Path, force: bool = False) -> int:
    """Returns the number of shards converted.

    All or nothing: every shard to convert is read whole (CRCs checked) and written to a temporary
    beside its final name first; only when all of them are good are they renamed into place and the
    sidecars, the manifest and the card updated. A damaged MCAP shard stops it with the dataset as it was.
    """
    root = Path(root)
    manifest = load_manifest(root)
    for shard in manifest["shards"]:  # every input checked before the first write
        if "mcap" not in shard["files"]:
            raise ShardError(root / "manifest.json", f"shard {shard['index']} has no MCAP file to convert from")
    todo = [s for s in manifest["shards"] if force or "parquet" not in s["files"]]
    with contextlib.ExitStack() as staged:  # leaving it on an error removes every temporary; on success renames
        written = []
        for shard in todo:
            src = root / shard["files"]["mcap"]["path"]
            dst = root / "parquet" / src.with_suffix(".parquet").name
            tmp = staged.enter_context(atomic_path(dst))
            with ParquetShardWriter(tmp, {"shard": shard["index"], "converted_from": src.name}) as w:
                for record in iter_mcap_records(src):
                    w.write(record)
            if w.rows != shard["rows"]:
                raise ShardError(src, f"{w.rows} records, the manifest says {shard['rows']}")
            written.append((shard, src, dst, tmp))
        files = {
            id(shard): {"bytes": Path(tmp).stat().st_size, "sha256": sha256_of(tmp)} for shard, _, _, tmp in written
        }
    for shard, src, dst, _ in written:  # all renamed into place: now the records that list them
        shard["files"]["parquet"] = {"path": str(dst.relative_to(root))} | files[id(shard)]
        sidecar = root / "shards" / f"{src.stem}.json"
        if sidecar.exists():
            info = json.loads(sidecar.read_text())
            info["files"]["parquet"] = shard["files"]["parquet"]
            write_json_atomic(sidecar, info)
    if written:
        write_json_atomic(root / "manifest.json", manifest)
        write_card(root, manifest, json.loads((root / "stats.json").read_text()))
    return len(written)


@dataclass
class ConvertConfig:
    """Every setting of ``python -m data.convert``."""

    dataset: str = "???"  # dataset directory collected with format=mcap
    force: bool = False  # rewrite Parquet shards that exist already


def main(argv: list[str] | None = None) -> int:
    args = settings(ConvertConfig, argv, "data.convert", positional="dataset")
    n = convert(args.dataset, args.force)
    print(f"{args.dataset}: converted {n} shard(s) from MCAP to Parquet")
    return 0


if __name__ == "__main__":
    run_main(main)

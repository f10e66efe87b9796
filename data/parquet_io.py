"""Parquet shards: the training store.

One row per transition, columns as in :mod:`data.schema`, in types that say
what they hold, so pyarrow, polars, duckdb and Hugging Face ``datasets`` read
correct arrays without this project's code:

- images and matrices are nested fixed-size lists whose type carries the shape
  (rgb ``uint8[H][W][3]``, depth ``float32[H][W]``, segmentation ``uint16[H][W]``,
  cameras ``float64[4][4]``); per-object arrays are lists of them;
- enumerations (``action``, ``object_category``) are int64 codes whose names are
  in the field metadata (``pushnav.names``) and in the Hugging Face features
  (``ClassLabel``) stored under the schema metadata key ``huggingface``;
- the file's key-value metadata holds the schema version and the shard's meta.

Parquet's zstd compresses the arrays; pages carry CRC checksums, verified on read.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from cli import UsageError
from data.errors import ShardError
from data.schema import FIELDS, SCHEMA_VERSION, SchemaError, check_version

ROW_GROUP_ROWS = 32  # small groups: the Dataset decodes one group at a time
_ARROW = {"str": pa.string(), "bool": pa.bool_(), "float32": pa.float32(), "float64": pa.float64()}
_ARROW |= {k: getattr(pa, k)() for k in ("int8", "int16", "int32", "int64", "uint8", "uint16")}


def _fixed(base: pa.DataType, shape, nullable: bool = False) -> pa.DataType:
    """Nested fixed-size lists of ``shape`` (outermost first).

    Images and matrices are declared never null at every level, which halves
    Parquet's decoding work (no definition levels); the other columns keep
    Arrow's default (nullable) so that their types equal those of the Hugging
    Face features and ``datasets`` takes our ``ClassLabel``s.
    """
    for d in reversed(shape):
        base = pa.list_(pa.field("element", base, nullable=nullable), d)
    return base


def arrow_type(field, height: int, width: int) -> pa.DataType:
    base = _ARROW[field.dtype]
    if field.kind == "scalar":
        return base
    sizes = {"H": height, "W": width}
    if field.kind in ("image", "vector"):
        return _fixed(base, [sizes.get(d, d) for d in field.shape])
    return pa.list_(pa.field("element", _fixed(base, field.shape[1:], nullable=True)))  # objects, list


def _hf_feature(field, height: int, width: int) -> dict:
    """The Hugging Face ``datasets`` feature of a column (as ``Features.to_dict`` writes it)."""
    if field.names is not None:
        leaf = {"_type": "ClassLabel", "names": list(field.names)}
    else:
        leaf = {"_type": "Value", "dtype": {"str": "string"}.get(field.dtype, field.dtype)}
    if field.kind == "scalar":
        return leaf
    sizes = {"H": height, "W": width}
    shape = [sizes.get(d, d) for d in field.shape]
    for d in reversed(shape):
        leaf = {"_type": "List", "feature": leaf} | ({"length": d} if isinstance(d, int) else {})
    return leaf


def arrow_schema(height: int, width: int, metadata: dict | None = None) -> pa.Schema:
    """The Parquet schema of a shard with H x W images, with Hugging Face features metadata."""
    fields = []
    for f in FIELDS:
        meta = {"pushnav.doc": f.doc} | ({"pushnav.names": json.dumps(list(f.names))} if f.names else {})
        array = f.kind in ("image", "vector")
        fields.append(pa.field(f.name, arrow_type(f, height, width), nullable=not array, metadata=meta))
    features = {f.name: _hf_feature(f, height, width) for f in FIELDS}
    kv = {"huggingface": json.dumps({"info": {"features": features}})} | (metadata or {})
    return pa.schema(fields, metadata=kv)


def _leaf_path(field) -> str:
    """The Parquet column path of an image's values, e.g. ``depth.list.element.list.element``."""
    return ".".join([field.name] + ["list.element"] * len(field.shape))


def _column(field, values: list, type_: pa.DataType) -> pa.Array:
    """One column of a row group from the records' values."""
    if field.kind in ("scalar", "list"):
        return pa.array(values, type=type_)
    if field.kind in ("image", "vector"):
        flat = np.concatenate([np.asarray(v, dtype=field.dtype).reshape(-1) for v in values])
        return _nest(pa.array(flat), type_)
    counts = np.array([len(v) for v in values])
    flat = np.concatenate([np.asarray(v, dtype=field.dtype).reshape(-1) for v in values])
    offsets = pa.array(np.concatenate([[0], np.cumsum(counts)]).astype(np.int32))
    return pa.ListArray.from_arrays(offsets, _nest(pa.array(flat), type_.value_type), type=type_)


def _nest(flat: pa.Array, type_: pa.DataType) -> pa.Array:
    """Wrap flat values in the fixed-size lists of ``type_`` (zero-copy)."""
    if not pa.types.is_fixed_size_list(type_):
        return flat
    return pa.FixedSizeListArray.from_arrays(_nest(flat, type_.value_type), type=type_)


def flat_values(column: pa.Array | pa.ChunkedArray) -> np.ndarray:
    """The innermost values of a (list of) fixed-size list column as one flat numpy array."""
    values = column.combine_chunks() if isinstance(column, pa.ChunkedArray) else column
    if pa.types.is_list(values.type):
        values = values.flatten()
    while pa.types.is_fixed_size_list(values.type):
        values = values.flatten()
    return values.to_numpy(zero_copy_only=False)


# ---------------------------------------------------------------- writer ----


class ParquetShardWriter:
    """Append records; row groups of ROW_GROUP_ROWS; ``close()`` finishes the file."""

    def __init__(self, path: str | Path, meta: dict):
        self.path = Path(path)
        self.meta = {"schema_version": SCHEMA_VERSION, **meta}
        self._pending: list[dict] = []
        self._writer: pq.ParquetWriter | None = None
        self.schema: pa.Schema | None = None
        self.rows = 0

    def write(self, record: dict) -> None:
        if self._writer is None:
            h, w = record["depth"].shape
            kv = {
                "pushnav.schema_version": str(SCHEMA_VERSION),
                "pushnav.image_height": str(h),
                "pushnav.image_width": str(w),
                "pushnav.meta": json.dumps(self.meta, sort_keys=True),
            }
            self.schema = arrow_schema(h, w, kv)
            self._writer = pq.ParquetWriter(
                self.path,
                self.schema,
                compression="zstd",
                compression_level=3,
                write_page_checksum=True,
                use_dictionary=["episode_id", "scene", "room_type", "split", "message"],
                # Parquet stores uint8/uint16 as 32-bit integers: splitting their bytes into
                # streams lets zstd drop the zero high bytes (and groups float exponents).
                column_encoding={_leaf_path(f): "BYTE_STREAM_SPLIT" for f in FIELDS if f.kind == "image"},
                write_statistics=["episode_id", "episode", "step", "scene", "split", "action"],
            )
        self._pending.append(record)
        self.rows += 1
        if len(self._pending) >= ROW_GROUP_ROWS:
            self._flush()

    def _flush(self) -> None:
        if not self._pending:
            return
        columns = [_column(f, [r[f.name] for r in self._pending], self.schema.field(f.name).type) for f in FIELDS]
        self._writer.write_table(pa.Table.from_arrays(columns, schema=self.schema), row_group_size=ROW_GROUP_ROWS)
        self._pending.clear()

    def close(self) -> None:
        if self._writer is None:
            raise UsageError(f"{self.path}: no records written; an empty shard is not a shard")
        self._flush()
        self._writer.close()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *_):
        if exc_type is None:
            self.close()
        elif self._writer is not None:
            self._writer.close()


# ---------------------------------------------------------------- reader ----


class ParquetShard:
    """Random access to a shard by row group, with decoding to records."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        try:
            self._file = pq.ParquetFile(self.path, page_checksum_verification=True)
            kv = {k.decode(): v.decode() for k, v in (self._file.schema_arrow.metadata or {}).items()}
        except (OSError, pa.ArrowException) as err:
            raise ShardError(self.path, f"not a readable Parquet file ({err})") from None
        try:
            check_version(kv.get("pushnav.schema_version"), str(self.path))
        except SchemaError as err:
            problem, _, fix = str(err).removeprefix(f"{self.path}: ").partition("; ")
            raise ShardError(self.path, problem, fix or "re-collect it with this code") from None
        self.height, self.width = int(kv["pushnav.image_height"]), int(kv["pushnav.image_width"])
        want = arrow_schema(self.height, self.width)
        if not self._file.schema_arrow.remove_metadata().equals(want.remove_metadata()):
            raise ShardError(self.path, "columns differ from the transition schema of this schema version")
        self.meta = json.loads(kv.get("pushnav.meta", "{}"))
        self.num_rows = self._file.metadata.num_rows
        self.num_row_groups = self._file.num_row_groups
        self.row_group_sizes = [self._file.metadata.row_group(i).num_rows for i in range(self.num_row_groups)]

    def read_table(self, row_group: int | None = None, columns=None, use_threads: bool = True) -> pa.Table:
        if row_group is not None and not 0 <= row_group < self.num_row_groups:
            raise IndexError(f"{self.path}: row group {row_group} of {self.num_row_groups}")
        try:
            if row_group is None:
                return self._file.read(columns=columns, use_threads=use_threads)
            return self._file.read_row_group(row_group, columns=columns, use_threads=use_threads)
        except (OSError, pa.ArrowException) as err:
            raise ShardError(self.path, f"corrupt data ({err})") from None

    def read_row_group(self, index: int) -> list[dict]:
        return table_to_records(self.read_table(index), self.height, self.width)

    def __iter__(self):
        for i in range(self.num_row_groups):
            yield from self.read_row_group(i)


def table_to_records(table: pa.Table, height: int, width: int) -> list[dict]:
    """Decode a table of transitions into record dicts (see data.schema)."""
    n = table.num_rows
    sizes = {"H": height, "W": width}
    cols = {}
    for f in FIELDS:
        col = table.column(f.name).combine_chunks()
        if f.kind in ("scalar", "list"):
            cols[f.name] = col.to_pylist()
        elif f.kind in ("image", "vector"):
            cols[f.name] = flat_values(col).astype(f.dtype).reshape(n, *(sizes.get(d, d) for d in f.shape))
        else:
            offsets = col.offsets.to_numpy()
            values = flat_values(col).astype(f.dtype).reshape(-1, *f.shape[1:])  # a writable copy
            cols[f.name] = [values[a:b] for a, b in zip(offsets[:-1], offsets[1:])]
    return [{name: cols[name][i] for name in cols} for i in range(n)]


def read_parquet_shard(path: str | Path) -> list[dict]:
    """All records of a shard, decoded."""
    return list(ParquetShard(path))

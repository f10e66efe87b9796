"""Parquet shards: the training store.

One row per transition, columns as in :mod:`data.schema`. Standard Arrow types
only, so ``pyarrow.dataset.dataset(DIR / "parquet")`` reads a dataset without
this project's code: images are ``binary`` columns whose bytes are described
by the file's key-value metadata (``pushnav.image_encoding``, height, width);
fixed-size vectors are fixed-size lists, per-object arrays are lists.

Image encodings: ``raw`` stores the arrays' bytes (row-major, little-endian;
rgb uint8 HxWx3, depth float32 HxW, segmentation uint16 HxW) and lets Parquet's
zstd compress them; ``png`` stores rgb and segmentation as PNG and depth raw.
Both are lossless. Pages carry CRC checksums, verified on read.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from data.errors import ShardError
from data.schema import BY_NAME, FIELDS, SCHEMA_VERSION, SchemaError, check_version

IMAGE_ENCODINGS = ("raw", "png")
ROW_GROUP_ROWS = 32  # small groups: the Dataset decodes one group at a time
_SCALAR_TYPES = {"str": pa.string(), "int8": pa.int8(), "int16": pa.int16(), "int32": pa.int32(), "int64": pa.int64()}
_SCALAR_TYPES |= {"bool": pa.bool_(), "float32": pa.float32(), "float64": pa.float64(), "uint8": pa.uint8()}
_SCALAR_TYPES |= {"uint16": pa.uint16()}


def _arrow_type(field) -> pa.DataType:
    base = _SCALAR_TYPES[field.dtype]
    if field.kind == "scalar":
        return base
    if field.kind == "image":
        return pa.binary()
    if field.kind == "vector":
        return pa.list_(base, int(np.prod(field.shape)))
    inner = field.shape[1:]  # objects: (N,) or (N, 7)
    return pa.list_(pa.list_(base, int(np.prod(inner)))) if inner else pa.list_(base)


ARROW_SCHEMA = pa.schema([pa.field(f.name, _arrow_type(f), nullable=False) for f in FIELDS])


# ---------------------------------------------------------------- images ----


def encode_image(name: str, array: np.ndarray, encoding: str) -> bytes:
    if encoding == "png" and name != "depth":
        img = array[..., ::-1] if name == "rgb" else array  # OpenCV writes BGR
        ok, buf = cv2.imencode(".png", np.ascontiguousarray(img), [cv2.IMWRITE_PNG_COMPRESSION, 1])
        if not ok:
            raise ValueError(f"PNG encoding of {name} failed")
        return buf.tobytes()
    return np.ascontiguousarray(array, dtype=np.dtype(BY_NAME[name].dtype).newbyteorder("<")).tobytes()


def decode_image(name: str, data: bytes, encoding: str, height: int, width: int) -> np.ndarray:
    f = BY_NAME[name]
    if encoding == "png" and name != "depth":
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise ValueError(f"{name}: PNG data does not decode")
        return np.ascontiguousarray(img[..., ::-1]) if name == "rgb" else img.astype(f.dtype, copy=False)
    shape = (height, width, 3) if name == "rgb" else (height, width)
    return np.frombuffer(data, dtype=np.dtype(f.dtype).newbyteorder("<")).reshape(shape).astype(f.dtype, copy=False)


# ---------------------------------------------------------------- writer ----


class ParquetShardWriter:
    """Append records; row groups of ROW_GROUP_ROWS; ``close()`` finishes the file."""

    def __init__(self, path: str | Path, meta: dict, image_encoding: str = "raw", height: int = 0, width: int = 0):
        if image_encoding not in IMAGE_ENCODINGS:
            raise ValueError(f"image_encoding={image_encoding!r}; valid: {', '.join(IMAGE_ENCODINGS)}")
        self.path = Path(path)
        self.encoding = image_encoding
        self.meta = {"schema_version": SCHEMA_VERSION, **meta}
        self._pending: list[dict] = []
        self._writer: pq.ParquetWriter | None = None
        self._size = (height, width)
        self.rows = 0

    def write(self, record: dict) -> None:
        if self._writer is None:
            h, w = record["depth"].shape
            self._size = (h, w)
            kv = {
                "pushnav.schema_version": str(SCHEMA_VERSION),
                "pushnav.image_encoding": self.encoding,
                "pushnav.image_height": str(h),
                "pushnav.image_width": str(w),
                "pushnav.meta": json.dumps(self.meta, sort_keys=True),
            }
            self._writer = pq.ParquetWriter(
                self.path,
                ARROW_SCHEMA.with_metadata(kv),
                compression="zstd",
                compression_level=3,
                write_page_checksum=True,
                use_dictionary=["episode_id", "scene", "room_type", "split"],
                write_statistics=["episode_id", "episode", "step", "scene", "split", "action"],
            )
        self._pending.append(record)
        self.rows += 1
        if len(self._pending) >= ROW_GROUP_ROWS:
            self._flush()

    def _flush(self) -> None:
        if not self._pending:
            return
        columns = {}
        for f in FIELDS:
            values = [r[f.name] for r in self._pending]
            if f.kind == "image":
                values = [encode_image(f.name, v, self.encoding) for v in values]
            elif f.kind == "vector":
                values = [np.asarray(v, dtype=f.dtype).ravel() for v in values]
            elif f.kind == "objects":
                values = [np.asarray(v, dtype=f.dtype).reshape(len(v), -1) if len(f.shape) > 1 else v for v in values]
                values = [list(v) if len(f.shape) > 1 else np.asarray(v, dtype=f.dtype) for v in values]
            columns[f.name] = pa.array(values, type=ARROW_SCHEMA.field(f.name).type)
        self._writer.write_table(pa.table(columns, schema=ARROW_SCHEMA), row_group_size=ROW_GROUP_ROWS)
        self._pending.clear()

    def close(self) -> None:
        if self._writer is None:
            raise ValueError(f"{self.path}: no records written; an empty shard is not a shard")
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
            raise ShardError(
                self.path, str(err).removeprefix(f"{self.path}: "), "re-collect it with this code"
            ) from None
        if self._file.schema_arrow.remove_metadata() != ARROW_SCHEMA:
            raise ShardError(self.path, "columns differ from the transition schema of this schema version")
        self.encoding = kv["pushnav.image_encoding"]
        self.height, self.width = int(kv["pushnav.image_height"]), int(kv["pushnav.image_width"])
        self.meta = json.loads(kv.get("pushnav.meta", "{}"))
        self.num_rows = self._file.metadata.num_rows
        self.num_row_groups = self._file.num_row_groups
        self.row_group_sizes = [self._file.metadata.row_group(i).num_rows for i in range(self.num_row_groups)]

    def read_table(self, row_group: int | None = None, columns=None) -> pa.Table:
        if row_group is not None and not 0 <= row_group < self.num_row_groups:
            raise IndexError(f"{self.path}: row group {row_group} of {self.num_row_groups}")
        try:
            if row_group is None:
                return self._file.read(columns=columns)
            return self._file.read_row_group(row_group, columns=columns)
        except (OSError, pa.ArrowException) as err:
            raise ShardError(self.path, f"corrupt data ({err})") from None

    def read_row_group(self, index: int) -> list[dict]:
        return table_to_records(self.read_table(index), self.encoding, self.height, self.width, self.path)

    def __iter__(self):
        for i in range(self.num_row_groups):
            yield from self.read_row_group(i)


def table_to_records(table: pa.Table, encoding: str, height: int, width: int, path=None) -> list[dict]:
    """Decode a table of transitions into record dicts (see data.schema)."""
    n = table.num_rows
    cols = {}
    for f in FIELDS:
        col = table.column(f.name).combine_chunks()
        if f.kind == "scalar":
            cols[f.name] = col.to_pylist()
        elif f.kind == "image":
            try:
                cols[f.name] = [decode_image(f.name, b, encoding, height, width) for b in col.to_pylist()]
            except ValueError as err:
                raise ShardError(path or "<table>", f"image does not decode: {err}") from None
        elif f.kind == "vector":
            cols[f.name] = col.flatten().to_numpy().astype(f.dtype).reshape(n, *f.shape)
        else:
            offsets = col.offsets.to_numpy()
            flat = col.flatten()
            flat = flat.flatten() if len(f.shape) > 1 else flat
            values = flat.to_numpy(zero_copy_only=False).astype(f.dtype)
            per = int(np.prod(f.shape[1:])) if len(f.shape) > 1 else 1
            cols[f.name] = [
                values[a * per : b * per].reshape(-1, *f.shape[1:]) for a, b in zip(offsets[:-1], offsets[1:])
            ]
    return [{name: cols[name][i] for name in cols} for i in range(n)]


def read_parquet_shard(path: str | Path) -> list[dict]:
    """All records of a shard, decoded."""
    return list(ParquetShard(path))

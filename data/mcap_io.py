"""MCAP shards: the log and inspection format, opened directly in Foxglove.

One transition becomes seven messages sharing one log time (record index x
100 ms, so files are reproducible and time is monotonic):

==========================  ==========================  ==================================
topic                       schema (encoding)           content
==========================  ==========================  ==================================
``/camera/rgb``             foxglove.RawImage           ``rgb8``, frame ``camera``
``/camera/depth``           foxglove.RawImage           ``32FC1`` metres, frame ``camera``
``/camera/segmentation``    foxglove.RawImage           ``16UC1`` object ids, frame ``camera``
``/camera/calibration``     foxglove.CameraCalibration  pinhole K/P from ``intrinsics``
``/tf``                     foxglove.FrameTransforms    world->agent, agent->camera,
                                                        world->object_<id> (state before)
``/objects``                foxglove.PosesInFrame       object poses before, frame ``world``
``/transition``             pushnav.Transition (json)   every non-image field, lossless, and the
                                                        names of coded fields (``action_name``,
                                                        ``object_category_name``)
==========================  ==========================  ==================================

The shard's meta dict (plus ``schema_version``) is an MCAP Metadata record
named ``pushnav``; each value is stored JSON-encoded. Chunks are zstd
compressed; chunk, data-section and summary CRCs are all written and all
checked on read, so any flipped byte or truncation raises :class:`ShardError`.

Reading: :func:`read_mcap_shard` returns ``(meta, records)``;
:func:`iter_mcap_records` streams the records; :func:`read_mcap_meta` reads
only the meta; :func:`validate_mcap` checks a whole file and summarises it.
Records come back exactly as written (same keys, dtypes, shapes and values):
images from the RawImage payloads, everything else from ``/transition``.
"""

from __future__ import annotations

import io
import json
import math
import struct
import zlib
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.message import DecodeError
from google.protobuf.timestamp_pb2 import Timestamp
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
from mcap_protobuf.schema import build_file_descriptor_set
from zstandard import ZstdError

from cli import UsageError
from data.errors import ShardError
from data.schema import BY_NAME, FIELD_NAMES, FIELDS, IMAGE_FIELDS, SCHEMA_VERSION, SchemaError, check_version
from data.schema import validate_record as _validate_record

METADATA_NAME = "pushnav"
STEP_NS = 100_000_000  # log time between consecutive records
# Fixed instead of mcap's default "mcap-python/<version>", so the bytes do not
# change with the installed library version.
LIBRARY = "pushnav"
PROFILE = ""  # no ROS profile: Foxglove schemas over protobuf

# Images: topic, RawImage encoding, little-endian numpy dtype.
IMAGE_TOPICS = {
    "rgb": ("/camera/rgb", "rgb8", np.dtype("u1")),
    "depth": ("/camera/depth", "32FC1", np.dtype("<f4")),
    "segmentation": ("/camera/segmentation", "16UC1", np.dtype("<u2")),
}
CALIBRATION_TOPIC = "/camera/calibration"
TF_TOPIC = "/tf"
OBJECTS_TOPIC = "/objects"
TRANSITION_TOPIC = "/transition"
TOPICS = (*(t for t, _, _ in IMAGE_TOPICS.values()), CALIBRATION_TOPIC, TF_TOPIC, OBJECTS_TOPIC, TRANSITION_TOPIC)

TRANSITION_FIELDS = tuple(f for f in FIELDS if f.kind != "image")
_JSON_TYPES = {"str": "string", "bool": "boolean"}


def _transition_json_schema() -> bytes:
    """A small JSON Schema for /transition, generated from data.schema.FIELDS."""
    props = {}
    for f in TRANSITION_FIELDS:
        if f.kind == "scalar":
            props[f.name] = {"type": _JSON_TYPES.get(f.dtype, "integer"), "description": f.doc}
        else:
            props[f.name] = {"type": "array", "description": f"{f.doc} ({f.dtype}, shape {list(f.shape)})"}
        if f.names:  # the names travel beside the codes: "action_name", "object_category_name"
            name_of = {"type": "string", "enum": list(f.names)}
            props[f"{f.name}_name"] = name_of if f.kind == "scalar" else {"type": "array", "items": name_of}
    schema = {
        "title": "pushnav.Transition",
        "type": "object",
        "properties": props,
        "required": [f.name for f in TRANSITION_FIELDS],
    }
    return json.dumps(schema, sort_keys=True).encode()


# ------------------------------------------------------------ geometry ----


def _quat_from_matrix(r: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation matrix (Shepperd's method: stable for any angle)."""
    t = np.trace(r)
    if t > max(r[0, 0], r[1, 1], r[2, 2]):
        s = 2.0 * math.sqrt(1.0 + t)
        q = ((r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, s / 4)
    elif r[0, 0] >= r[1, 1] and r[0, 0] >= r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = (s / 4, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s)
    elif r[1, 1] >= r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = ((r[0, 1] + r[1, 0]) / s, s / 4, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = ((r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, s / 4, (r[1, 0] - r[0, 1]) / s)
    return tuple(float(v) for v in q)


def agent_matrix(agent: np.ndarray) -> np.ndarray:
    """World-from-agent 4x4: agent at (x, y, 0), x forward (heading yaw), z up."""
    x, y, yaw = float(agent[0]), float(agent[1]), float(agent[2])
    c, s = math.cos(yaw), math.sin(yaw)
    m = np.eye(4)
    m[:2, :2] = [[c, -s], [s, c]]
    m[:2, 3] = [x, y]
    return m


def _transform(parent: str, child: str, m: np.ndarray, stamp: Timestamp) -> FrameTransform:
    qx, qy, qz, qw = _quat_from_matrix(m[:3, :3])
    return FrameTransform(
        timestamp=stamp,
        parent_frame_id=parent,
        child_frame_id=child,
        translation=Vector3(x=float(m[0, 3]), y=float(m[1, 3]), z=float(m[2, 3])),
        rotation=Quaternion(x=qx, y=qy, z=qz, w=qw),
    )


def _pose(p: np.ndarray) -> Pose:
    x, y, z, qx, qy, qz, qw = (float(v) for v in p)
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=Quaternion(x=qx, y=qy, z=qz, w=qw))


# ------------------------------------------------------------- messages ----


def _to_json(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def _record_messages(record: dict, stamp: Timestamp) -> list[tuple[str, object]]:
    """(topic, protobuf message or JSON bytes) for one record, in topic order."""
    out: list[tuple[str, object]] = []
    h, w = record["depth"].shape
    for name, (topic, encoding, dtype) in IMAGE_TOPICS.items():
        data = np.ascontiguousarray(record[name], dtype=dtype)
        out.append(
            (
                topic,
                RawImage(
                    timestamp=stamp,
                    frame_id="camera",
                    width=w,
                    height=h,
                    encoding=encoding,
                    step=data.nbytes // h,
                    data=data.tobytes(),
                ),
            )
        )
    fx, fy, cx, cy = (float(v) for v in record["intrinsics"])
    calibration = CameraCalibration(
        timestamp=stamp,
        frame_id="camera",
        width=w,
        height=h,
        distortion_model="plumb_bob",
        D=[0.0] * 5,
        K=[fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
        R=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        P=[fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
    )
    out.append((CALIBRATION_TOPIC, calibration))

    world_agent = agent_matrix(record["agent_before"])
    agent_camera = np.linalg.inv(world_agent) @ np.asarray(record["camera_before"], dtype=np.float64)
    transforms = [_transform("world", "agent", world_agent, stamp), _transform("agent", "camera", agent_camera, stamp)]
    for oid, p in zip(record["object_id"], record["pose_before"]):
        qx, qy, qz, qw = (float(v) for v in p[3:])
        transforms.append(
            FrameTransform(
                timestamp=stamp,
                parent_frame_id="world",
                child_frame_id=f"object_{int(oid)}",
                translation=Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                rotation=Quaternion(x=qx, y=qy, z=qz, w=qw),
            )
        )
    out.append((TF_TOPIC, FrameTransforms(transforms=transforms)))
    poses = PosesInFrame(timestamp=stamp, frame_id="world", poses=[_pose(p) for p in record["pose_before"]])
    out.append((OBJECTS_TOPIC, poses))
    # Python's json writes floats with repr, which round-trips float64 exactly.
    transition = {f.name: _to_json(record[f.name]) for f in TRANSITION_FIELDS}
    for f in TRANSITION_FIELDS:
        if f.names:
            codes = np.asarray(record[f.name])
            transition[f"{f.name}_name"] = f.names[int(codes)] if f.kind == "scalar" else [f.names[c] for c in codes]
    out.append((TRANSITION_TOPIC, json.dumps(transition).encode()))
    return out


# --------------------------------------------------------------- writer ----


class McapShardWriter:
    """Write transitions to one MCAP shard at ``path``.

    Renaming into place is the caller's job (``data.atomic.atomic_path``);
    leaving the ``with`` block by an exception deletes the unfinished file,
    and a file cut short anyway is refused by the readers.
    """

    def __init__(self, path: str | Path, meta: dict):
        self.path = Path(path)
        meta = dict(meta)
        if meta.setdefault("schema_version", SCHEMA_VERSION) != SCHEMA_VERSION:
            raise UsageError(f"meta schema_version {meta['schema_version']} != this code's {SCHEMA_VERSION}")
        self.meta = meta
        self.rows = 0
        self._file = open(self.path, "wb")  # closed in close() or abort()
        self._writer = Writer(self._file, compression=CompressionType.ZSTD, enable_crcs=True, enable_data_crcs=True)
        self._writer.start(profile=PROFILE, library=LIBRARY)
        # Metadata values must be strings; JSON keeps their types. Sorted for reproducible bytes.
        self._writer.add_metadata(METADATA_NAME, {k: json.dumps(meta[k], sort_keys=True) for k in sorted(meta)})
        self._channels: dict[str, int] = {}
        self._register_channels()

    def _register_channels(self) -> None:
        schemas = {}
        for cls in (RawImage, CameraCalibration, FrameTransforms, PosesInFrame):
            # Schema data is a FileDescriptorSet with the dependencies (Timestamp, Vector3, ...).
            data = build_file_descriptor_set(cls).SerializeToString()
            schemas[cls] = self._writer.register_schema(cls.DESCRIPTOR.full_name, "protobuf", data)
        protobuf_topics = [(topic, RawImage) for topic, _, _ in IMAGE_TOPICS.values()]
        protobuf_topics += [(CALIBRATION_TOPIC, CameraCalibration), (TF_TOPIC, FrameTransforms)]
        protobuf_topics += [(OBJECTS_TOPIC, PosesInFrame)]
        for topic, cls in protobuf_topics:
            self._channels[topic] = self._writer.register_channel(topic, "protobuf", schemas[cls])
        transition = self._writer.register_schema("pushnav.Transition", "jsonschema", _transition_json_schema())
        self._channels[TRANSITION_TOPIC] = self._writer.register_channel(TRANSITION_TOPIC, "json", transition)

    def write(self, record: dict) -> None:
        """Append one transition (a data.schema record)."""
        _validate_record(record)
        t = self.rows * STEP_NS
        stamp = Timestamp(seconds=t // 1_000_000_000, nanos=t % 1_000_000_000)
        for topic, message in _record_messages(record, stamp):
            data = message if isinstance(message, bytes) else message.SerializeToString()
            self._writer.add_message(self._channels[topic], log_time=t, data=data, publish_time=t, sequence=self.rows)
        self.rows += 1

    def close(self) -> None:
        """Write the summary, index and footer; the file is complete after this."""
        if self._file.closed:
            return
        self._writer.finish()
        self._file.close()

    def abort(self) -> None:
        """Drop the unfinished shard."""
        if not self._file.closed:
            self._file.close()
            self.path.unlink(missing_ok=True)

    def __enter__(self) -> McapShardWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


# --------------------------------------------------------------- reader ----

MAGIC = b"\x89MCAP0\r\n"
_FOOTER = struct.Struct("<BQQQI")  # opcode, length, summary_start, summary_offset_start, summary_crc
_DATA_END = struct.Struct("<BQI")  # opcode, length, data_section_crc


def _crc_of(f, start: int, end: int) -> int:
    crc = 0
    f.seek(start)
    while start < end:
        block = f.read(min(1 << 20, end - start))
        if not block:
            break
        crc = zlib.crc32(block, crc)
        start += len(block)
    return crc


def _check_file_crcs(path: Path, f) -> None:
    """Check the data-section and summary CRCs, which mcap's seeking reader skips.

    With the chunk CRCs (checked while reading), every byte of the file is covered.
    """
    size = f.seek(0, io.SEEK_END)
    if size < 2 * len(MAGIC) + _FOOTER.size:
        raise ShardError(path, f"too short for an MCAP file ({size} bytes)")
    f.seek(0)
    head = f.read(len(MAGIC))
    f.seek(size - len(MAGIC))
    tail = f.read(len(MAGIC))
    if head != MAGIC:
        raise ShardError(path, "not an MCAP file (bad magic at the start)")
    if tail != MAGIC:
        raise ShardError(path, "truncated or unfinished MCAP file (no footer)")
    footer_at = size - len(MAGIC) - _FOOTER.size
    f.seek(footer_at)
    opcode, _, summary_start, _, summary_crc = _FOOTER.unpack(f.read(_FOOTER.size))
    data_end_at = summary_start - _DATA_END.size
    if opcode != 0x02 or not len(MAGIC) < data_end_at < footer_at:
        raise ShardError(path, "corrupt MCAP footer (or a file written without a summary)")
    # A CRC of 0 means "not written" (MCAP spec); this writer always writes both.
    if summary_crc and _crc_of(f, summary_start, size - len(MAGIC) - 4) != summary_crc:
        raise ShardError(path, "summary CRC mismatch: the file is corrupt")
    f.seek(data_end_at)
    opcode, length, data_crc = _DATA_END.unpack(f.read(_DATA_END.size))
    if opcode != 0x0F or length != 4:  # no CRC covers the DataEnd record itself
        raise ShardError(path, "corrupt MCAP file (no DataEnd record before the summary)")
    if data_crc and _crc_of(f, 0, data_end_at) != data_crc:
        raise ShardError(path, "data CRC mismatch: the file is corrupt")


def _meta_from(path: Path, reader) -> dict:
    found = [m for m in reader.iter_metadata() if m.name == METADATA_NAME]
    if len(found) != 1:
        raise ShardError(path, f"{len(found)} '{METADATA_NAME}' metadata records, want 1; is this a pushnav shard?")
    try:
        meta = {k: json.loads(v) for k, v in found[0].metadata.items()}
    except json.JSONDecodeError as e:
        raise ShardError(path, f"'{METADATA_NAME}' metadata is not JSON ({e})") from None
    try:
        meta["schema_version"] = check_version(meta.get("schema_version"), str(path))
    except SchemaError as e:
        # check_version says "<where>: <problem>; <fix>"; ShardError adds the path itself.
        problem, _, fix = str(e).removeprefix(f"{path}: ").partition("; ")
        raise ShardError(path, problem, fix=fix or "read it with the pushnav version that wrote it") from None
    return meta


class _Open:
    """Open a shard, check its CRCs and meta; turn library errors into ShardError."""

    def __init__(self, path: str | Path):
        self.path = Path(path)

    def __enter__(self):
        try:
            self.file = open(self.path, "rb")  # closed in __exit__
        except OSError as e:
            raise ShardError(self.path, f"cannot open ({e.strerror})", fix="check the path") from None
        try:
            _check_file_crcs(self.path, self.file)
            self.file.seek(0)
            self.reader = make_reader(self.file, validate_crcs=True)
            self.meta = _meta_from(self.path, self.reader)
        except BaseException as e:
            self.__exit__(type(e), e, e.__traceback__)
            raise
        return self

    def __exit__(self, exc_type, exc, tb):
        self.file.close()
        if exc_type is not None and not issubclass(exc_type, ShardError) and issubclass(exc_type, _LIBRARY_ERRORS):
            raise ShardError(self.path, f"corrupt MCAP file ({exc_type.__name__}: {exc})") from exc


# What a damaged file can raise from inside mcap, zstandard and protobuf (mcap's CRC error is a ValueError).
_LIBRARY_ERRORS = (McapError, ZstdError, DecodeError, EOFError, struct.error, ValueError, KeyError, IndexError)


def read_mcap_meta(path: str | Path) -> dict:
    """The shard's meta dict (schema_version as an int); raises ShardError."""
    with _Open(path) as shard:
        return shard.meta


def _decode_image(path: Path, name: str, msg: RawImage) -> np.ndarray:
    _, encoding, dtype = IMAGE_TOPICS[name]
    shape = (msg.height, msg.width, 3) if name == "rgb" else (msg.height, msg.width)
    if msg.encoding != encoding or len(msg.data) != int(np.prod(shape)) * dtype.itemsize:
        raise ShardError(path, f"{name} image is {msg.encoding} {len(msg.data)} bytes, want {encoding} {shape}")
    return np.frombuffer(msg.data, dtype=dtype).reshape(shape).astype(BY_NAME[name].dtype)


def _decode_scalar(field, value):
    want = {"str": str, "bool": bool}.get(field.dtype, int)
    if type(value) is not want:  # bool is an int subclass: compare exact types
        raise SchemaError(f"field {field.name}: got {value!r}, want {field.dtype}")
    return value


def _decode_record(path: Path, index: int, messages: dict[str, bytes]) -> dict:
    if set(messages) != set(TOPICS):
        raise ShardError(path, f"record {index}: messages on {sorted(messages)}, want one on each of {list(TOPICS)}")
    try:
        transition = json.loads(messages[TRANSITION_TOPIC])
        record = {}
        n = len(transition["object_id"])
        for f in TRANSITION_FIELDS:
            value = transition[f.name]
            if f.kind == "scalar":
                record[f.name] = _decode_scalar(f, value)
            elif f.kind == "list":
                record[f.name] = list(value)
            else:
                shape = tuple(n if s == "N" else s for s in f.shape)
                record[f.name] = np.asarray(value, dtype=f.dtype).reshape(shape)
        for name in IMAGE_FIELDS:
            record[name] = _decode_image(path, name, RawImage.FromString(messages[IMAGE_TOPICS[name][0]]))
        record = {k: record[k] for k in FIELD_NAMES}
        _validate_record(record)
    except (SchemaError, ValueError, TypeError, KeyError, DecodeError) as e:
        raise ShardError(path, f"record {index}: bad content ({type(e).__name__}: {e})") from None
    return record


def _iter(shard: _Open) -> Iterator[tuple[int, dict[str, bytes]]]:
    """(record index, topic -> message bytes) in file order, grouped by log time."""
    index, group = 0, {}
    for _, channel, message in shard.reader.iter_messages(log_time_order=False):
        t = message.log_time
        if t != index * STEP_NS:
            if t != (index + 1) * STEP_NS or not group:
                raise ShardError(shard.path, f"message at log time {t} ns out of order after record {index}")
            yield index, group
            index, group = index + 1, {}
        if channel.topic in group:
            raise ShardError(shard.path, f"record {index}: two messages on {channel.topic}")
        group[channel.topic] = message.data
    if group:
        yield index, group


def iter_mcap_records(path: str | Path) -> Iterator[dict]:
    """Yield the shard's records in order; raises ShardError on any damage."""
    with _Open(path) as shard:
        for index, messages in _iter(shard):
            yield _decode_record(shard.path, index, messages)


def read_mcap_shard(path: str | Path) -> tuple[dict, list[dict]]:
    """(meta, records) of one shard, exactly as written; raises ShardError."""
    with _Open(path) as shard:
        return shard.meta, [_decode_record(shard.path, i, m) for i, m in _iter(shard)]


def validate_mcap(path: str | Path) -> dict:
    """Read a whole shard with every check; return {"rows", "schema_version", "topics"} or raise ShardError."""
    with _Open(path) as shard:
        rows = 0
        topics = dict.fromkeys(TOPICS, 0)
        for index, messages in _iter(shard):
            _decode_record(shard.path, index, messages)
            rows += 1
            for topic in messages:
                topics[topic] += 1
        summary = shard.reader.get_summary()
        counts = summary.statistics.channel_message_counts
        counted = {summary.channels[c].topic: n for c, n in counts.items() if n}
        if counted != {t: n for t, n in topics.items() if n}:
            raise ShardError(shard.path, f"summary message counts {counted} differ from the messages {topics}")
        return {"rows": rows, "schema_version": shard.meta["schema_version"], "topics": topics}

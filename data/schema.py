"""The transition schema: one record per step of a collection episode.

This module is the single definition of what a transition holds. A record in
memory is a plain ``dict`` whose keys are :data:`FIELDS` names and whose values
have the dtypes and shapes listed there (N = number of objects in the episode,
H x W the image size). Writers (Parquet, MCAP) and readers convert between this
form and their files; ``validate_record`` checks it.

Bump :data:`SCHEMA_VERSION` whenever a field is added, removed or changes
meaning; readers refuse versions they do not know.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SCHEMA_VERSION = 1
KNOWN_VERSIONS = (1,)


class SchemaError(ValueError):
    """A file or record does not match the transition schema."""


@dataclass(frozen=True)
class Field:
    name: str
    kind: str  # "scalar", "image", "vector", "objects"
    dtype: str  # numpy dtype name
    shape: tuple  # per record; "N" objects, "H"/"W" image size
    doc: str


FIELDS: tuple[Field, ...] = (
    # identity
    Field("episode_id", "scalar", "str", (), "unique episode name: <scene>-<episode index, 5 digits>"),
    Field("episode", "scalar", "int32", (), "episode index within its scene"),
    Field("step", "scalar", "int32", (), "step index within the episode, from 0"),
    Field("last_step", "scalar", "bool", (), "true for the final step of the episode"),
    Field("scene", "scalar", "str", (), "scene name, e.g. kitchen_03"),
    Field("room_type", "scalar", "str", (), "kitchen | living_room | bedroom | bathroom"),
    Field("split", "scalar", "str", (), "train | val | test"),
    Field("seed", "scalar", "int64", (), "the episode's seed (all its random choices follow from it)"),
    # the action
    Field("action", "scalar", "int8", (), "action index, sim.actions.Action (0 MoveAhead ... 9 End)"),
    Field("success", "scalar", "bool", (), "whether the simulator executed the action"),
    Field("pushed_object", "scalar", "int16", (), "id of the object a push acted on, -1 if none"),
    # observation before the action
    Field("rgb", "image", "uint8", ("H", "W", 3), "RGB image before the action"),
    Field("depth", "image", "float32", ("H", "W"), "depth before the action, metres along the optical axis"),
    Field(
        "segmentation", "image", "uint16", ("H", "W"), "object id per pixel before the action, 0 = no movable object"
    ),
    # agent and camera
    Field("agent_before", "vector", "float64", (4,), "agent (x, y, yaw, horizon) before, metres and radians"),
    Field("agent_after", "vector", "float64", (4,), "agent (x, y, yaw, horizon) after"),
    Field("camera_before", "vector", "float64", (4, 4), "world-from-camera transform before (OpenCV optical frame)"),
    Field("camera_after", "vector", "float64", (4, 4), "world-from-camera transform after"),
    Field("intrinsics", "vector", "float64", (4,), "fx, fy, cx, cy in pixels"),
    # objects (row k is object id object_id[k])
    Field("object_id", "objects", "int16", ("N",), "object ids, 1..N, as in segmentation"),
    Field("object_category", "objects", "int8", ("N",), "category index into sim.catalog.CATEGORIES"),
    Field("object_variant", "objects", "int8", ("N",), "variant 1..5"),
    Field("object_mass", "objects", "float32", ("N",), "mass, kg"),
    Field("pose_before", "objects", "float64", ("N", 7), "object pose before: position + quaternion (x, y, z, w)"),
    Field("pose_after", "objects", "float64", ("N", 7), "object pose after"),
    Field("visible_before", "objects", "bool", ("N",), "visible and within reach before the action"),
    Field("visible_after", "objects", "bool", ("N",), "visible and within reach after the action"),
)
FIELD_NAMES = tuple(f.name for f in FIELDS)
IMAGE_FIELDS = tuple(f.name for f in FIELDS if f.kind == "image")
BY_NAME = {f.name: f for f in FIELDS}


def check_version(version, where: str) -> int:
    """Refuse an unknown schema version with a message naming the file."""
    try:
        v = int(version)
    except (TypeError, ValueError):
        raise SchemaError(f"{where}: no valid schema version ({version!r}); is this a pushnav shard?") from None
    if v not in KNOWN_VERSIONS:
        raise SchemaError(
            f"{where}: schema version {v} is not known to this code (known: {KNOWN_VERSIONS}); "
            "update pushnav or re-collect the dataset"
        )
    return v


def validate_record(record: dict) -> None:
    """Raise SchemaError if a record's keys, dtypes or shapes are off."""
    missing = set(FIELD_NAMES) - set(record)
    extra = set(record) - set(FIELD_NAMES)
    if missing or extra:
        raise SchemaError(f"record fields differ from schema: missing {sorted(missing)}, unexpected {sorted(extra)}")
    n = len(record["object_id"])
    h, w = record["depth"].shape if np.ndim(record["depth"]) == 2 else (None, None)
    sizes = {"N": n, "H": h, "W": w}
    for f in FIELDS:
        value = record[f.name]
        if f.kind == "scalar":
            continue
        value = np.asarray(value)
        want = tuple(sizes.get(s, s) for s in f.shape)
        if value.shape != want or value.dtype != np.dtype(f.dtype):
            raise SchemaError(f"field {f.name}: got {value.dtype}{value.shape}, want {f.dtype}{want}")

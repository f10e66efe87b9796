"""The transition schema: one record per step of a collection episode.

This module is the single definition of what a transition holds. A record in
memory is a plain ``dict`` whose keys are :data:`FIELDS` names and whose values
have the dtypes and shapes listed there (N = number of objects in the episode,
H x W the image size). Writers (Parquet, MCAP) and readers convert between this
form and their files; ``validate_record`` checks it.

Enumerations (actions, object categories) are stored as integer codes whose
``names`` the schema lists; the files carry those names too (Parquet field
metadata and Hugging Face ``ClassLabel`` features; MCAP ``/transition`` JSON).

Bump :data:`SCHEMA_VERSION` whenever a field is added, removed or changes
meaning; readers refuse versions they do not know, saying what changed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cli import UsageError
from sim.actions import Action
from sim.vocab import ANOMALY_KINDS, CATEGORIES

SCHEMA_VERSION = 2
KNOWN_VERSIONS = (2,)
# What older versions lacked, for the message that refuses them.
RETIRED_VERSIONS = {
    1: "intrinsics half a pixel off what the renderer draws, images as untyped binary blobs, "
    "no action or category names, no spawn and anomaly records",
}
ACTION_NAMES = tuple(a.name for a in Action)


class SchemaError(UsageError):
    """A file or record does not match the transition schema."""


@dataclass(frozen=True)
class Field:
    name: str
    kind: str  # "scalar", "image", "vector", "objects", "list" (a variable list of strings)
    dtype: str  # numpy dtype name
    shape: tuple  # per record; "N" objects, "H"/"W" image size
    doc: str
    names: tuple[str, ...] | None = None  # an enumeration: value k means names[k]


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
    Field("action", "scalar", "int64", (), "the action (0 MoveAhead ... 9 End)", ACTION_NAMES),
    Field("success", "scalar", "bool", (), "whether the simulator executed the action"),
    Field("pushed_object", "scalar", "int16", (), "id of the object a push acted on, -1 if none"),
    Field("message", "scalar", "str", (), "why the action failed, empty if it succeeded"),
    Field(
        "anomalies",
        "list",
        "str",
        ("K",),
        f"physics anomalies that rolled the push back ({', '.join(ANOMALY_KINDS)})",
    ),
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
    Field(
        "objects_requested", "scalar", "int16", (), "objects the episode asked for (N is less if some found no place)"
    ),
    Field("object_id", "objects", "int16", ("N",), "object ids, 1..N, as in segmentation"),
    Field("object_category", "objects", "int64", ("N",), "object categories", tuple(CATEGORIES)),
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
    """Refuse an unknown schema version with a message naming the file and what to do."""
    try:
        v = int(version)
    except (TypeError, ValueError):
        raise SchemaError(f"{where}: no valid schema version ({version!r}); is this a pushnav shard?") from None
    if v in RETIRED_VERSIONS:
        raise SchemaError(
            f"{where}: schema version {v} is retired ({RETIRED_VERSIONS[v]}); re-collect the dataset with this code"
        )
    if v not in KNOWN_VERSIONS:
        raise SchemaError(
            f"{where}: schema version {v} is newer than this code knows ({KNOWN_VERSIONS}); update pushnav"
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
        if f.kind == "list":
            if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
                raise SchemaError(f"field {f.name}: got {value!r}, want a list of strings")
            continue
        value = np.asarray(value)
        want = tuple(sizes.get(s, s) for s in f.shape)
        if value.shape != want or value.dtype != np.dtype(f.dtype):
            raise SchemaError(f"field {f.name}: got {value.dtype}{value.shape}, want {f.dtype}{want}")

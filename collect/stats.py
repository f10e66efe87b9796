"""Dataset statistics, accumulated per shard and merged for ``stats.json``.

Per shard we keep sufficient statistics (counts, sums, sums of squares, min,
max) so shards written by different processes merge exactly. Push outcomes
are kept per push (category, how far the pushed object moved) since there
are few of them.
"""

from __future__ import annotations

import numpy as np

from data.schema import FIELDS
from sim.actions import Action
from sim.catalog import CATEGORIES
from sim.world import ANOMALY_KINDS

MOVED_M = 0.01  # an object "moved" when its position changed by more than this

# Numeric fields summarised component-wise (last axis) or as one scalar.
_SUMMARISED = [f for f in FIELDS if f.kind in ("vector", "objects") or f.name in ("rgb", "depth")]
_SUMMARISED = [f for f in _SUMMARISED if f.dtype != "bool" and f.name != "object_id" and not f.names]


def _components(field, value) -> np.ndarray:
    """A field as (samples, components): per channel for rgb, per entry for vectors."""
    if field.kind == "image":  # every 4th pixel each way: the same statistics at 1/16 of the cost
        value = value[::4, ::4]
    value = np.asarray(value, dtype=np.float64)
    if field.name == "rgb":
        return value.reshape(-1, 3)
    if field.kind == "vector":
        return value.reshape(1, -1)
    return value.reshape(len(value), -1) if field.kind == "objects" else value.reshape(-1, 1)


class ShardStats:
    def __init__(self):
        self.rows = 0
        self.episodes: set[str] = set()
        self.actions = np.zeros(len(Action), dtype=np.int64)
        self.succeeded = np.zeros(len(Action), dtype=np.int64)
        self.moved_something = np.zeros(len(Action), dtype=np.int64)
        self.pushes: list[tuple[int, float]] = []  # (category index, displacement of the pushed object, m)
        self.rolled_back = 0  # pushes undone for a physics anomaly
        self.anomalies = dict.fromkeys(ANOMALY_KINDS, 0)  # what went wrong in them (a push may have several)
        self.short_episodes: list[dict] = []  # episodes with fewer objects than they asked for
        self.fields: dict[str, dict] = {}

    def add(self, record: dict) -> None:
        self.rows += 1
        self.episodes.add(record["episode_id"])
        a = record["action"]
        self.actions[a] += 1
        self.succeeded[a] += record["success"]
        delta = np.linalg.norm(record["pose_after"][:, :3] - record["pose_before"][:, :3], axis=1)
        self.moved_something[a] += bool((delta > MOVED_M).any())
        self.rolled_back += bool(record["anomalies"])
        for kind in record["anomalies"]:
            self.anomalies[kind] += 1
        if record["step"] == 0 and len(record["object_id"]) < record["objects_requested"]:
            got, asked = len(record["object_id"]), record["objects_requested"]
            self.short_episodes.append({"episode_id": record["episode_id"], "objects": got, "requested": asked})
        if record["pushed_object"] >= 0 and record["success"]:
            k = int(np.flatnonzero(record["object_id"] == record["pushed_object"])[0])
            self.pushes.append((int(record["object_category"][k]), float(delta[k])))
        for f in _SUMMARISED:
            x = _components(f, record[f.name])
            if not len(x):
                continue
            s = self.fields.get(f.name)
            if s is None:
                d = x.shape[1]
                s = self.fields[f.name] = {"count": 0, "sum": np.zeros(d), "sumsq": np.zeros(d)}
                s["min"], s["max"] = np.full(d, np.inf), np.full(d, -np.inf)
            s["count"] += len(x)
            s["sum"] += x.sum(0)
            s["sumsq"] += (x * x).sum(0)
            s["min"] = np.minimum(s["min"], x.min(0))
            s["max"] = np.maximum(s["max"], x.max(0))

    def to_dict(self) -> dict:
        return {
            "rows": self.rows,
            "episodes": len(self.episodes),
            "actions": self.actions.tolist(),
            "succeeded": self.succeeded.tolist(),
            "moved_something": self.moved_something.tolist(),
            "pushes": [list(p) for p in self.pushes],
            "rolled_back": self.rolled_back,
            "anomalies": self.anomalies,
            "short_episodes": self.short_episodes,
            "fields": {
                k: {n: (v.tolist() if isinstance(v, np.ndarray) else v) for n, v in s.items()}
                for k, s in self.fields.items()
            },
        }


def merge(parts: list[dict]) -> dict:
    """Combine per-shard statistics into the dataset's ``stats.json``."""
    rows = sum(p["rows"] for p in parts)
    actions = np.sum([p["actions"] for p in parts], axis=0)
    succeeded = np.sum([p["succeeded"] for p in parts], axis=0)
    moved = np.sum([p["moved_something"] for p in parts], axis=0)
    push_ids = [a.value for a in Action if a.is_push]
    pushes = [tuple(x) for p in parts for x in p["pushes"]]
    fields = {}
    for name in {k for p in parts for k in p["fields"]}:
        ss = [p["fields"][name] for p in parts if name in p["fields"]]
        n = sum(s["count"] for s in ss)
        total = np.sum([s["sum"] for s in ss], axis=0)
        sq = np.sum([s["sumsq"] for s in ss], axis=0)
        mean = total / n
        fields[name] = {
            "count": int(n),
            "mean": mean.round(6).tolist(),
            "std": np.sqrt(np.maximum(sq / n - mean**2, 0)).round(6).tolist(),
            "min": np.min([s["min"] for s in ss], axis=0).round(6).tolist(),
            "max": np.max([s["max"] for s in ss], axis=0).round(6).tolist(),
        }
    per_category = {}
    for c, name in enumerate(CATEGORIES):
        d = np.array([m for cat, m in pushes if cat == c])
        if len(d):
            per_category[name] = {
                "pushes": len(d),
                "moved_share": round(float((d > MOVED_M).mean()), 4),
                "mean_m": round(float(d.mean()), 4),
                "median_m": round(float(np.median(d)), 4),
                "p90_m": round(float(np.quantile(d, 0.9)), 4),
                "max_m": round(float(d.max()), 4),
            }
    push_steps = int(actions[push_ids].sum())
    short = sorted((e for p in parts for e in p["short_episodes"]), key=lambda e: e["episode_id"])
    return {
        "rows": rows,
        "episodes": sum(p["episodes"] for p in parts),
        "actions": {
            a.name: {"count": int(actions[a]), "succeeded": int(succeeded[a]), "moved_something": int(moved[a])}
            for a in Action
        },
        "push_steps": push_steps,
        "push_steps_that_moved_something": int(moved[push_ids].sum()),
        "share_of_steps_that_moved_something": round(float(moved.sum() / max(rows, 1)), 4),
        "share_of_pushes_that_moved_something": round(float(moved[push_ids].sum() / max(push_steps, 1)), 4),
        "push_displacement_by_category": per_category,
        "pushes_rolled_back": sum(p["rolled_back"] for p in parts),
        "anomalies": {k: sum(p["anomalies"][k] for p in parts) for k in ANOMALY_KINDS},
        "episodes_short_of_objects": short,
        "fields": dict(sorted(fields.items())),
    }

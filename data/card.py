"""The dataset card: a README.md in the dataset directory, written for a person."""

from __future__ import annotations

from pathlib import Path
from string import Template

from data.atomic import write_text_atomic
from data.schema import FIELDS, SCHEMA_VERSION

TEMPLATE = Path(__file__).with_name("card_template.md")  # the card's prose; write_card fills it in


def format_bytes(n: float) -> str:
    """Sizes in SI units (1 MB = 10^6 bytes), the same in the card, data.inspect and the docs."""
    for unit in ("B", "KB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.1f} {unit}"
        n /= 1000
    return f"{n:.1f} GB"


def _intrinsics(stats: dict) -> str:
    k = stats["fields"].get("intrinsics")
    return ", ".join(f"{v:g}" for v in k["mean"]) if k else "?"


def _short_line(short: list) -> str:
    if not short:
        return "every episode got the objects it asked for"
    return f"{len(short)} episodes got fewer objects than asked (listed below)"


def write_card(out: Path, manifest: dict, stats: dict) -> None:
    """``out/README.md``: data/card_template.md filled from the manifest and the statistics."""
    made, rows = manifest["config"], manifest["rows"]
    fields = {
        "name": out.name,
        "out": str(out),
        "inside": "\n".join(_inside(manifest, stats)),
        "splits": "\n".join(
            f"| {split} | {len(c['scenes'])} | {c['episodes']} | {c['rows']} |"
            for split, c in manifest["splits"].items()
        ),
        "actions": "\n".join(
            f"| {name} | {a['count']} | {a['succeeded'] / a['count']:.0%} | {a['moved_something'] / a['count']:.0%} |"
            for name, a in stats["actions"].items()
            if a["count"]
        ),
        "push_steps": f"{stats['push_steps']} push steps ({stats['push_steps'] / max(rows, 1):.0%} of all steps); "
        f"{stats['share_of_pushes_that_moved_something']:.0%} of them moved an object by more than 1 cm.",
        "displacements": "\n".join(
            f"| {cat} | {d['pushes']} | {d['moved_share']:.0%} | {d['median_m']:.2f} | {d['p90_m']:.2f} "
            f"| {d['max_m']:.2f} |"
            for cat, d in stats["push_displacement_by_category"].items()
        ),
        "rolled_back": _rolled_back(stats),
        "short": _short_episodes(stats.get("episodes_short_of_objects", [])),
        "columns": "\n".join(_column_row(f, made["resolution"]) for f in FIELDS),
        "command": f"python -m collect scenes={made['scenes']} episodes_per_scene={made['episodes_per_scene']} "
        f"steps_per_episode={made['steps_per_episode']} resolution={made['resolution']} seed={made['seed']}",
    }
    write_text_atomic(out / "README.md", Template(TEMPLATE.read_text()).substitute(fields))


def _inside(manifest: dict, stats: dict) -> list[str]:
    made, rows = manifest["config"], manifest["rows"]
    sizes: dict[str, int] = {}
    for shard in manifest["shards"]:
        for fmt, f in shard["files"].items():
            sizes[fmt] = sizes.get(fmt, 0) + f["bytes"]
    lines = [
        f"- scenes: `{made['scenes']}`" + (f", split `{made['split']}` only" if made["split"] else ""),
        f"- {stats['episodes']} episodes × {made['steps_per_episode']} steps = {rows} transitions, "
        f"{len(manifest['shards'])} shards",
        f"- images {made['resolution']}×{made['resolution']} (RGB, depth in metres, instance segmentation); "
        f"intrinsics fx, fy, cx, cy = {_intrinsics(stats)} (measured from the renderer's frames)",
        f"- {made['episode']['objects_min']}–{made['episode']['objects_max']} movable objects per episode, "
        "variants 1–4 in train/val scenes and 5 in test scenes; "
        + _short_line(stats.get("episodes_short_of_objects", [])),
        "- files: "
        + ", ".join(
            f"{fmt} {format_bytes(b)} ({format_bytes(b / max(rows, 1))} per transition)" for fmt, b in sizes.items()
        ),
        f"- schema version {SCHEMA_VERSION}; code `{manifest['code_version']}`; seed {manifest['seed']}; "
        f"created {manifest['created_utc']}",
    ]
    if made.get("rerender_from"):
        lines.append(
            f"- re-rendered from `{made['rerender_from']}` (`python -m collect.rerender`): the source's rows, "
            "images, intrinsics and visibility rendered again from its stored states, no physics run"
        )
    return lines


def _rolled_back(stats: dict) -> str:
    rolled = stats.get("pushes_rolled_back", 0)
    kinds = ", ".join(f"{k} {v}" for k, v in stats.get("anomalies", {}).items() if v) or "none"
    return (
        f"{rolled} pushes were rolled back for a physics anomaly (by kind: {kinds}); those rows have "
        "`success` false, the kinds in `anomalies` and the details in `message`. No stored state has an object "
        "more than 5 mm into the floor or 1 cm into another body."
    )


def _short_episodes(short: list) -> str:
    if not short:
        return ""
    lines = ["", "", "Episodes with fewer objects than asked (no free floor for the rest):", ""]
    lines += [f"- `{e['episode_id']}`: {e['objects']} of {e['requested']}" for e in short[:20]]
    lines += [f"- … and {len(short) - 20} more (`stats.json`)"] if len(short) > 20 else []
    return "\n".join(lines)


def _column_row(f, res: int) -> str:
    shape = "×".join(str({"H": res, "W": res}.get(d, d)) for d in f.shape) if f.shape else "scalar"
    doc = f.doc + (f" ({', '.join(f'{k} {n}' for k, n in enumerate(f.names))})" if f.names else "")
    return f"| `{f.name}` | {f.dtype} | {shape} | {doc} |"

"""The dataset card: a README.md in the dataset directory, written for a person."""

from __future__ import annotations

from pathlib import Path

from data.atomic import write_text_atomic
from data.schema import FIELDS, SCHEMA_VERSION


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
    cfg = manifest["config"]
    rows = manifest["rows"]
    sizes: dict[str, int] = {}
    for shard in manifest["shards"]:
        for fmt, f in shard["files"].items():
            sizes[fmt] = sizes.get(fmt, 0) + f["bytes"]
    lines = [
        f"# Dataset `{out.name}`",
        "",
        "Random-policy transitions from the pushnav pybullet world, for pretraining the Neural Interaction",
        "Engine: each row is one step, with the observation before the action, the action and its outcome,",
        "and the pose of every object before and after.",
        "",
        "## What is inside",
        "",
        f"- scenes: `{cfg['scenes']}`" + (f", split `{cfg['split']}` only" if cfg["split"] else ""),
        f"- {stats['episodes']} episodes × {cfg['steps_per_episode']} steps = {rows} transitions, "
        f"{len(manifest['shards'])} shards",
        f"- images {cfg['resolution']}×{cfg['resolution']} (RGB, depth in metres, instance segmentation); "
        f"intrinsics fx, fy, cx, cy = {_intrinsics(stats)} (measured from the renderer's frames)",
        f"- {cfg['episode']['objects_min']}–{cfg['episode']['objects_max']} movable objects per episode, "
        "variants 1–4 in train/val scenes and 5 in test scenes; "
        + _short_line(stats.get("episodes_short_of_objects", [])),
        "- files: "
        + ", ".join(
            f"{fmt} {format_bytes(b)} ({format_bytes(b / max(rows, 1))} per transition)" for fmt, b in sizes.items()
        ),
        f"- schema version {SCHEMA_VERSION}; code `{manifest['code_version']}`; seed {manifest['seed']}; "
        f"created {manifest['created_utc']}",
        *(
            [
                f"- re-rendered from `{cfg['rerender_from']}` (`python -m collect.rerender`): the source's rows, "
                "images, intrinsics and visibility rendered again from its stored states, no physics run"
            ]
            if cfg.get("rerender_from")
            else []
        ),
        "",
        "| split | scenes | episodes | transitions |",
        "|---|---|---|---|",
    ]
    for split, c in manifest["splits"].items():
        lines.append(f"| {split} | {len(c['scenes'])} | {c['episodes']} | {c['rows']} |")
    lines += ["", "## Actions and pushes", "", "| action | steps | succeeded | moved an object |", "|---|---|---|---|"]
    for name, a in stats["actions"].items():
        if a["count"]:
            lines.append(
                f"| {name} | {a['count']} | {a['succeeded'] / a['count']:.0%} "
                f"| {a['moved_something'] / a['count']:.0%} |"
            )
    lines += [
        "",
        f"{stats['push_steps']} push steps ({stats['push_steps'] / max(rows, 1):.0%} of all steps); "
        f"{stats['share_of_pushes_that_moved_something']:.0%} of them moved an object by more than 1 cm.",
        "",
        "How far a push moved the pushed object, by category (metres):",
        "",
        "| category | pushes | moved | median | p90 | max |",
        "|---|---|---|---|---|---|",
    ]
    for cat, d in stats["push_displacement_by_category"].items():
        lines.append(
            f"| {cat} | {d['pushes']} | {d['moved_share']:.0%} | {d['median_m']:.2f} "
            f"| {d['p90_m']:.2f} | {d['max_m']:.2f} |"
        )
    rolled = stats.get("pushes_rolled_back", 0)
    kinds = ", ".join(f"{k} {v}" for k, v in stats.get("anomalies", {}).items() if v) or "none"
    lines += [
        "",
        f"{rolled} pushes were rolled back for a physics anomaly (by kind: {kinds}); those rows have "
        "`success` false, the kinds in `anomalies` and the details in `message`. No stored state has an object "
        "more than 5 mm into the floor or 1 cm into another body.",
    ]
    short = stats.get("episodes_short_of_objects", [])
    if short:
        lines += ["", "Episodes with fewer objects than asked (no free floor for the rest):", ""]
        lines += [f"- `{e['episode_id']}`: {e['objects']} of {e['requested']}" for e in short[:20]]
        lines += [f"- … and {len(short) - 20} more (`stats.json`)"] if len(short) > 20 else []
    lines += [
        "",
        "## Files",
        "",
        "- `parquet/shard-NNNNN.parquet`: the training store, one row per transition (columns below).",
        "- `mcap/shard-NNNNN.mcap`: the same transitions for inspection: open in Foxglove (File → Open local file);",
        "  topics `/camera/rgb`, `/camera/depth`, `/camera/segmentation`, `/camera/calibration`, `/tf`",
        "  (world → agent → camera, world → object_K), `/objects`, and `/transition` (JSON: action and task fields).",
        "- `manifest.json`: schema version, the full config, code version, seeds,",
        "  and per shard its rows, bytes and sha256.",
        "- `stats.json`: per-field statistics, the action histogram, push displacements per category.",
        "- `shards/`: per-shard records of completion (what the collector's resume checks).",
        "",
        "## Loading",
        "",
        "```python",
        "import pyarrow.dataset as ds            # no project code needed",
        f"table = ds.dataset('{out}/parquet').to_table(columns=['scene', 'action', 'pose_before', 'pose_after'])",
        "",
        "import datasets                         # Hugging Face: typed columns from the stored features",
        f"hf = datasets.load_dataset('parquet', data_dir='{out}/parquet', split='train')",
        "hf.features['action'].int2str(0)        # 'MoveAhead'",
        "row = hf.with_format('numpy', dtype=None)[0]  # dtype=None keeps uint8/float64 (HF's default widens them)",
        "",
        "from data.dataset import TransitionDataset  # decoded images and tensors",
        f"sample = TransitionDataset('{out}', split='train')[0]",
        "```",
        "",
        "Check integrity with `python -m data.validate dataset=DIR`; look at samples with "
        "`python -m data.inspect dataset=DIR`.",
        "",
        "## Columns",
        "",
        "| column | type | shape | meaning |",
        "|---|---|---|---|",
    ]
    res = cfg["resolution"]
    for f in FIELDS:
        shape = "×".join(str({"H": res, "W": res}.get(d, d)) for d in f.shape) if f.shape else "scalar"
        doc = f.doc + (f" ({', '.join(f'{k} {n}' for k, n in enumerate(f.names))})" if f.names else "")
        lines.append(f"| `{f.name}` | {f.dtype} | {shape} | {doc} |")
    lines += [
        "",
        "Arrays are nested fixed-size lists whose type carries the shape (N objects: a list of them); the",
        "names of coded columns are in each field's metadata (`pushnav.names`) and in the Hugging Face",
        "features (`ClassLabel`) under the schema metadata key `huggingface`.",
        "",
        "## How it was made",
        "",
        "```bash",
        f"python -m collect scenes={cfg['scenes']} episodes_per_scene={cfg['episodes_per_scene']} "
        f"steps_per_episode={cfg['steps_per_episode']} resolution={cfg['resolution']} seed={cfg['seed']}",
        "```",
        "",
        "The full resolved configuration is in `manifest.json` under `config`.",
    ]
    write_text_atomic(out / "README.md", "\n".join(lines) + "\n")

"""The dynamics leaderboard's tables and plot, from ``train_nie.benchmark``'s records alone.

``write_report(folder)`` writes ``folder/README.md`` and ``folder/open_loop.png``
and renews docs/nie.md's part between
``<!-- train_nie.benchmark results/<folder> -->`` and its end marker;
``tables(records)`` is the pure function behind it (tests compare the
committed files with it).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from cli import MissingInput, UsageError, renew_generated_block
from data.atomic import save_figure_atomic, write_text_atomic

REFERENCE_LABELS = {"static": "static (nothing moves)", "egomotion": "ego-motion only (true camera motion)"}
SPLIT_NAMES = {"val": "val (unseen scenes, seen variants 1-4)", "test": "test (unseen scenes, unseen variant 5)"}


def split_order(record: dict) -> list[str]:
    """The record's splits, val (seen variants) before test (unseen): the last is the headline."""
    order = {"train": 0, "val": 1, "test": 2}
    return sorted(record["splits"], key=lambda s: (order.get(s, 3), s))


def load_records(folder: Path) -> list[dict]:
    records = [json.loads(p.read_text()) for p in sorted(Path(folder).glob("*.json"))]
    if not records:
        raise MissingInput(f"{folder}: no records; run `python -m train_nie.benchmark data=DIR` first")
    datasets = {r["dataset_fingerprint"] for r in records}
    if len(datasets) > 1:
        raise UsageError(f"{folder}: records of {len(datasets)} different datasets; one folder per dataset")
    return records


def _f(value: float, digits: int = 3) -> str:
    return "–" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}"


def _rows(records: list[dict]) -> list[tuple[str, str, dict, str]]:
    """(label, vision, record, the record's column) for the references, then the models by test one-step L1."""
    first = records[0]
    rows = [(REFERENCE_LABELS[p], "–", first, p) for p in ("static", "egomotion")]
    split = split_order(first)[-1]
    ranked = sorted(records, key=lambda r: r["splits"][split]["one_step"]["all"]["model"])
    rows += [(r["label"], "yes" if r["nie_config"]["use_visual"] else "no", r, "model") for r in ranked]
    return rows


def tables(records: list[dict]) -> str:
    """The leaderboard (main table), open-loop and per-category tables, as Markdown."""
    first = records[0]
    splits = split_order(first)
    last_k = max(int(k) for k in first["splits"][splits[-1]]["rollout"]["k"])
    lines = [
        f"Dataset `{first['dataset']}` (fingerprint `{first['dataset_fingerprint'][:12]}`): "
        + "; ".join(f"{SPLIT_NAMES.get(s, s)}: {first['splits'][s]['transitions']} transitions" for s in splits)
        + ". Keypoint L1 in metres (mean absolute error per coordinate); the pushed object's pose error in cm "
        "and degrees (means); open-loop L1 after k steps, every slot seen at the first step counted. The "
        "references are scored on the same transitions; ego-motion only is given the true camera motion, "
        "so by construction it is exact on navigation (nothing but the camera moves there): a learnt "
        "model can beat it only on pushes, which is where the NIE's gain over it is.",
        "",
        "| model | image | "
        + " | ".join(f"one-step L1, {s}" for s in splits)
        + f" | navigation L1, {splits[-1]} | push L1, {splits[-1]} | push pose error, {splits[-1]} (cm / deg) "
        f"| open-loop L1 k={last_k}, {splits[-1]} |",
        "|---|---|" + "---:|" * (len(splits) + 4),
    ]
    t = splits[-1]
    for label, vision, record, col in _rows(records):
        one = record["splits"][t]["one_step"]
        pose = record["splits"][t]["pose"]["all"].get(col, {})
        cells = [_f(record["splits"][s]["one_step"]["all"][col], 4) for s in splits]
        cells += [_f(one["navigation"][col], 4), _f(one["push"][col], 4)]
        cells += [f"{_f(pose.get('cm'), 1)} / {_f(pose.get('deg'), 1)}"]
        cells += [_f(record["splits"][t]["rollout"]["k"][str(last_k)][col], 4)]
        lines.append(f"| {label} | {vision} | " + " | ".join(cells) + " |")
    ranked = _rows(records)
    lines += [
        "",
        f"Open-loop keypoint L1 (m) on {t} against k ({first['splits'][t]['rollout']['windows']} windows):",
        "",
    ]
    lines += ["| k | " + " | ".join(label for label, *_ in ranked) + " |", "|---|" + "---:|" * len(ranked)]
    for k in sorted(first["splits"][t]["rollout"]["k"], key=int):
        lines.append(
            f"| {k} | " + " | ".join(_f(r["splits"][t]["rollout"]["k"][k][c], 4) for _, _, r, c in ranked) + " |"
        )
    cats = sorted(g for g in first["splits"][t]["one_step"] if g.startswith("push: "))
    lines += ["", f"Push L1 (m) on {t} by pushed category (pose error in cm in brackets):", ""]
    lines += ["| category | pushes | " + " | ".join(label for label, *_ in ranked) + " |"]
    lines += ["|---|---:|" + "---:|" * len(ranked)]
    for g in cats:
        name = g.removeprefix("push: ")
        cells = []
        for _, _, r, c in ranked:
            pose = r["splits"][t]["pose"]["by_category"].get(name, {}).get(c, {})
            cells.append(f"{_f(r['splits'][t]['one_step'][g][c], 4)} ({_f(pose.get('cm'), 1)})")
        lines.append(f"| {name} | {first['splits'][t]['one_step'][g]['transitions']} | " + " | ".join(cells) + " |")
    versions = sorted({r["code_version"] for r in records})
    lines += [
        "",
        "Models: "
        + "; ".join(f"**{r['label']}**: {r['about']} ({r['parameters']:,} parameters)" for r in records)
        + ".",
        "",
        f"One training run each (seed 0): a ranking, not an interval. Code: {', '.join(f'`{v}`' for v in versions)}. "
        f"Regenerate: `python -m train_nie.benchmark data={first['dataset']}` (`report_only=true`: the tables "
        "alone); the dataset is `python -m collect` of its scenes (its card says which).",
    ]
    return "\n".join(lines) + "\n"


def plot(records: list[dict], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    splits = split_order(records[0])
    fig, axes = plt.subplots(1, len(splits), figsize=(5 * len(splits), 4), sharey=True, squeeze=False)
    for ax, split in zip(axes[0], splits):
        for label, _, record, col in _rows(records):
            ks = sorted(record["splits"][split]["rollout"]["k"], key=int)
            values = [record["splits"][split]["rollout"]["k"][k][col] for k in ks]
            ax.plot([int(k) for k in ks], values, marker="o", label=label, linestyle="--" if col != "model" else "-")
        ax.set_title(SPLIT_NAMES.get(split, split), fontsize=9)
        ax.set_xticks([int(k) for k in ks])
        ax.set_xlabel("k (open-loop steps)")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("keypoint L1 (m)")
    axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    save_figure_atomic(fig, out, dpi=110)


def write_report(folder: Path, readme: Path = Path("docs/nie.md")) -> str:
    folder = Path(folder)
    records = load_records(folder)
    text = tables(records)
    write_text_atomic(
        folder / "README.md", f"# Dynamics leaderboard\n\n![open-loop error against k](open_loop.png)\n\n{text}"
    )
    plot(records, folder / "open_loop.png")
    if readme.exists():
        renew_generated_block(readme, f"train_nie.benchmark {folder.as_posix()}", text)
    return text

"""ObjPlace's difficulty ladder in one figure and one table: test SR per method at each rung (D1, D2, D3),
read from each rung's suite summary (``python -m report dir=results/<suite>`` writes it), with the
privileged pusher's line and the paper's 10M-step numbers marked (another simulator: a mark, not a
comparison).

    python -m report difficulty=[results/objplace_ladder,results/objplace_d2,results/objplace_d3]

Writes ``results/objplace_difficulty/`` (``difficulty_out=``): README.md (the table), difficulty.json and
difficulty.png. A method is one line across the rungs by its method name in the suites (``rgbd`` is PPO
at every rung; its recipe may differ per rung, which the legend then says); the planners and the random
policy are drawn as the others are, the pusher (each rung's ``scripted.json``) as a black dashed line.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from cli import MissingInput
from report.ladder import SCRIPTED_FILE
from report.power import wilson

# The paper's Table 2 (ObjPlace, SR %, 10M steps in AI2-THOR), on its own setting: our D3
PAPER_OBJPLACE_10M = {"rgbd": 1.2, "nie-scratch": 17.5}
RUNG_NAMES = ("D1", "D2", "D3", "D4", "D5")


def read_rung(folder: Path) -> dict:
    """A rung's summary (method -> SR mean and interval, runs, label) and its pusher's SR and interval."""
    path = folder / "summary.json"
    if not path.exists():
        raise MissingInput(f"{path}: no suite summary; run `python -m report dir={folder}` first")
    summary = json.loads(path.read_text())
    methods = {}
    for method, row in summary["methods"].items():
        runs = len(row.get("per_run_success") or [])
        # one run: the bootstrap over runs has no width; its own episodes' Wilson interval says what they pin
        success = row["per_run_success_wilson"][0] if runs == 1 else row["success_mean"]
        methods[method] = {"label": summary["labels"][method], "success": list(success), "runs": runs}
    scripted = None
    if (folder / SCRIPTED_FILE).exists():
        record = json.loads((folder / SCRIPTED_FILE).read_text())
        wins = [float(e["success"]) for e in record["episodes"]]
        scripted = {"success": list(wilson(sum(wins), len(wins))), "episodes": len(wins), "policy": record["policy"]}
    return {"folder": str(folder), "methods": methods, "scripted": scripted}


def summarise_difficulty(folders: list[Path]) -> dict:
    if len(folders) > len(RUNG_NAMES):
        raise MissingInput(f"difficulty= names {len(folders)} rungs; at most {len(RUNG_NAMES)}")
    return {name: read_rung(Path(f)) for name, f in zip(RUNG_NAMES, folders)}


def method_labels(rungs: dict) -> dict[str, str]:
    """method -> its legend: its row name, or the row names per rung where the rungs name it differently."""
    names: dict[str, list[str]] = {}
    for data in rungs.values():
        for method, row in data["methods"].items():
            names.setdefault(method, [])
            if row["label"] not in names[method]:
                names[method].append(row["label"])
    return {m: " / ".join(labels) for m, labels in names.items()}


def markdown_difficulty(rungs: dict) -> str:
    """One row per method, one column per rung: SR % [95 % interval] (runs)."""
    labels = method_labels(rungs)

    def cell(value, runs=None):
        if value is None:
            return "—"
        point, low, high = (100 * v for v in value)
        return f"{point:.1f} [{low:.1f}, {high:.1f}]" + (f" ({runs})" if runs is not None else "")

    head = "| method | " + " | ".join(f"{r} (`{d['folder']}`)" for r, d in rungs.items()) + " |"
    lines = [head, "|" + "---|" * (len(rungs) + 1)]
    for method, label in labels.items():
        row = [
            cell(d["methods"][method]["success"], d["methods"][method]["runs"]) if method in d["methods"] else "—"
            for d in rungs.values()
        ]
        lines.append(f"| {label} | " + " | ".join(row) + " |")
    pusher = [cell(d["scripted"]["success"]) if d["scripted"] else "—" for d in rungs.values()]
    lines.append("| privileged pusher (episodes' Wilson interval) | " + " | ".join(pusher) + " |")
    paper = ["—"] * (len(rungs) - 1) + [", ".join(f"{m} {v:.1f}" for m, v in PAPER_OBJPLACE_10M.items())]
    lines.append("| the paper, 10M steps in AI2-THOR (its ObjPlace) | " + " | ".join(paper) + " |")
    return (
        "Test SR % per ObjPlace difficulty rung: the mean over runs x episodes with the stratified-bootstrap "
        "95 % interval of the suite's summary; for a method with one run (in brackets: the runs), that run's "
        "SR with the Wilson interval of its own test episodes, which says nothing of other seeds.\n\n"
        + "\n".join(lines)
        + "\n"
    )


def plot_difficulty(rungs: dict, out: Path) -> None:
    import matplotlib.pyplot as plt

    from data.atomic import save_figure_atomic
    from rl.plots import method_style

    labels = method_labels(rungs)
    x = np.arange(len(rungs))
    fig, ax = plt.subplots(figsize=(9.5, 4.6))
    for k, (method, label) in enumerate(labels.items()):
        at = [i for i, d in enumerate(rungs.values()) if method in d["methods"]]
        values = np.array([list(rungs.values())[i]["methods"][method]["success"] for i in at]) * 100
        style = method_style(k)
        offset = (k - len(labels) / 2) * 0.03  # intervals side by side, not over each other
        ax.errorbar(
            x[at] + offset,
            values[:, 0],
            yerr=np.clip([values[:, 0] - values[:, 1], values[:, 2] - values[:, 0]], 0, None),  # (rounding)
            marker="o",
            capsize=3,
            label=label,
            **style,
        )
    scripted = [(i, d["scripted"]["success"][0]) for i, d in enumerate(rungs.values()) if d["scripted"]]
    if scripted:
        ax.plot(*zip(*[(i, 100 * v) for i, v in scripted]), "k--", marker="s", label="privileged pusher")
    last = len(rungs) - 1
    for method, value in PAPER_OBJPLACE_10M.items():
        ax.scatter([last + 0.12], [value], marker="*", s=90, color="0.3", zorder=5)
        ax.annotate(f"paper {method} (AI2-THOR, 10M)", (last + 0.15, value), fontsize=7, va="center")
    ax.set_xticks(x, list(rungs))
    ax.set_xlim(-0.4, last + 0.9)
    ax.set_ylim(0, 102)
    ax.set_xlabel("ObjPlace difficulty rung (D1: one push; D2: ~3 pushes; D3: the paper's setting)")
    ax.set_ylabel("test SR %, mean (95 % interval)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    ax.set_title("ObjPlace by difficulty: learnt agents, planners, the pusher")
    fig.tight_layout()
    save_figure_atomic(fig, out)


def difficulty_report(folders: list[Path], out: Path) -> str:
    from data.atomic import write_json_atomic, write_text_atomic

    rungs = summarise_difficulty(folders)
    text = "# ObjPlace by difficulty\n\n" + markdown_difficulty(rungs)
    text += "\nRegenerate: `python -m report difficulty=[" + ",".join(str(f) for f in folders) + "]`\n"
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "README.md", text)
    write_json_atomic(out / "difficulty.json", rungs)
    plot_difficulty(rungs, out / "difficulty.png")
    return text

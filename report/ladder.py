"""A budget ladder's evidence: the suite's records at each rung (``eval_at``), summarised and drawn.

A record of a suite with rungs holds, under ``rungs``, the test of the policy kept at each budget
(the first update reaching it) and of the final one, each on the same test episodes. At each rung
the records become the records of that budget (:func:`at_rung`), so the tables, intervals and
verdicts of :mod:`report.results` apply to each rung as they do to a suite's final policies. The random
policy is untrained: the same at every rung. :func:`plot_sample_efficiency` draws IQM SR and SPL with
their 95 % intervals against env steps, one line per method, with the random policy's and a
privileged scripted agent's lines (``results/<suite>/scripted.json``, from ``bench/objplace_scripted.py`` or
``bench/obsnav_scripted.py``) and the paper's 10M-step numbers, each marked for what it is.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from rl.config import PLANNER, RANDOM


def untrained(method: str, runs: list[dict]) -> bool:
    """The random policy and the planners: no training curve, no rungs (the same row at every budget)."""
    return method == RANDOM or any((r.get("config") or {}).get("policy") == PLANNER for r in runs)


# The paper's Table 1 (ObsNav, SR and SPL %, 10M steps in AI2-THOR): a mark, not a comparison
PAPER_10M = {"obsnav": {"rgbd": (67.1, 25.7), "nie-scratch": (80.0, 31.3)}}
SCRIPTED_FILE = "scripted.json"


def rungs_of(records: dict[str, list[dict]]) -> list[int]:
    """The rungs (env-step budgets) every trained record holds, in order; [] for a suite without."""
    trained = [r for m, rs in records.items() if not untrained(m, rs) for r in rs]
    if not trained or any("rungs" not in r for r in trained):
        return []
    common = set.intersection(*({rung["rung"] for rung in r["rungs"]} for r in trained))
    return sorted(common)


def at_rung(records: dict[str, list[dict]], rung: int) -> dict[str, list[dict]]:
    """The records as they were at ``rung`` env steps: each one's test episodes of that rung's policy."""
    out = {}
    for method, rs in records.items():
        if untrained(method, rs):  # the same at every budget
            out[method] = rs
            continue
        out[method] = []
        for record in rs:
            kept = next(r for r in record["rungs"] if r["rung"] == rung)
            out[method].append(record | {"episodes": kept["episodes"], "test": {"overall": kept["test"]}})
    return out


def summarise_rungs(records: dict[str, list[dict]]) -> dict:
    """{rung: {"steps": the env steps its policies were kept at, "methods": summarise, "comparisons": ...}}."""
    from report.results import summarise, summarise_comparisons

    out = {}
    for rung in rungs_of(records):  # sorted: in budget order
        records_then = at_rung(records, rung)
        methods = summarise(records_then)
        steps = sorted(
            {
                r["global_step"]
                for rs in records.values()
                for rec in rs
                for r in rec.get("rungs", [])
                if r["rung"] == rung
            }
        )
        out[str(rung)] = {
            "steps": steps,
            "methods": methods,
            "comparisons": summarise_comparisons(records_then, summary=methods),
        }
    return out


def markdown_rungs(rungs: dict, suite: str, labels: dict[str, str]) -> str:
    """Per rung: the table of methods with intervals and the verdicts, as for a suite's final policies."""
    from report.results import markdown, markdown_comparisons

    parts = []
    for rung in sorted(rungs, key=int):  # in budget order (summary.json keeps its keys sorted as text)
        summary = rungs[rung]
        steps = ", ".join(map(str, summary["steps"]))
        parts.append(f"#### At {int(rung) // 1000}k env steps (policies kept at {steps} steps)\n")
        parts.append(markdown(summary["methods"], suite, labels))
        if summary["comparisons"]:
            parts.append(markdown_comparisons(summary["comparisons"], labels))
    return "\n".join(parts)


def scripted_reference(folder: Path) -> dict | None:
    """The privileged scripted agent's record beside a suite's records, if there is one."""
    path = Path(folder) / SCRIPTED_FILE
    return json.loads(path.read_text()) if path.exists() else None


def scripted_label(policy: str | None) -> str:
    """The legend of a scripted reference, from its record's ``policy`` ("scripted (privileged): the
    right push, then End"): what it knows or does, so ObsNav's map-reading agent and ObjPlace's oracle
    are told apart."""
    detail = policy.split(": ", 1)[1] if policy and ": " in policy else "knows the map"
    return f"privileged scripted agent ({detail})"


def plot_sample_efficiency(rungs: dict, out: Path, title: str, labels: dict[str, str], references: dict) -> None:
    """IQM SR and SPL (%) with 95 % intervals against env steps, one line per method.

    ``references``: {"random": {"success": x, "spl": y}, "scripted": {...}, "scripted_policy": its record's
    ``policy``, "paper": {method: (sr, spl)}} (fractions for random and scripted, % for the paper's); each
    drawn as a labelled horizontal line, one at 100 % inside the axes, not on their frame."""
    import matplotlib.pyplot as plt

    from data.atomic import save_figure_atomic
    from rl.plots import method_style

    rungs = {rung: rungs[rung] for rung in sorted(rungs, key=int)}  # in budget order
    fig, axes = plt.subplots(1, 2, figsize=(12.5, 4.2))
    steps = {rung: s["steps"][0] if s["steps"] else int(rung) for rung, s in rungs.items()}
    methods = [m for m in labels if m != RANDOM and all(m in s["methods"] for s in rungs.values())]
    for ax, metric, name in ((axes[0], "success", "SR"), (axes[1], "spl", "SPL")):
        for k, method in enumerate(methods):
            x = [steps[r] for r in rungs]
            point, low, high = (
                np.array([100 * rungs[r]["methods"][method][f"{metric}_iqm"][i] for r in rungs]) for i in range(3)
            )
            style = method_style(k)
            runs = rungs[next(iter(rungs))]["methods"][method]["runs"]
            ax.plot(x, point, marker="o", label=f"{labels[method]} ({runs} run{'s' if runs != 1 else ''})", **style)
            ax.fill_between(x, low, high, color=style["color"], alpha=0.15, lw=0)
        for key, colour, text in (
            ("random", "0.45", "uniform random policy"),
            ("scripted", "black", scripted_label(references.get("scripted_policy"))),
        ):
            if references.get(key):
                ax.axhline(100 * references[key][metric], color=colour, ls=":", lw=1.2, label=text)
        for method, values in references.get("paper", {}).items():
            if method in methods:
                ax.axhline(
                    values[0 if metric == "success" else 1],
                    color=method_style(methods.index(method))["color"],
                    ls="-.",
                    lw=0.8,
                    alpha=0.7,
                    label=f"paper, 10M steps in AI2-THOR: {labels[method]}",
                )
        ax.set_xscale("log")
        ax.set_xticks(list(steps.values()), [f"{int(r) / 1000:g}k" for r in steps])  # the rungs' names
        ax.minorticks_off()
        ax.set_xlabel("environment steps (log scale)")
        ax.set_ylabel(f"test {name} %, IQM over runs x scenes (95 % interval)")
        ax.set_ylim(0, 102)  # a reference at 100 % (ObjPlace's oracle) shows above the frame's edge
        ax.set_yticks(range(0, 101, 20))
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.suptitle(title)
    fig.tight_layout()
    save_figure_atomic(fig, out)

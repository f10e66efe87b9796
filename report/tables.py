"""What ``python -m report`` writes: a suite's tables and figures, or the paper's table of runs.

A suite (``dir=results/<suite>``): its committed records become README.md (tables with intervals
and verdicts, per rung for a ladder), summary.json (the statistics, with the digest of the records
they summarise), curves.png and sample_efficiency.png, and the suite's part of docs/results.md
(:mod:`report.results`, :mod:`report.ladder`, :mod:`report.diagnostics`). Runs (``runs=[...]``):
``<runs>/*/eval_<split>.json`` (written by ``python -m rl.eval``) in the layout of the paper's
tables, one row per method, SR (%), FDT (m) and SPL (%) per task, as markdown and CSV; several
folders (one per seed) give means over the runs, with each run's SR beside the mean.
"""

from __future__ import annotations

import csv
import hashlib
import json
from dataclasses import MISSING, fields
from pathlib import Path

import numpy as np

from cli import UsageError, config_group, generated_block, renew_generated_block
from data.atomic import finite_or_none, write_json_atomic, write_text_atomic
from nie_models import zoo
from report.diagnostics import markdown_diagnostics, summarise_diagnostics
from report.ladder import (
    PAPER_10M,
    markdown_rungs,
    plot_sample_efficiency,
    rungs_of,
    scripted_reference,
    summarise_rungs,
    untrained,
)
from rl.config import PLANNER, RANDOM
from rl.plots import plot_curves
from rl.tasks import TASKS, Rewards

README_MARK = "report results/{suite}"  # docs/results.md's and README.md's <!-- report results/SUITE --> parts


def row_label(record: dict) -> str:
    """A table row's name, from what a record (or an eval file) says it is, never from a folder's name.

    In order: the ``label`` the record holds (its suite's ``labels:``, stored by rl.suite); the suite's
    ``labels:`` for the method (conf/suite/<the record's suite>.yaml: records made before labels were
    stored); else the fields it holds: the model's label (conf/model), then in brackets the nie option's
    (conf/nie: "NIE (pretrained, frozen)"), an engine other than the affine one ("rigid engine"), each
    reward that differs from its task's ("failed_end=-1") and ``init_from``. The random baseline is
    "Random policy".
    """
    if record.get("label"):
        return record["label"]
    suite = config_group("suite").get(str(record.get("suite")), {}) if record.get("suite") else {}
    if (given := (suite.get("labels") or {}).get(record.get("method"))) is not None:
        return given
    config = record.get("config") or {}
    if record.get("method") == RANDOM or config.get("policy") == RANDOM:  # a suite's random_baseline
        return "Random policy"
    if config.get("policy") == PLANNER:
        return planner_label(config.get("planner") or {})
    model = config.get("model") or {}
    if not model.get("name"):
        return str(record.get("method", "?"))
    label = model.get("label") or zoo.zoo_model(model["name"]).label
    extras = []
    nie = config.get("nie") or {}
    if nie.get("label"):
        extras.append(nie["label"])
    engine = record.get("engine") or (model.get("nie_config") or {}).get("predictor")
    if nie and engine and engine != "affine":
        extras.append(f"{engine} engine")
    task = config.get("task") or {}
    defaults = {f.name: f.default for f in fields(Rewards) if f.default is not MISSING}
    defaults |= (config_group("task").get(task.get("name"), {}).get("rewards") or {}) if task.get("name") else {}
    for key, value in sorted((task.get("rewards") or {}).items()):
        if key in defaults and value != defaults[key]:
            extras.append(f"{key}={value:g}")
    if config.get("init_from"):
        extras.append(f"from {config['init_from']}")
    return f"{label} ({'; '.join(extras)})" if extras else label


def planner_label(planner: dict) -> str:
    """ "Planner (ego-motion only)", "Planner (pybullet)", "Planner (engine bedrooms_64)": the model it searched."""
    model = planner.get("model", "?")
    if model == "engine":
        return f"Planner (engine {Path(str(planner.get('engine', '?'))).stem})"
    return f"Planner ({'ego-motion only' if model == 'ego' else model})"


def row_labels(records: dict[str, list[dict]]) -> dict[str, str]:
    """{method: its row's name} of a suite's records; the records of one method must agree on it."""
    labels = {}
    for method, runs in records.items():
        names = sorted({row_label(r) for r in runs})
        if len(names) > 1:
            raise UsageError(
                f"the records of method {method} name different methods ({', '.join(names)}): one row each"
            )
        labels[method] = names[0]
    if len(set(labels.values())) < len(labels):
        twice = sorted({v for v in labels.values() if list(labels.values()).count(v) > 1})
        raise UsageError(f"two methods would share the row {twice[0]!r}: give them labels: in their suites")
    return labels


def method_order(methods) -> list[str]:
    """The paper's row order (the zoo's), each model's +nie=... runs after it; unknown methods last."""
    rows = {name: k for k, name in enumerate(zoo.model_names())} | {RANDOM: -1}  # the floor first
    return sorted(methods, key=lambda m: (rows.get(m.partition("-")[0], len(rows)), m))


def gather(runs, split: str) -> dict:
    """{task: {row label: [metrics, one per runs folder]}} from <runs>/*/eval_<split>.json, each row named
    by what its file says it is (rl.eval records its policy's config; older files: the run's policy file).

    ``runs`` is one folder or several (one per seed, say): a method found in
    several folders gets one entry from each, in the order given.
    """
    folders = [Path(runs)] if isinstance(runs, (str, Path)) else [Path(r) for r in runs]
    table: dict = {}
    for folder in folders:
        for path in sorted(folder.glob(f"*/eval_{split}.json")):
            result = json.loads(path.read_text())
            about = result if "config" in result else _run_config(path.parent)
            task = (about.get("config") or {}).get("task", {}).get("name") or path.parent.name.partition("-")[0]
            table.setdefault(task, {}).setdefault(row_label(about), []).append(result["overall"])
    return table


def _run_config(run: Path) -> dict:
    """What an eval file from before rl.eval recorded it says of its run: the run's own policy file's config."""
    from rl import checkpoint

    for name in checkpoint.FILES:
        if (run / name).exists():
            blob = checkpoint.load(run / name)
            return {
                "config": blob["config"],
                "engine": (blob["policy_config"].get("nie_config") or {}).get("predictor"),
            }
    return {"method": run.name, "config": {"policy": RANDOM} if run.name.endswith(f"-{RANDOM}") else {}}


def label_order(labels) -> list[str]:
    """Row labels in the paper's order (the zoo's): the random policy first, each model's variants after it."""
    rows = {zoo.zoo_model(name).label: k for k, name in enumerate(zoo.model_names())} | {"Random policy": -1}
    return sorted(labels, key=lambda label: (rows.get(label.split(" (")[0], len(rows)), label))


def _cells(results: list[dict]) -> list[str]:
    """Mean SR, FDT, SPL over the runs; with several runs the SR of each follows in brackets."""
    mean = {k: float(np.mean([r[k] for r in results])) for k in ("success", "fdt", "spl")}
    sr = f"{100 * mean['success']:.1f}"
    if len(results) > 1:
        sr += " (" + " / ".join(f"{100 * r['success']:.0f}" for r in results) + ")"
    return [sr, f"{mean['fdt']:.3f}", f"{100 * mean['spl']:.1f}"]


def write_tables(table: dict, out: Path, split: str) -> str:
    methods = label_order({m for t in table.values() for m in t})
    tasks = [t for t in TASKS if t in table]
    head = "| method | " + " | ".join(f"{t} SR % | {t} FDT m | {t} SPL % | runs" for t in tasks) + " |"
    lines = [f"Results on the {split} split (means over runs; SR of each run in brackets)", ""]
    lines += [head, "|---|" + "---|" * (4 * len(tasks))]
    rows = []
    for m in methods:
        cells = []
        for t in tasks:
            results = table[t].get(m)
            cells += [*_cells(results), str(len(results))] if results else ["", "", "", "0"]
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
        rows.append([m, *cells])
    text = "\n".join(lines) + "\n"
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / f"table_{split}.md", text)
    with open(out / f"table_{split}.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["method", *[f"{t}_{k}" for t in tasks for k in ("sr", "fdt", "spl", "runs")]])
        w.writerows(rows)
    return text


def records_digest(folder: Path) -> str:
    """sha256 of a suite's record files (names and bytes): summary.json says which records it summarises."""
    digest = hashlib.sha256()
    for path in sorted(Path(folder).glob("*/seed*.json")):
        digest.update(path.relative_to(folder).as_posix().encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


def suite_summary(folder: Path) -> dict:
    """summary.json of a suite: the bootstrap statistics of its records (the slow part), and their digest."""
    from report.results import load_records, summarise, summarise_comparisons, summarise_learned_masks

    records = load_records(folder)
    check_rows(records)
    methods = summarise(records)
    summary = {
        "labels": row_labels(records),  # each method's row name, from its records (suite_text renders it)
        "methods": methods,
        "comparisons": summarise_comparisons(records, summary=methods),
        "learned_masks": summarise_learned_masks(records),
    }
    if rungs_of(records):  # a budget ladder: the same at each rung
        summary["rungs"] = summarise_rungs(records)
    if diagnostics := summarise_diagnostics(records):  # runs that logged their gradients
        summary["diagnostics"] = diagnostics
    return json.loads(json.dumps(summary)) | {"records_sha256": records_digest(folder)}


def summary_labels(summary: dict) -> dict[str, str]:
    """{method: row name} in the tables' order, as the summary holds them (from the records)."""
    held = summary.get("labels") or {}
    return {m: held.get(m, m) for m in method_order(summary["methods"])}


# what makes records one row: a row pools the seeds of one method, trained and tested alike
ROW_KEYS = {
    "suite": lambda r: r.get("suite"),
    "budget (total_steps)": lambda r: (r.get("config") or {}).get("total_steps"),
    "train episodes": lambda r: (r.get("config") or {}).get("episodes"),
    "test episodes": lambda r: (r.get("test") or {}).get("episodes_file"),
    "test episode count": lambda r: len(r.get("episodes") or []),
    "rungs": lambda r: [g.get("rung") for g in r.get("rungs") or []],
}


def check_rows(records: dict[str, list[dict]]) -> None:
    """Refuse a row whose records come from different suites, budgets or test episodes: pooled, their
    seeds would read as one method's and are not."""
    for method, runs in records.items():
        for what, of in ROW_KEYS.items():
            values = {json.dumps(of(r), sort_keys=True) for r in runs}
            if len(values) > 1:
                raise UsageError(
                    f"the records of {method} differ in {what} ({', '.join(sorted(values))}): one row pools "
                    "runs made alike; move the others to their own suite folder"
                )


def suite_text(suite: str, summary: dict) -> str:
    """The text of a suite's README.md (and of its part of the project README), from its summary alone."""
    from report.power import markdown_runs
    from report.results import markdown, markdown_comparisons, markdown_learned_masks

    labels = summary_labels(summary)
    text = markdown(summary["methods"], suite, labels)
    text += "\n" + markdown_runs(summary["methods"], labels)
    if summary.get("comparisons"):
        text += "\n" + markdown_comparisons(summary["comparisons"], labels)
    if summary["learned_masks"]:
        text += "\n" + markdown_learned_masks(summary["learned_masks"], labels)
    if summary.get("rungs"):
        text += "\n### The ladder: each rung's test, on the same episodes\n\n" + markdown_rungs(
            summary["rungs"], suite, labels
        )
    if summary.get("diagnostics"):
        text += "\n### Training diagnostics\n\n" + markdown_diagnostics(summary["diagnostics"], labels)
    return text


def suite_tables(folder: Path) -> tuple[str, dict]:
    """The text of a suite's README.md and its summary.json, from its records alone."""
    summary = suite_summary(folder)
    return suite_text(Path(folder).name, summary), summary


def suite_report(folder: Path) -> str:
    """README.md (the tables with intervals), summary.json and curves.png of a suite's records."""
    from report.results import load_records

    summaries = finite_or_none(suite_summary(folder))  # strict JSON (no NaN), and the tables are its rendering
    text = suite_text(Path(folder).name, summaries)
    write_text_atomic(folder / "README.md", text)
    write_json_atomic(folder / "summary.json", summaries)
    records = load_records(folder)
    labels = summaries["labels"]
    curves = {
        labels[m]: [r["curve"] for r in records[m]] for m in method_order(records) if not untrained(m, records[m])
    }
    if curves:
        plot_curves(curves, folder / "curves.png", f"suite {folder.name}: training curves")
    else:  # only untrained baselines so far: no empty axes, and no stale curves of records since removed
        (folder / "curves.png").unlink(missing_ok=True)
    if summaries.get("rungs"):
        plot_ladder(folder, summaries, records)
    return text


def plot_ladder(folder: Path, summary: dict, records: dict) -> None:
    """sample_efficiency.png: the rungs' IQM SR and SPL, beside the random policy, the privileged
    scripted agent (where results/<suite>/scripted.json is) and the paper's 10M-step numbers."""
    task = next(iter(records.values()))[0]["task"]
    references = {"paper": PAPER_10M.get(task, {})}
    if RANDOM in summary["methods"]:
        references["random"] = {k: summary["methods"][RANDOM][f"{k}_iqm"][0] for k in ("success", "spl")}
    if scripted := scripted_reference(folder):
        references["scripted"], references["scripted_policy"] = scripted["overall"], scripted.get("policy")
    labels = summary_labels(summary)
    title = f"suite {folder.name}: test SR and SPL against the training budget"
    plot_sample_efficiency(summary["rungs"], folder / "sample_efficiency.png", title, labels, references)


def readme_block(readme: str, suite: str) -> str | None:
    """The generated part of the project README for ``suite`` (between its markers), or None."""
    return generated_block(readme, README_MARK.format(suite=suite))


def update_readme(readme_path: Path, folder: Path, text: str) -> bool:
    """Put ``text`` between the suite's markers in the project README; False if it has none."""
    return renew_generated_block(readme_path, README_MARK.format(suite=folder.name), text)

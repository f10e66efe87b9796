"""``python -m rl.report dir=results/<suite>`` or ``runs=[...]``: the paper's tables, and curves.

``dir=results/<suite>``: a suite's committed records as tables with intervals,
verdicts and plots (rl.results, rl.ladder), written beside the records and
into docs/results.md. Without ``dir``, gathers ``runs/rl/*/eval_<split>.json``
(written by ``python -m rl.eval``) into the layout of the paper's tables: one
row per method, SR (%), FDT (m) and SPL (%) per task, as markdown and CSV, and
plots every run's training curves into one PNG. Several folders
(``runs=[runs/seed0,runs/seed1]``, one per seed) give means over the runs,
with each run's SR beside the mean.
"""

from __future__ import annotations

import csv
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib
import numpy as np

from cli import config_group, generated_block, renew_generated_block, run_main
from cli.args import settings
from data.atomic import finite_or_none, save_figure_atomic, write_json_atomic, write_text_atomic
from nie_models import zoo
from rl.ladder import PAPER_10M, markdown_rungs, plot_sample_efficiency, rungs_of, scripted_reference, summarise_rungs
from rl.plot_style import method_style
from rl.results import RANDOM
from rl.run_log import read_metrics
from rl.tasks import TASKS
from rl.training_diagnostics import markdown_diagnostics, summarise_diagnostics

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import FuncFormatter  # noqa: E402


def method_label(method: str) -> str:
    """A run's row name in the tables, from its folder name's method part: ``<model>[-<nie>[-<engine>]]``.

    The model's label (conf/model) and, for ``+nie=...`` runs, the nie option's
    (conf/nie): ``nie-pretrained`` is "NIE (pretrained, frozen)"; an engine other
    than the affine one (``nie.predictor``, the dynamics benchmark's) is named
    after it: ``nie-pretrained-relational``. A suite's own variant of a model keeps
    its suffix: ``rgbd-failed-end`` is "PPO (failed-end)". Unknown methods keep their key.
    """
    if method == RANDOM:  # a suite's random_baseline
        return "Random policy"
    model, _, nie = method.partition("-")
    nie, _, engine = nie.partition("-")
    if model not in zoo.model_names():
        return method
    if nie and nie not in config_group("nie") and method.replace("-", "_") in zoo.model_names():
        return zoo.zoo_model(method.replace("-", "_")).label  # a zoo model's own name (nie-detached: nie_detached)
    label = zoo.zoo_model(model).label
    if nie and nie not in config_group("nie"):  # a variant of the suite's own (rgbd-failed-end): never two "PPO" rows
        return f"{label} ({method.partition('-')[2]})"
    extra = config_group("nie").get(nie, {}).get("label") if nie else None
    if extra and engine:
        extra = f"{extra}; {engine} engine"
    return f"{label} ({extra})" if extra else label


def method_order(methods) -> list[str]:
    """The paper's row order (the zoo's), each model's +nie=... runs after it; unknown methods last."""
    rows = {name: k for k, name in enumerate(zoo.model_names())} | {RANDOM: -1}  # the floor first
    return sorted(methods, key=lambda m: (rows.get(m.partition("-")[0], len(rows)), m))


def _read_curve(path: Path):
    rows = read_metrics(path, ("global_step", "success", "spl"))
    return [int(r["global_step"]) for r in rows], [_nan(r["success"]) for r in rows], [_nan(r["spl"]) for r in rows]


def plot_curves(curves: dict[str, list[list[dict]]], out: Path, title: str = "") -> None:
    """Like :func:`plot_training`, from the curves stored in suite records: {label: [one curve per run]}."""

    def columns(curve):
        steps = [row["global_step"] for row in curve]
        return steps, [_nan(row["success"]) for row in curve], [_nan(row["spl"]) for row in curve]

    _plot({name: [columns(c) for c in runs] for name, runs in curves.items()}, out, title)


def _nan(value) -> float:
    return float("nan") if value is None else float(value)


def plot_training(metrics_csvs, out: Path, title: str = "") -> None:
    """Success rate and SPL (last 100 episodes) against steps, one line per run.

    ``metrics_csvs``: a path, or {name: path or [paths]}. A name with several
    runs (seeds) is drawn as their mean, with the band between the lowest and
    the highest run.
    """
    if isinstance(metrics_csvs, (str, Path)):
        metrics_csvs = {title or Path(metrics_csvs).parent.name: Path(metrics_csvs)}
    runs = {
        name: [_read_curve(p) for p in ([paths] if isinstance(paths, (str, Path)) else paths)]
        for name, paths in metrics_csvs.items()
    }
    _plot(runs, out, title)


def _plot(runs: dict[str, list[tuple]], out: Path, title: str) -> None:
    """One line per name (the mean of its runs, with the min-max band when there are several)."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 3.8))
    for k, (name, curves) in enumerate(runs.items()):
        grid = np.asarray(curves[0][0] if len(curves) == 1 else np.linspace(0, min(c[0][-1] for c in curves), 200))
        style = method_style(k)
        label = name if len(curves) == 1 else f"{name} (mean of {len(curves)}, band: min-max)"
        for ax, column in zip(axes, (1, 2)):
            values = np.array([np.interp(grid, c[0], np.nan_to_num(c[column])) for c in curves])
            ax.plot(grid, values.mean(0), label=label, **style)
            if len(curves) > 1:
                ax.fill_between(grid, values.min(0), values.max(0), color=style["color"], alpha=0.15, lw=0)
    for ax, label in zip(axes, ("success rate (train, last 100 episodes)", "SPL (train)")):
        ax.set_xlabel("environment steps")
        ax.xaxis.set_major_formatter(FuncFormatter(_thousands))
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, out)


save_figure = save_figure_atomic


DIAGNOSTIC_PANELS = (  # (title, columns, log scale)
    ("gradient norm on the shared encoder", ("ppo_grad_encoder", "nie_grad_encoder"), True),
    ("gradient norm on the engine", ("ppo_grad_engine", "nie_grad_engine"), True),
    ("cosine(PPO, alpha L_NIE) on the encoder", ("grad_cosine_encoder",), False),
    ("summed gradient: norm before the clip, clip factor", ("grad_norm", "clip_factor"), True),
    ("share of Adam steps eps dominates", ("adam_eps_share",), False),
    ("explained variance of the returns", ("explained_variance",), False),
    ("transitions with an observed object", ("object_share",), False),
    ("losses", ("nie_loss", "entropy", "value_loss"), True),
)


def plot_diagnostics(metrics_csv: Path, out: Path, title: str = "") -> None:
    """The per-update training diagnostics of one run (rl.train's metrics.csv), a panel each; a
    column the run has no values for (no engine, PPO alone) is left out of its panel."""
    rows = read_metrics(metrics_csv)
    fig, axes = plt.subplots(2, 4, figsize=(16, 6.4))
    for ax, (name, columns, log) in zip(axes.flat, DIAGNOSTIC_PANELS):
        for column in columns:
            points = [(int(r["global_step"]), r[column]) for r in rows if r[column] is not None]
            if points:
                ax.plot(*zip(*points), label=column, lw=1, marker="." if len(points) < 30 else None)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("environment steps", fontsize=8)
        ax.xaxis.set_major_formatter(FuncFormatter(_thousands))
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        if log and ax.lines and all(min(line.get_ydata()) > 0 for line in ax.lines):
            ax.set_yscale("log")
        if ax.lines:
            ax.legend(fontsize=7)
        else:
            ax.text(0.5, 0.5, "not in this run", ha="center", va="center", transform=ax.transAxes, fontsize=8)
    fig.suptitle(f"{title}: training diagnostics per update" if title else "training diagnostics per update")
    fig.tight_layout()
    save_figure(fig, out)


def _thousands(x, _pos=None) -> str:
    """Tick labels that read at a glance: 10k, 1.5M."""
    if abs(x) >= 1e6:
        return f"{x / 1e6:g}M"
    return f"{x / 1e3:g}k" if abs(x) >= 1e3 else f"{x:g}"


def gather(runs, split: str) -> dict:
    """{task: {method key: [metrics, one per runs folder]}} from <runs>/<task>-<method>/eval_<split>.json.

    ``runs`` is one folder or several (one per seed, say): a method found in
    several folders gets one entry from each, in the order given.
    """
    folders = [Path(runs)] if isinstance(runs, (str, Path)) else [Path(r) for r in runs]
    table: dict = {}
    for folder in folders:
        for path in sorted(folder.glob(f"*/eval_{split}.json")):
            result = json.loads(path.read_text())
            task, _, method = path.parent.name.partition("-")
            table.setdefault(task, {}).setdefault(method, []).append(result["overall"])
    return table


def _cells(results: list[dict]) -> list[str]:
    """Mean SR, FDT, SPL over the runs; with several runs the SR of each follows in brackets."""
    mean = {k: float(np.mean([r[k] for r in results])) for k in ("success", "fdt", "spl")}
    sr = f"{100 * mean['success']:.1f}"
    if len(results) > 1:
        sr += " (" + " / ".join(f"{100 * r['success']:.0f}" for r in results) + ")"
    return [sr, f"{mean['fdt']:.3f}", f"{100 * mean['spl']:.1f}"]


def write_tables(table: dict, out: Path, split: str) -> str:
    methods = method_order({m for t in table.values() for m in t})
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
        lines.append(f"| {method_label(m)} | " + " | ".join(cells) + " |")
        rows.append([method_label(m), *cells])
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
    from rl.results import load_records, summarise, summarise_comparisons, summarise_learned_masks

    records = load_records(folder)
    methods = summarise(records)
    summary = {
        "methods": methods,
        "comparisons": summarise_comparisons(records, summary=methods),
        "learned_masks": summarise_learned_masks(records),
    }
    if rungs_of(records):  # a budget ladder: the same at each rung
        summary["rungs"] = summarise_rungs(records)
    if diagnostics := summarise_diagnostics(records):  # runs that logged their gradients
        summary["diagnostics"] = diagnostics
    return json.loads(json.dumps(summary)) | {"records_sha256": records_digest(folder)}


def suite_text(suite: str, summary: dict) -> str:
    """The text of a suite's README.md (and of its part of the project README), from its summary alone."""
    from rl.results import markdown, markdown_comparisons, markdown_learned_masks

    labels = {m: method_label(m) for m in method_order(summary["methods"])}
    text = markdown(summary["methods"], suite, labels)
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
    from rl.results import load_records

    summaries = finite_or_none(suite_summary(folder))  # strict JSON (no NaN), and the tables are its rendering
    text = suite_text(Path(folder).name, summaries)
    write_text_atomic(folder / "README.md", text)
    write_json_atomic(folder / "summary.json", summaries)
    records = load_records(folder)
    curves = {method_label(m): [r["curve"] for r in records[m]] for m in method_order(records) if m != RANDOM}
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
        references["scripted"] = scripted["overall"]
    labels = {m: method_label(m) for m in method_order(summary["methods"])}
    title = f"suite {folder.name}: test SR and SPL against the training budget"
    plot_sample_efficiency(summary["rungs"], folder / "sample_efficiency.png", title, labels, references)


def readme_block(readme: str, suite: str) -> str | None:
    """The generated part of the project README for ``suite`` (between its markers), or None."""
    return generated_block(readme, f"rl.report results/{suite}")


def update_readme(readme_path: Path, folder: Path, text: str) -> bool:
    """Put ``text`` between the suite's markers in the project README; False if it has none."""
    return renew_generated_block(readme_path, f"rl.report results/{folder.name}", text)


@dataclass
class ReportConfig:
    """Every setting of ``python -m rl.report``."""

    dir: str | None = None  # a suite's results folder (rl.suite's records, e.g. results/obsnav_ladder)
    runs: list[str] = field(default_factory=lambda: ["runs/rl"])  # without dir: evaluated runs, one folder per seed
    split: str = "test"  # without dir: whose eval_<split>.json to gather
    out: str = "runs/report"  # without dir: where the tables go; with it, the cache of probabilities of improvement
    readme: str = "docs/results.md"  # with dir: whose <!-- rl.report results/SUITE --> part to renew


def main(argv=None) -> int:
    args = settings(ReportConfig, argv, "rl.report", positional="dir")
    if args.dir:
        import rl.results

        rl.results.P_IMPROVEMENT_CACHE = Path(args.out) / "p_improvement_cache.json"
        folder = Path(args.dir)
        text = suite_report(folder)
        print(text)
        figures = [f for f in ("curves.png", "sample_efficiency.png") if (folder / f).exists()]
        print(f"wrote {folder}/README.md, summary.json" + "".join(f", {f}" for f in figures))
        if Path(args.readme).exists() and update_readme(Path(args.readme), folder, text):
            print(f"updated the tables of {folder.name} in {args.readme}")
        return 0
    runs, out = [Path(r) for r in args.runs], Path(args.out)
    table = gather(runs, args.split)
    if not table:
        where = ", ".join(f"{r}/*/eval_{args.split}.json" for r in runs)
        raise FileNotFoundError(f"no {where}; run `python -m rl.eval run=DIR` first")
    print(write_tables(table, out, args.split))
    curves: dict[str, list[Path]] = {}
    for r in runs:  # the same run name in several folders: one curve, their mean
        for p in sorted(r.glob("*/metrics.csv")):
            curves.setdefault(p.parent.name, []).append(p)
    if curves:
        plot_training(curves, out / "training_curves.png", "training curves")
    print(f"wrote {out}/table_{args.split}.md, .csv and training_curves.png")
    return 0


if __name__ == "__main__":
    run_main(main)

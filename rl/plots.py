"""One run's figures, and the look every plot of the project shares.

``training_curves.png`` (success rate and SPL of the last 100 training episodes against env steps)
and ``diagnostics.png`` (the per-update gradient diagnostics of ``metrics.csv``) are drawn by
``rl.train`` beside each run; the report layer draws a suite's curves from its records with the same
code. :func:`method_style` gives each line of a figure a colour and a line style of its own.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np

from data.atomic import save_figure_atomic
from rl.run_log import read_metrics

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import FuncFormatter  # noqa: E402

LINE_STYLES = ("-", "--", "-.", ":")


def method_style(k: int) -> dict:
    """A colour and line style of its own for the k-th line of a plot (10 colours x 4 styles before a
    repeat): no two methods of one figure look alike."""
    colours = plt.colormaps["tab10"].colors
    return {"color": colours[k % len(colours)], "linestyle": LINE_STYLES[(k // len(colours)) % len(LINE_STYLES)]}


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
        ax.xaxis.set_major_formatter(FuncFormatter(thousands))
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.suptitle(title)
    fig.tight_layout()
    save_figure_atomic(fig, out)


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
        ax.xaxis.set_major_formatter(FuncFormatter(thousands))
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
    save_figure_atomic(fig, out)


def thousands(x, _pos=None) -> str:
    """Tick labels that read at a glance: 10k, 1.5M."""
    if abs(x) >= 1e6:
        return f"{x / 1e6:g}M"
    return f"{x / 1e3:g}k" if abs(x) >= 1e3 else f"{x:g}"

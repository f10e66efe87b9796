"""``python -m report dir=results/<suite>`` (a suite's records), ``runs=[...]`` (evaluated runs) or
``difficulty=[results/<suite of D1>,...]`` (ObjPlace's difficulty ladder, :mod:`report.difficulty`).

The layer that turns records into tables, verdicts and figures (DESIGN.md: the records-to-tables-to-
README code is one layer of its own, above the applications). ``dir=``: a suite's committed records
(``rl.suite``'s) as README.md, summary.json and plots beside them, and the suite's part of
docs/results.md. Without ``dir``: the paper's table of ``runs/rl/*/eval_<split>.json`` and every run's
training curves in one PNG. What each writes: :mod:`report.tables`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from cli import MissingInput
from cli.args import settings
from report import results
from report.tables import gather, suite_report, update_readme, write_tables
from rl.plots import plot_training


@dataclass
class ReportConfig:
    """Every setting of ``python -m report``."""

    dir: str | None = None  # a suite's results folder (rl.suite's records, e.g. results/obsnav_ladder)
    runs: list[str] = field(default_factory=lambda: ["runs/rl"])  # without dir: evaluated runs, one folder per seed
    split: str = "test"  # without dir: whose eval_<split>.json to gather
    out: str = "runs/report"  # without dir: where the tables go; with it, the cache of probabilities of improvement
    readme: str = "docs/results.md"  # with dir: whose <!-- report results/SUITE --> part to renew
    # ObjPlace's difficulty ladder: the rungs' suite folders in order (D1, D2, ...), each reported already
    difficulty: list[str] = field(default_factory=list)
    difficulty_out: str = "results/objplace_difficulty"  # with difficulty: where its table and figure go
    # the suites whose planner records to set beside each planner model's benchmark error (report.planners)
    planners: list[str] = field(default_factory=list)
    planners_out: str = "results/planners"  # with planners: where its table goes


def main(argv=None) -> int:
    args = settings(ReportConfig, argv, "report", positional="dir")
    if args.difficulty:
        from report.difficulty import difficulty_report

        out = Path(args.difficulty_out)
        print(difficulty_report([Path(f) for f in args.difficulty], out))
        print(f"wrote {out}/README.md, difficulty.json, difficulty.png")
        return 0
    if args.planners:
        from report.planners import planners_report

        out = Path(args.planners_out)
        print(planners_report([Path(f) for f in args.planners], out))
        print(f"wrote {out}/README.md, planners.json")
        return 0
    if args.dir:
        results.P_IMPROVEMENT_CACHE = Path(args.out) / "p_improvement_cache.json"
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
        raise MissingInput(f"no {where}; run `python -m rl.eval run=DIR` first")
    print(write_tables(table, out, args.split))
    curves: dict[str, list[Path]] = {}
    for r in runs:  # the same run name in several folders: one curve, their mean
        for p in sorted(r.glob("*/metrics.csv")):
            curves.setdefault(p.parent.name, []).append(p)
    if curves:
        plot_training(curves, out / "training_curves.png", "training curves")
    print(f"wrote {out}/table_{args.split}.md, .csv and training_curves.png")
    return 0

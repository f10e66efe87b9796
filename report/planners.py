"""What an engine's benchmark error buys as a planner: each planner model's k-step keypoint error (the
dynamics benchmark's test split) beside its planner's SR at each ObjPlace rung and on the ObsNav ladder.

    python -m report planners=[results/objplace_ladder,results/objplace_d2,results/objplace_d3,results/obsnav_ladder]

Writes ``results/planners/README.md`` and ``planners.json`` (``planners_out=``). The errors come from
``results/dynamics_bedrooms_64/<engine>.json`` (``python -m train_nie.benchmark``'s records: the
engine's and, as "ego-motion only", the ego-motion baseline's); the SR from each rung's planner records
(``results/<suite>/planner-*/seed*.json``), with the Wilson interval of their test episodes. The pybullet
model has no benchmark row: it is the world itself (error 0 by construction, up to the solver's jitter).
"""

from __future__ import annotations

import json
from pathlib import Path

from cli import MissingInput
from report.power import wilson

BENCHMARK = Path("results/dynamics_bedrooms_64")
# planner method -> (its row name, the benchmark record, which of its columns)
MODELS = {
    "planner-ego": ("ego-motion only", "nie.json", "egomotion"),
    "planner-nie": ("NIE", "nie.json", "model"),
    "planner-nie-ego-exact": ("NIE (ego-exact)", "ego_exact.json", "model"),
    "planner-nie-no-vo": ("NIE w/o VO", "nie_no_vo.json", "model"),
    "planner-pybullet": ("pybullet world (the ceiling)", None, None),
}
HORIZONS = ("1", "3", "5")


def benchmark_errors(record: str | None, column: str | None, folder: Path = BENCHMARK) -> dict:
    """One-step L1 (m) on all slots and on pushed ones, push pose error (cm), open-loop L1 at k."""
    if record is None:
        return {}
    path = folder / record
    if not path.exists():
        raise MissingInput(f"{path}: no dynamics benchmark record; see docs/nie.md for its command")
    test = json.loads(path.read_text())["splits"]["test"]
    return {
        "one_step_all": test["one_step"]["all"][column],
        "one_step_push": test["one_step"]["push"][column],
        "push_pose_cm": test["pose"]["all"][column]["cm"] if column != "egomotion" else None,
        **{f"open_loop_k{k}": test["rollout"]["k"][k][column] for k in HORIZONS},
    }


def planner_sr(folder: Path, method: str) -> dict | None:
    """The method's SR over all its records' test episodes, with their Wilson interval."""
    records = sorted((folder / method).glob("seed*.json"))
    if not records:
        return None
    wins = [float(e["success"]) for r in records for e in json.loads(r.read_text())["episodes"]]
    return {"success": list(wilson(sum(wins), len(wins))), "episodes": len(wins), "runs": len(records)}


def summarise_planners(folders: list[Path], benchmark: Path = BENCHMARK) -> dict:
    out = {}
    for method, (name, record, column) in MODELS.items():
        rungs = {Path(f).name: planner_sr(Path(f), method) for f in folders}
        if any(rungs.values()):
            out[method] = {"model": name, "errors": benchmark_errors(record, column, benchmark), "rungs": rungs}
    return out


def markdown_planners(summary: dict, folders: list[Path]) -> str:
    def num(value, digits):
        return "–" if value is None else f"{value:.{digits}f}"

    names = [Path(f).name for f in folders]
    head = "| model | one-step L1 m (all / push) | push pose cm | open-loop L1 m, k = 1 / 3 / 5 | "
    head += " | ".join(f"SR % `{n}` [Wilson 95 %] (episodes)" for n in names) + " |"
    lines = [head, "|" + "---|" * (4 + len(names))]
    for row in summary.values():
        e = row["errors"]
        errors = (
            f"{num(e.get('one_step_all'), 4)} / {num(e.get('one_step_push'), 4)} | {num(e.get('push_pose_cm'), 1)} | "
            + " / ".join(num(e.get(f"open_loop_k{k}"), 4) for k in HORIZONS)
            if e
            else "0 (the world itself) | 0 | 0"
        )
        cells = []
        for n in names:
            sr = row["rungs"].get(n)
            cells.append(
                "—"
                if sr is None
                else f"{100 * sr['success'][0]:.1f} [{100 * sr['success'][1]:.1f}, {100 * sr['success'][2]:.1f}] "
                f"({sr['episodes']})"
            )
        lines.append(f"| {row['model']} | {errors} | " + " | ".join(cells) + " |")
    return (
        "Each planner model's keypoint error on the dynamics benchmark's test split (bedrooms_64: L1 of the "
        "predicted keypoints, m; open loop: k imagined steps from one observation) beside its planner's test SR "
        "(one seed of CEM draws; the interval is its episodes' only).\n\n" + "\n".join(lines) + "\n"
    )


def planners_report(folders: list[Path], out: Path, benchmark: Path = BENCHMARK) -> str:
    from data.atomic import write_json_atomic, write_text_atomic

    summary = summarise_planners(folders, benchmark)
    if not summary:
        raise MissingInput(f"no planner records (planner-*/seed*.json) in {', '.join(map(str, folders))}")
    text = "# What the engine buys as a planner\n\n" + markdown_planners(summary, folders)
    text += "\nRegenerate: `python -m report planners=[" + ",".join(str(f) for f in folders) + "]`\n"
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "README.md", text)
    write_json_atomic(out / "planners.json", summary)
    return text

"""report.difficulty: ObjPlace's rungs in one table and figure, from the rungs' suite summaries."""

import json

import pytest

from report.difficulty import PAPER_OBJPLACE_10M, difficulty_report


def write_rung(folder, methods: dict, scripted: list[float] | None):
    folder.mkdir(parents=True)
    summary = {"labels": {m: label for m, (label, _) in methods.items()}, "methods": {}}
    for m, (_, per_run) in methods.items():
        summary["methods"][m] = {
            "success_mean": [sum(per_run) / len(per_run), min(per_run), max(per_run)],
            "per_run_success": per_run,
            "per_run_success_wilson": [[p, p - 0.05, p + 0.05] for p in per_run],
        }
    (folder / "summary.json").write_text(json.dumps(summary))
    if scripted is not None:
        record = {"policy": "scripted (privileged): pushes", "episodes": [{"success": s} for s in scripted]}
        (folder / "scripted.json").write_text(json.dumps(record))


def test_each_method_is_a_row_across_the_rungs_with_the_pusher_and_the_paper(tmp_path):
    write_rung(tmp_path / "d1", {"rgbd": ("PPO", [0.7, 0.8, 0.9]), "random": ("Random policy", [0.1])}, [1.0] * 4)
    write_rung(tmp_path / "d2", {"rgbd": ("PPO (End term)", [0.3])}, [1.0, 1.0, 1.0, 0.0])
    text = difficulty_report([tmp_path / "d1", tmp_path / "d2"], tmp_path / "out")
    rows = {line.split(" | ")[0].strip("| "): line for line in text.splitlines() if line.startswith("| ")}
    # one line per method name, its rung labels joined; three runs: the summary's interval; one run: its Wilson
    assert "80.0 [70.0, 90.0] (3) | 30.0 [25.0, 35.0] (1) |" in rows["PPO / PPO (End term)"]
    assert rows["Random policy"].endswith("| 10.0 [5.0, 15.0] (1) | — |")
    assert "| 75.0 [" in rows["privileged pusher (episodes' Wilson interval)"]  # 3 of 4 at D2
    assert f"rgbd {PAPER_OBJPLACE_10M['rgbd']:.1f}" in rows["the paper, 10M steps in AI2-THOR (its ObjPlace)"]
    saved = json.loads((tmp_path / "out" / "difficulty.json").read_text())
    assert list(saved) == ["D1", "D2"] and saved["D2"]["scripted"]["success"][0] == pytest.approx(0.75)
    assert (tmp_path / "out" / "difficulty.png").stat().st_size > 10_000


def test_a_rung_without_its_summary_says_how_to_make_it(tmp_path):
    (tmp_path / "d1").mkdir()
    with pytest.raises(Exception, match="python -m report dir="):
        difficulty_report([tmp_path / "d1"], tmp_path / "out")

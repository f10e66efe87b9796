"""report.planners: each planner model's benchmark error beside its planner's SR, from the records."""

import json

import pytest

from report.planners import planners_report, summarise_planners


def benchmark_record(model: float, ego: float) -> dict:
    columns = lambda m, e: {"model": m, "egomotion": e}  # noqa: E731
    return {
        "splits": {
            "test": {
                "one_step": {"all": columns(model, ego), "push": columns(model / 2, ego * 2)},
                "pose": {"all": {"model": {"cm": 100 * model}, "egomotion": {"cm": 100 * ego}}},
                "rollout": {"k": {k: columns(model * int(k), ego * int(k)) for k in ("1", "3", "5")}},
            }
        }
    }


def test_a_planner_row_holds_its_engines_errors_and_its_sr_per_rung(tmp_path):
    bench = tmp_path / "bench"
    bench.mkdir()
    (bench / "nie.json").write_text(json.dumps(benchmark_record(0.1, 0.05)))
    for suite, wins in (("d1", [1, 1, 1, 0]), ("d2", [1, 0, 0, 0])):
        (tmp_path / suite / "planner-nie").mkdir(parents=True)
        record = {"episodes": [{"success": w} for w in wins]}
        (tmp_path / suite / "planner-nie" / "seed0.json").write_text(json.dumps(record))
    (tmp_path / "d1" / "planner-ego").mkdir()
    (tmp_path / "d1" / "planner-ego" / "seed0.json").write_text(json.dumps({"episodes": [{"success": 0}] * 2}))
    folders = [tmp_path / "d1", tmp_path / "d2"]
    summary = summarise_planners(folders, bench)
    assert list(summary) == ["planner-ego", "planner-nie"]  # no pybullet or ego-exact records: no rows
    nie = summary["planner-nie"]
    assert nie["errors"]["one_step_push"] == pytest.approx(0.05) and nie["errors"]["open_loop_k5"] == pytest.approx(0.5)
    assert nie["rungs"]["d1"]["success"][0] == 0.75 and nie["rungs"]["d2"]["episodes"] == 4
    ego = summary["planner-ego"]  # the ego-motion baseline's column of the same record
    assert ego["errors"]["one_step_all"] == pytest.approx(0.05) and ego["rungs"]["d2"] is None


def test_no_planner_records_say_so(tmp_path):
    (tmp_path / "d1").mkdir()
    with pytest.raises(Exception, match="no planner records"):
        planners_report([tmp_path / "d1"], tmp_path / "out")

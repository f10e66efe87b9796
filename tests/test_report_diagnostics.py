"""The diagnostics table of a suite: each method's mean over runs of each run's mean over updates."""

import pytest

from report.diagnostics import markdown_diagnostics, run_diagnostics, summarise_diagnostics


def curve(*rows):
    return [{"update": i + 1, **row} for i, row in enumerate(rows)]


def test_a_run_averages_only_the_updates_that_logged_a_column():
    got = run_diagnostics(
        curve(
            {"ppo_grad_encoder": 0.2, "nie_grad_encoder": None, "clip_factor": 1.0},
            {"ppo_grad_encoder": None, "nie_grad_encoder": 0.1, "clip_factor": 0.5},
            {"ppo_grad_encoder": 0.4, "nie_grad_encoder": 0.3, "clip_factor": 0.25},
        )
    )
    assert got["ppo_grad_encoder"] == pytest.approx(0.3) and got["nie_grad_encoder"] == pytest.approx(0.2)
    assert got["clip_factor"] == pytest.approx(0.5833333) and got["clipped"] == pytest.approx(200 / 3)
    assert got["object_share"] is None  # never logged (a model without keypoints)


def test_a_method_is_the_mean_of_its_runs_and_methods_without_diagnostics_are_left_out():
    records = {
        "rgbd": [{"curve": curve({"clip_factor": 1.0})}, {"curve": curve({"clip_factor": 0.5})}],
        "old": [{"curve": curve({"success": 0.5})}],  # a record from before the diagnostics
    }
    summary = summarise_diagnostics(records)
    assert list(summary) == ["rgbd"]
    assert summary["rgbd"]["clip_factor"] == pytest.approx(0.75) and summary["rgbd"]["clipped"] == pytest.approx(50)
    assert summary["rgbd"]["runs"] == 2
    table = markdown_diagnostics(summary, {"rgbd": "PPO"})
    row = next(line for line in table.splitlines() if line.startswith("| PPO"))
    assert row == "| PPO | 2 | – | – | – | – | – | 0.75 | 50 | – | – | – |"

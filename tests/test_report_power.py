"""report.power: seeds needed for 80 % power, collapse rates with exact intervals, Wilson intervals per
run, and the exploratory / confirmatory label, in the functions and in the tables python -m report writes."""

import json

import pytest
from test_rl_suite import fake_record

from report.power import (
    clopper_pearson,
    collapse_rate,
    evidence,
    seeds_needed,
    seeds_needed_mean,
    seeds_text,
    wilson,
)


def test_wilson_and_clopper_pearson_give_the_textbook_intervals():
    assert wilson(5, 10) == pytest.approx((0.5, 0.2366, 0.7634), abs=1e-4)
    assert wilson(0, 250)[1:] == pytest.approx((0.0, 0.0152), abs=1e-4)  # never 0 wide, never below 0
    assert clopper_pearson(1, 5) == pytest.approx((0.2, 0.00505, 0.7164), abs=1e-4)
    assert clopper_pearson(0, 5) == pytest.approx((0.0, 0.0, 0.5218), abs=1e-4)
    assert clopper_pearson(5, 5)[2] == 1.0


def test_seeds_needed_scale_the_observed_interval_to_80_percent_power():
    # P = 0.7 whose interval just touches 0.5 at 5 runs a side: z = 1.96, so (1.96 + 0.84)^2 / 1.96^2
    # times as many runs: 10.2, i.e. 11
    assert seeds_needed(0.7, 0.5, 0.9, 5, 5) == 11
    assert seeds_needed(0.3, 0.1, 0.5, 5, 5) == 11  # worse, as far from 0.5
    # the same interval from 3 and 7 runs (1/3 + 1/7 > 2/5) holds less spread a run: 10.2 x 0.4 / 0.476
    assert seeds_needed(0.7, 0.5, 0.9, 3, 7) == 9
    assert seeds_needed(0.5, 0.3, 0.7, 5, 5) is None  # no effect: no number of seeds resolves it
    assert seeds_needed(1.0, 1.0, 1.0, 5, 5) == 3  # no spread at all: the fewest runs a verdict takes
    assert seeds_text(1200) == "> 999" and seeds_text(None) == "–" and seeds_text(12) == "12"


def test_seeds_needed_for_a_mean_gap_are_the_issues_power_check():
    """At the spread of the stable methods (a run's SR sd about 7 points), a 10-point gap takes about
    8 seeds a side and a 6.4-point one about 18 (the numbers the power check quoted)."""
    spread = [-7.0, 7.0]  # sd 9.9: scaled below to sd 7
    sd7 = [v / 2**0.5 for v in spread]
    ppo = [0.70 + d / 100 for d in sd7]
    assert seeds_needed_mean([p + 0.10 for p in ppo], ppo) == 8
    assert seeds_needed_mean([p + 0.064 for p in ppo], ppo) == 19
    assert seeds_needed_mean(ppo, ppo) is None and seeds_needed_mean([0.5], [0.4]) is None


def test_a_collapse_is_a_run_below_half_its_methods_median():
    ladder_ppo = [0.796, 0.316, 0.82, 0.816, 0.832]  # the ObsNav ladder's PPO at 300k
    c = collapse_rate(ladder_ppo)
    assert (c["collapsed"], c["runs"], c["below"]) == (1, 5, pytest.approx(0.408))
    assert c["rate"] == pytest.approx((0.2, 0.00505, 0.7164), abs=1e-4)
    assert collapse_rate([0.0, 0.0, 0.0])["collapsed"] == 0  # the random policy: median 0, nothing below


def test_ten_runs_a_side_are_confirmatory_fewer_exploratory():
    assert evidence(10, 10) == "confirmatory" and evidence(10, 9) == evidence(3, 3) == "exploratory"


def test_the_tables_say_seeds_needed_collapses_wilson_intervals_and_the_evidence(tmp_path, monkeypatch):
    import report.results
    from report.tables import suite_report

    monkeypatch.setattr(report.results, "BOOTSTRAP_REPS", 300)
    folder = tmp_path / "res" / "made_up"
    # PPO: 10 runs, one collapsed; the joint NIE: 10 runs, a little better
    runs = {"rgbd": [0.75] * 9 + [0.0], "nie-scratch": [1.0] * 6 + [0.75] * 4}
    for method, values in runs.items():
        (folder / method).mkdir(parents=True)
        for seed, v in enumerate(values):
            successes = {"a": [1.0, 1.0] if v >= 0.75 else [0.0, 0.0], "b": [1.0, 0.0] if v < 1 else [1.0, 1.0]}
            successes = {"a": [0.0, 0.0], "b": [0.0, 0.0]} if v == 0 else successes
            record = fake_record(method, seed, successes) | {"seed": seed}
            (folder / method / f"seed{seed}.json").write_text(json.dumps(record))
    text = suite_report(folder)
    summary = json.loads((folder / "summary.json").read_text())
    ppo = summary["methods"]["rgbd"]
    assert ppo["collapse"]["collapsed"] == 1 and ppo["per_run_seed"] == list(range(10))
    assert ppo["per_run_episodes"] == [4] * 10 and ppo["per_run_success_wilson"][9][0] == 0.0
    [comparison] = summary["comparisons"]
    assert comparison["evidence"] == "confirmatory" and comparison["success_seeds_needed"] >= 3
    assert "| collapsed |" in text and "| PPO | 10 × 4 | " in text and "1/10: 10 % [0.3, 44.5]" in text
    assert "| PPO | 9 | 4 | 0.0 [0.0, 49.0] | yes |" in text  # the per-run table, Wilson over 4 episodes
    assert "| SR: seeds a side (P; mean) |" in text and "| confirmatory |" in text

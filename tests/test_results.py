"""The committed result tables are what python -m report makes of the committed records, in results/ and in README.md.

The fast test checks that summary.json summarises exactly the committed records (their digest) and
that every table is what the summary renders to; the slow one (``make test-slow``) recomputes the
bootstrap from the records, minutes per suite on 2 cores.
"""

import json
from pathlib import Path

import pytest

from report.tables import readme_block, records_digest, suite_tables, suite_text

ROOT = Path(__file__).resolve().parent.parent
SUITES = sorted({p.parent.parent for p in (ROOT / "results").glob("*/*/seed*.json")})


@pytest.mark.parametrize("folder", SUITES, ids=[f.name for f in SUITES])
def test_committed_tables_render_the_summary_of_exactly_the_committed_records(folder):
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["records_sha256"] == records_digest(folder), (
        f"results/{folder.name}'s records changed since summary.json: python -m report dir=results/{folder.name}"
    )
    text = suite_text(folder.name, summary)
    assert (folder / "README.md").read_text() == text, f"rerun: python -m report dir=results/{folder.name}"
    assert readme_block((ROOT / "docs" / "results.md").read_text(), folder.name) == text, (
        f"docs/results.md's tables of {folder.name} are stale: python -m report dir=results/{folder.name}"
    )


@pytest.mark.slow
@pytest.mark.parametrize("folder", SUITES, ids=[f.name for f in SUITES])
def test_committed_summary_is_what_the_records_give(folder):
    text, summary = suite_tables(folder)
    assert json.loads((folder / "summary.json").read_text()) == summary
    assert (folder / "README.md").read_text() == text


def test_a_changed_record_changes_the_digest(tmp_path):
    folder = tmp_path / "suite"
    (folder / "m").mkdir(parents=True)
    (folder / "m" / "seed0.json").write_text('{"a": 1}')
    before = records_digest(folder)
    (folder / "m" / "seed0.json").write_text('{"a": 2}')
    assert records_digest(folder) != before
    (folder / "m" / "seed0.json").rename(folder / "m" / "seed1.json")  # the same bytes as another seed
    assert records_digest(folder) not in (before, records_digest(tmp_path))


def test_there_are_records():
    assert SUITES, "no results/<suite>/<method>/seed<k>.json committed"


def ladder(name: str) -> tuple[dict, list[str]]:
    summary = json.loads((ROOT / "results" / name / "summary.json").read_text())
    return summary, sorted(summary["rungs"], key=int)


def pct(x: float) -> str:
    return f"{100 * x:.1f}"


def test_the_readmes_ladder_figures_are_the_summaries():
    """The README's prose quotes the ladders' generated tables; a new record that moves them fails here."""
    readme = " ".join((ROOT / "README.md").read_text().split())  # line wraps aside
    summary, rungs = ladder("objplace_ladder")
    final = {}
    for method in ("rgbd", "nie-pretrained"):
        means = [summary["rungs"][r]["methods"][method]["success_mean"] for r in rungs]
        final[method] = pct(means[-1][0])
        quoted = ", ".join(pct(m[0]) for m in means[:-1]) + f", **{pct(means[-1][0])} % [{pct(means[-1][1])}, "
        assert quoted + f"{pct(means[-1][2])}]**" in readme, method
    for r in rungs:  # P(a frozen-NIE run beats a PPO run), rung by rung
        [vs_ppo] = [c for c in summary["rungs"][r]["comparisons"] if c["versus"] == "rgbd"]
        p, low, high = vs_ppo["success_p_improvement"]
        assert f"{p:.2f} [{low:.2f}, {high:.2f}] at {int(r) // 1000}k" in readme, r
    assert f"{final['rgbd']} % and {final['nie-pretrained']} % test SR at 300k" in readme  # the status
    obsnav, _ = ladder("obsnav_ladder")
    ppo = obsnav["rungs"]["300000"]["methods"]["rgbd"]
    assert (
        f"{pct(ppo['success_mean'][0])} % test SR at 300k env steps over {len(ppo['per_run_success'])} seeds" in readme
    )
    cost = obsnav["rungs"]["300000"]["methods"]["rgbd-failed-end"]  # the failed-End pilot against PPO
    mean, low, high = (pct(x) for x in cost["success_mean"])
    assert f"{mean} % [{low}, {high}] test SR at 300k against PPO's {pct(ppo['success_mean'][0])} %" in readme
    p, low, high = cost["success_p_improvement"]
    assert f"run) {p:.2f} [{low:.2f}, {high:.2f}] at 300k" in readme


def test_the_readmes_obsnav_verdicts_carry_their_label_and_seeds_needed():
    """Each ObsNav verdict the README quotes says exploratory or confirmatory and the seeds a side a
    95 % verdict would take at 80 % power, as the summaries (report.power) give them."""
    readme = " ".join((ROOT / "README.md").read_text().split())
    summary, _ = ladder("obsnav_ladder")

    def versus_ppo(rung: str, method: str) -> dict:
        [row] = [c for c in summary["rungs"][rung]["comparisons"] if c["method"] == method and c["versus"] == "rgbd"]
        return row

    def interval(values) -> str:
        p, low, high = values
        return f"{p:.2f} [{low:.2f}, {high:.2f}]"

    floor = [
        c["success_seeds_needed"]
        for r in summary["rungs"].values()
        for c in r["comparisons"]
        if c["versus"] == "random" and c["method"] in ("rgbd", "nie-scratch", "nie-pretrained")
    ]
    assert set(floor) == {3} and "at every rung (exploratory; 3 seeds a side suffice at that gap)" in readme
    joint, frozen = versus_ppo("300000", "nie-scratch"), versus_ppo("300000", "nie-pretrained")
    for row in (joint, frozen):
        assert row["evidence"] == "exploratory"
    assert (
        f"is {interval(joint['success_p_improvement'])} on SR and {interval(joint['spl_p_improvement'])} on SPL "
        f"({joint['evidence']}; {joint['success_seeds_needed']} and {joint['spl_seeds_needed']} seeds a side)"
    ) in readme
    assert (
        f"P {interval(frozen['success_p_improvement'])} and {interval(frozen['spl_p_improvement'])} "
        f"({frozen['evidence']}; {frozen['success_seeds_needed']} and {frozen['spl_seeds_needed']} seeds a side)"
    ) in readme
    means = f"{joint['success_seeds_needed_mean']} and {frozen['success_seeds_needed_mean']} seeds a side."
    assert f"the joint and the frozen NIE would take {means}" in readme
    late = versus_ppo("150000", "nie-scratch")
    assert (
        f"({interval(late['success_p_improvement'])} on SR, {interval(late['spl_p_improvement'])} on SPL; "
        f"exploratory, {late['success_seeds_needed']} and {late['spl_seeds_needed']} seeds a side)"
    ) in readme
    best = versus_ppo("150000", "nie-pretrained")
    assert f"({interval(best['success_p_improvement'])}; exploratory, {best['success_seeds_needed']} seeds a side)" in (
        readme
    )
    cost = summary["rungs"]["300000"]["methods"]["rgbd-failed-end"]
    assert (
        f"{interval(cost['success_p_improvement'])} at 300k ({cost['evidence']}, 3 vs 5 runs; "
        f"{cost['success_p_seeds_needed']} seeds a side)"
    ) in readme
    ppo = summary["rungs"]["300000"]["methods"]["rgbd"]["collapse"]
    rate, low, high = ppo["rate"]
    assert f"is {ppo['collapsed']} of {ppo['runs']}: {100 * rate:.0f} % [{100 * low:.1f}, {100 * high:.1f}]" in readme
    diagnosis = json.loads((ROOT / "results" / "obsnav_diagnosis" / "summary.json").read_text())
    needed = sorted(c["success_seeds_needed"] for c in diagnosis["comparisons"] if c["versus"] == "rgbd")
    assert {c["evidence"] for c in diagnosis["comparisons"]} == {"exploratory"}
    assert f"exploratory, 3 runs a side; at the observed P and spread, {needed[0]} to {needed[-1]} seeds" in readme
    small = json.loads((ROOT / "results" / "obsnav_small" / "summary.json").read_text())
    rows = {c["method"]: c for c in small["comparisons"] if c["versus"] == "rgbd"}
    worse, tied = rows["nie-scratch"], rows["nie-pretrained"]
    assert f"(P {interval(worse['success_p_improvement'])}; exploratory, 5 runs a side; 3 would do" in readme
    assert worse["success_seeds_needed"] == 3
    assert f"(P {interval(tied['success_p_improvement'])}; exploratory; {tied['success_seeds_needed']} seeds" in readme


def test_the_difficulty_and_planner_tables_are_what_the_committed_records_give(tmp_path):
    """results/objplace_difficulty and results/planners are regenerated from the suites' committed
    summaries and records (python -m report difficulty=[...] / planners=[...]), and the README quotes them."""
    from report.difficulty import difficulty_report
    from report.planners import planners_report

    rungs = [ROOT / "results" / s for s in ("objplace_ladder", "objplace_d2", "objplace_d3")]
    committed = (ROOT / "results" / "objplace_difficulty" / "README.md").read_text()
    made = difficulty_report(rungs, tmp_path / "difficulty").replace(str(ROOT) + "/", "")
    assert made == committed, "rerun: python -m report difficulty=[results/objplace_ladder,...]"
    committed = (ROOT / "results" / "planners" / "README.md").read_text()
    benchmark = ROOT / "results" / "dynamics_bedrooms_64"
    planned = [*rungs, ROOT / "results" / "obsnav_ladder"]  # (ObsNav's planners beside ObjPlace's rungs)
    made = planners_report(planned, tmp_path / "planners", benchmark).replace(str(ROOT) + "/", "")
    assert made == committed, "rerun: python -m report planners=[results/objplace_ladder,...]"
    readme = (ROOT / "README.md").read_text()
    table = committed.split("\n\n")[2]  # the planner table itself
    assert table in readme, "README.md's planner table is not results/planners/README.md's"


def test_the_regenerated_d2_test_file_gives_the_pusher_every_episode_alike():
    """D2's records were made on a test file whose bytes its prepare command no longer gives (README,
    Reproducibility); the deterministic pusher, rerun on the regenerated file, plays all 250 alike."""
    original = json.loads((ROOT / "results/objplace_d2/scripted.json").read_text())
    rerun = json.loads((ROOT / "results/reruns/objplace_d2-pusher-regenerated-test.json").read_text())
    assert original["episodes_sha256"] != rerun["episodes_sha256"]
    assert len(rerun["episodes"]) == 250 and rerun["episodes"] == original["episodes"]

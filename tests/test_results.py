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

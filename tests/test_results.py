"""The committed result tables are what rl.report makes of the committed records, in results/ and in README.md."""

import json
from pathlib import Path

import pytest

from rl.report import readme_block, suite_tables

ROOT = Path(__file__).resolve().parent.parent
SUITES = sorted({p.parent.parent for p in (ROOT / "results").glob("*/*/seed*.json")})


@pytest.mark.parametrize("folder", SUITES, ids=[f.name for f in SUITES])
def test_committed_tables_are_what_the_records_give(folder):
    text, summaries = suite_tables(folder)
    assert (folder / "README.md").read_text() == text, f"rerun: python -m rl.report results/{folder.name}"
    assert json.loads((folder / "summary.json").read_text()) == json.loads(json.dumps(summaries))
    assert readme_block((ROOT / "README.md").read_text(), folder.name) == text, (
        f"README.md's tables of {folder.name} are stale: python -m rl.report results/{folder.name}"
    )


def test_there_are_records():
    assert SUITES, "no results/<suite>/<method>/seed<k>.json committed"

"""One grammar: every command reads key=value; the old forms are refused with the command as written now."""

from dataclasses import dataclass, field
from pathlib import Path

import pytest
from conftest import run_module

from cli import UsageError
from cli.args import key_value_only, settings

ROOT = Path(__file__).resolve().parents[1]


@dataclass
class Example:
    dataset: str = "???"
    count: int = 8
    runs: list[str] = field(default_factory=lambda: ["runs/rl"])
    out: str | None = None
    force: bool = False


@pytest.mark.parametrize(
    "argv, new",
    [
        (["datasets/kitchens"], "dataset=datasets/kitchens"),
        (["datasets/kitchens", "--out", "x.png"], "dataset=datasets/kitchens out=x.png"),
        (["dataset=d", "--count=3", "--force"], "dataset=d count=3 force=true"),
        (["dataset=d", "--force", "--out", "x"], "dataset=d force=true out=x"),
    ],
)
def test_an_old_form_is_refused_with_the_new_command(argv, new):
    with pytest.raises(UsageError) as err:
        key_value_only(argv, "data.inspect", positional="dataset")
    assert (
        str(err.value) == f"python -m data.inspect takes key=value settings only; write: python -m data.inspect {new}"
    )


def test_key_value_settings_fill_the_dataclass_with_their_types():
    got = settings(Example, ["dataset=d", "count=3", "runs=[a,b]", "out=null", "force=true"], "x")
    assert got == Example(dataset="d", count=3, runs=["a", "b"], out=None, force=True)
    assert settings(Example, ["dataset=d"], "x") == Example(dataset="d")


@pytest.mark.parametrize(
    "argv, message",
    [
        (["dataset=d", "cout=3"], "unknown setting cout; valid settings here: dataset, count, runs, out, force"),
        (["dataset=d", "count=many"], "count: Value 'many' of type 'str' could not be converted to Integer"),
        (["count=3"], "python -m x needs dataset=...; settings: dataset, count, runs, out, force"),
        (["stray"], "'stray': python -m x takes key=value settings only (docs/settings.md)"),
    ],
)
def test_bad_settings_are_one_line_naming_what_is_valid(argv, message):
    with pytest.raises(UsageError) as err:
        settings(Example, argv, "x")
    assert str(err.value) == message


@pytest.mark.parametrize(
    "module, old, new",
    [
        ("data.validate", ["datasets/none"], "dataset=datasets/none"),
        ("report", ["results/obsnav_small", "--out", "runs/r"], "dir=results/obsnav_small out=runs/r"),
        ("train_seg.evaluate", ["datasets/none", "--split", "val"], "data=datasets/none split=val"),
    ],
)
def test_commands_refuse_the_old_grammar_in_one_line(module, old, new):
    done = run_module(module, *old, timeout=120)
    assert done.returncode == 2
    assert done.stderr == f"error: python -m {module} takes key=value settings only; write: python -m {module} {new}\n"


def test_help_prints_the_usage_line_of_the_command():
    done = run_module("data.validate", "--help", timeout=120)
    assert done.returncode == 0
    assert done.stdout.splitlines() == [
        "``python -m data.validate dataset=DIR``: check a dataset against its manifest.",
        "settings: key=value, each listed in docs/settings.md",
    ]


def test_the_report_s_old_command_says_where_it_went():
    done = run_module("rl.report", "dir=results/obsnav_ladder", timeout=120)
    assert done.returncode == 2
    assert "python -m report" in done.stderr and len(done.stderr.splitlines()) == 1


def test_the_report_prints_its_usage_line():
    done = run_module("report", "--help", timeout=120)
    assert done.returncode == 0
    assert done.stdout.splitlines()[0].startswith("``python -m report dir=results/<suite>``")

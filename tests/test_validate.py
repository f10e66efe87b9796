"""data.validate and data.readers on damaged datasets: each fault is found, by file, in one line."""

import json
import shutil

import pytest

from collect.config import collect_config
from collect.run import collect
from data.errors import DatasetError
from data.readers import load_manifest
from data.validate import main, validate_dataset

TINY = ["scenes='kitchen_02,bathroom_28'", "episodes_per_scene=1", "steps_per_episode=8", "episodes_per_shard=1"]
TINY += ["resolution=32", "format=parquet", "progress=false"]


def tiny_config(out):
    return collect_config([*TINY, f"out={out}"])


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return collect(tiny_config(tmp_path_factory.mktemp("validate") / "ds"))


@pytest.fixture
def copy(dataset, tmp_path):
    root = tmp_path / "ds"
    shutil.copytree(dataset, root)
    return root


def run_validate(root, capsys) -> tuple[int, list[str]]:
    code = main([f"dataset={root}"])
    return code, [line for line in capsys.readouterr().out.splitlines() if line.startswith("problem: ")]


def edit_json(path, **changes):
    obj = json.loads(path.read_text())
    obj.update(changes)
    path.write_text(json.dumps(obj))


def truncate(path):
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def test_a_finished_dataset_passes_and_a_collector_lock_is_not_a_problem(copy, capsys):
    (copy / "shards" / ".shard-00001.lock").touch()  # left by a killed collector
    assert run_validate(copy, capsys) == (0, [])


SIDECAR_FAULTS = {
    "deleted": (lambda p: p.unlink(), "missing (the completion record of shard 1)"),
    "truncated": (truncate, "truncated or corrupt"),
    "not utf-8": (lambda p: p.write_bytes(b"\xff\xfe" + p.read_bytes()), "truncated or corrupt"),
    "other fingerprint": (lambda p: edit_json(p, fingerprint="0123456789abcdef"), "fingerprint '0123456789abcdef'"),
    "other rows": (lambda p: edit_json(p, rows=7), "rows differ from the manifest's entry"),
    "other files": (lambda p: edit_json(p, files={}), "files differ from the manifest's entry"),
}


@pytest.mark.parametrize("fault", SIDECAR_FAULTS)
def test_a_damaged_or_disagreeing_shard_record_is_a_problem(copy, capsys, fault):
    damage, expected = SIDECAR_FAULTS[fault]
    sidecar = copy / "shards" / "shard-00001.json"
    damage(sidecar)
    code, problems = run_validate(copy, capsys)
    assert code == 1 and len(problems) == 1, problems
    assert problems[0].startswith(f"problem: {sidecar}: ") and expected in problems[0]
    assert "rerun the collect command" in problems[0]


def test_an_unlisted_shard_record_is_a_problem(copy, capsys):
    shutil.copy(copy / "shards" / "shard-00001.json", copy / "shards" / "shard-00002.json")
    assert run_validate(copy, capsys) == (
        1,
        [f"problem: {copy / 'shards' / 'shard-00002.json'}: not listed in the manifest"],
    )


@pytest.mark.parametrize(
    "name, damage, expected",
    [
        ("README.md", lambda p: p.unlink(), "missing (the dataset card)"),
        ("stats.json", lambda p: p.unlink(), "missing (the dataset's statistics)"),
        ("stats.json", truncate, "truncated or corrupt"),
    ],
)
def test_a_missing_card_or_a_missing_or_truncated_stats_file_is_a_problem(copy, capsys, name, damage, expected):
    damage(copy / name)
    code, problems = run_validate(copy, capsys)
    assert code == 1 and len(problems) == 1, problems
    assert problems[0].startswith(f"problem: {copy / name}: ") and expected in problems[0]


@pytest.mark.parametrize("damage", [truncate, lambda p: p.write_bytes(b"\x00\xff" * 40), lambda p: p.write_text("[]")])
def test_a_truncated_or_corrupt_manifest_is_named_and_the_collector_rewrites_it(copy, capsys, damage):
    manifest = copy / "manifest.json"
    damage(manifest)
    with pytest.raises(DatasetError) as err:
        load_manifest(copy)
    message = str(err.value)
    assert "\n" not in message and message.startswith(f"{manifest}: ")
    assert (
        "truncated or corrupt" in message or "corrupt (no list of shards)" in message
    ) and "rerun the collect" in message
    assert run_validate(copy, capsys) == (1, [f"problem: {message}"])
    collect(tiny_config(copy))  # what the message says to do: every shard is finished, so it rewrites the manifest
    capsys.readouterr()
    assert validate_dataset(copy)[0] == []


def test_a_file_instead_of_a_dataset_directory(copy, capsys):
    file = copy / "parquet" / "shard-00000.parquet"
    code, problems = run_validate(file, capsys)
    assert code == 1
    assert problems == [f"problem: {file}: not a directory; pass a dataset directory, one made by `python -m collect`"]

"""collect.rerender: the stored states rendered again, byte for byte at the source's settings."""

import json

import numpy as np
import pytest

from collect.config import collect_config
from collect.rerender import STATE_FIELDS, main, rerender_config
from collect.run import collect
from data.readers import iter_dataset
from data.validate import validate_dataset


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    out = tmp_path_factory.mktemp("rerender") / "src"
    cfg = collect_config(
        ["scenes='bedroom_02,kitchen_27'", "episodes_per_scene=2", "steps_per_episode=12", "episodes_per_shard=2"]
        + ["resolution=40", "format=both", "progress=false", f"out={out}"]
    )
    return collect(cfg)


def rows(root, fmt="parquet"):
    return list(iter_dataset(root, fmt))


def test_at_the_sources_settings_every_row_comes_back_byte_for_byte(source, tmp_path):
    out = tmp_path / "same"
    assert main([f"src={source}", f"out={out}", "progress=false"]) == 0
    assert validate_dataset(out)[0] == []
    before, after = rows(source), rows(out)
    assert len(after) == len(before) == 48
    for a, b in zip(before, after):
        assert a.keys() == b.keys()
        for key in a:
            assert np.array_equal(np.asarray(a[key]), np.asarray(b[key])), key
    assert [r["rgb"].tobytes() for r in rows(out, "mcap")] == [r["rgb"].tobytes() for r in before]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["config"]["rerender_from"] == str(source) and manifest["rows"] == 48
    assert f"re-rendered from `{source}`" in (out / "README.md").read_text()
    assert "re-rendered" not in (source / "README.md").read_text()


def test_another_resolution_keeps_the_rows_and_renders_the_same_states(source, tmp_path):
    out = tmp_path / "big"
    assert main([f"src={source}", f"out={out}", "resolution=56", "format=parquet", "progress=false"]) == 0
    assert validate_dataset(out)[0] == []
    for a, b in zip(rows(source), rows(out)):
        assert b["rgb"].shape == (56, 56, 3) and b["depth"].shape == (56, 56) and b["segmentation"].shape == (56, 56)
        for key in a.keys() - set(STATE_FIELDS):  # actions, poses, outcomes: the source's
            assert np.array_equal(np.asarray(a[key]), np.asarray(b[key])), key
        assert b["intrinsics"][0] == pytest.approx(a["intrinsics"][0] * 56 / 40)  # focal length in pixels
        seen = set(np.unique(b["segmentation"])) - {0}
        assert seen <= set(b["object_id"].tolist())  # the same objects, seen larger
        # the same scene seen at 40 and 56 px: the floor's share of the depth image agrees
        assert np.median(b["depth"]) == pytest.approx(np.median(a["depth"]), rel=0.1)


@pytest.mark.parametrize(
    "override, message",
    [
        ("scenes=kitchens", "re-rendering may set resolution"),
        ("episode.spawn_radius_m=3.0", "re-rendering may set resolution"),
        ("resolution", "re-rendering may set resolution"),
    ],
)
def test_settings_that_would_change_the_states_are_refused(source, override, message):
    with pytest.raises(ValueError, match=message):
        rerender_config(source, [override])


def test_the_source_must_be_a_finished_dataset_and_not_the_output(source, tmp_path):
    with pytest.raises(ValueError, match="is the source itself"):
        rerender_config(source, [f"out={source}"])
    with pytest.raises((FileNotFoundError, ValueError), match="manifest"):
        rerender_config(tmp_path, [])


def test_the_old_positional_form_is_refused_with_the_new_command(source, tmp_path):
    with pytest.raises(ValueError) as err:
        main([str(source), f"out={tmp_path / 'x'}"])
    assert str(err.value) == (
        f"python -m collect.rerender takes key=value settings only; "
        f"write: python -m collect.rerender src={source} out={tmp_path / 'x'}"
    )
    assert not (tmp_path / "x").exists()

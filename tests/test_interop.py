"""Other tools read our shards right without project code: Hugging Face ``datasets``
(typed features from the stored metadata) and plain pyarrow (shapes from the types)."""

import json

import datasets  # a dev dependency (make test installs it)
import numpy as np
import pytest

from collect.config import collect_config
from collect.run import collect
from data.readers import iter_dataset
from data.schema import FIELDS
from sim.actions import Action
from sim.catalog import CATEGORIES


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("interop")
    cfg = collect_config(
        [
            "scenes='kitchen_04,bedroom_27'",
            "episodes_per_scene=1",
            "steps_per_episode=24",
            "resolution=32",
            "format=parquet",
            "progress=false",
            f"out={root / 'ds'}",
        ]
    )
    return collect(cfg)


@pytest.fixture(scope="module")
def hf(dataset, tmp_path_factory):
    cache = tmp_path_factory.mktemp("hf-cache")
    return datasets.load_dataset("parquet", data_dir=str(dataset / "parquet"), split="train", cache_dir=str(cache))


def test_features_come_from_the_stored_metadata(hf):
    f = hf.features
    assert f["action"].names == [a.name for a in Action]
    assert f["object_category"].feature.names == list(CATEGORIES)
    assert f["rgb"] == datasets.List(datasets.List(datasets.List(datasets.Value("uint8"), 3), 32), 32)
    assert f["depth"] == datasets.List(datasets.List(datasets.Value("float32"), 32), 32)
    assert f["pose_before"] == datasets.List(datasets.List(datasets.Value("float64"), 7))
    assert f["anomalies"] == datasets.List(datasets.Value("string"))
    assert list(f) == [field.name for field in FIELDS]


def test_numpy_rows_equal_our_reader_bit_for_bit(dataset, hf):
    """``dtype=None`` keeps the stored dtypes; HF's numpy default widens ints to int64 and floats to float32."""
    ours = list(iter_dataset(dataset, "parquet"))
    theirs = hf.with_format("numpy", dtype=None)
    assert len(theirs) == len(ours) == 48
    for i, record in enumerate(ours):
        row = theirs[i]
        for field in FIELDS:
            a, b = record[field.name], row[field.name]
            if field.kind in ("image", "vector", "objects"):
                assert b.dtype == a.dtype and b.shape == a.shape, field.name
                assert a.tobytes() == b.tobytes(), field.name  # bit for bit, NaN-safe
            elif field.kind == "list":
                assert list(b) == a, field.name
            else:
                assert (b.item() if isinstance(b, np.generic | np.ndarray) else b) == a, field.name


def test_default_numpy_format_gives_the_right_image_values(dataset, hf):
    record = next(iter_dataset(dataset, "parquet"))
    row = hf.with_format("numpy")[0]
    assert row["rgb"].shape == (32, 32, 3) and row["segmentation"].shape == (32, 32)
    np.testing.assert_array_equal(row["rgb"], record["rgb"])  # int64 values, uint8 content
    np.testing.assert_array_equal(row["segmentation"], record["segmentation"])
    np.testing.assert_array_equal(row["depth"], record["depth"])  # float32 stays float32
    assert hf.features["action"].int2str(int(row["action"])) == Action(record["action"]).name


def test_field_metadata_documents_every_column(dataset):
    import pyarrow.parquet as pq

    schema = pq.read_schema(next((dataset / "parquet").glob("*.parquet")))
    for field in FIELDS:
        meta = schema.field(field.name).metadata
        assert meta[b"pushnav.doc"].decode() == field.doc
        if field.names:
            assert json.loads(meta[b"pushnav.names"]) == list(field.names)


def test_polars_reads_images_with_their_shape_and_duckdb_their_values(dataset):
    import duckdb
    import polars as pl

    files = sorted(str(p) for p in (dataset / "parquet").glob("*.parquet"))
    ours = list(iter_dataset(dataset, "parquet"))
    frame = pl.read_parquet(files)
    assert frame.schema["rgb"] == pl.Array(pl.UInt8, (32, 32, 3))
    rgb = frame["rgb"].to_numpy()
    assert rgb.shape == (48, 32, 32, 3) and rgb.dtype == np.uint8
    np.testing.assert_array_equal(rgb, np.stack([r["rgb"] for r in ours]))
    np.testing.assert_array_equal(frame["depth"].to_numpy(), np.stack([r["depth"] for r in ours]))
    # DuckDB reads Parquet's nested lists as lists (it ignores the Arrow schema that says fixed-size)
    rows = duckdb.sql(f"select segmentation, action from read_parquet({files!r})").fetchall()
    assert [len(rows[0][0]), len(rows[0][0][0])] == [32, 32]
    np.testing.assert_array_equal(
        np.array([r[0] for r in rows], np.uint16), np.stack([r["segmentation"] for r in ours])
    )
    assert [r[1] for r in rows] == [r["action"] for r in ours]

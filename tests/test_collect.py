import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import run_module
from torch.utils.data import BatchSampler

from collect.config import collect_config
from collect.run import ConfigMismatch, collect
from data.dataset import TransitionDataModule, TransitionDataset
from data.errors import ShardError
from data.parquet_io import ParquetShard, read_parquet_shard
from data.readers import iter_dataset
from data.validate import validate_dataset
from sim.actions import Action

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["episodes_per_scene=2", "steps_per_episode=12", "episodes_per_shard=1", "resolution=32", "progress=false"]


def small(tmp_path, name="ds", extra=()):
    return collect_config(["scenes='kitchen_02,bathroom_28'", *SMALL, f"out={tmp_path / name}", *extra])


def run_cli(*args, timeout=120, **kw):
    return run_module("collect", *args, timeout=timeout, **kw)


def shard_digests(root: Path) -> dict:
    manifest = json.loads((root / "manifest.json").read_text())
    return {(s["index"], fmt): (s["rows"], f["sha256"]) for s in manifest["shards"] for fmt, f in s["files"].items()}


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("collect")
    return collect(small(root, extra=["format=both"]))


def test_both_formats_give_back_the_same_records(dataset):
    parquet = list(iter_dataset(dataset, "parquet"))
    mcap = list(iter_dataset(dataset, "mcap"))
    assert len(parquet) == len(mcap) == 4 * 12
    for a, b in zip(parquet, mcap):
        assert a.keys() == b.keys()
        for k in a:
            if isinstance(a[k], np.ndarray):
                assert a[k].dtype == b[k].dtype
                np.testing.assert_array_equal(a[k], b[k])
            else:
                assert a[k] == b[k]
    episodes = [(r["episode_id"], r["step"]) for r in parquet]
    assert len(set(episodes)) == len(episodes)
    assert {r["split"] for r in parquet} == {"train", "test"}
    assert {r["object_variant"].max() for r in parquet if r["split"] == "test"} == {5}
    assert max(r["object_variant"].max() for r in parquet if r["split"] == "train") <= 4


def test_parquet_roundtrip_equals_the_simulator_output(tmp_path):
    from collect.episode import EpisodeConfig, run_episode
    from data.parquet_io import ParquetShardWriter
    from sim.config import WorldConfig
    from sim.world import World

    cfg = WorldConfig()
    cfg.camera.resolution = 40
    with World(cfg) as world:
        records = list(run_episode(world, "living_room_22", 0, 11, EpisodeConfig(), steps=40))
    with ParquetShardWriter(tmp_path / "shard.parquet", {}) as w:
        for r in records:
            w.write(r)
    back = read_parquet_shard(tmp_path / "shard.parquet")
    assert len(back) == len(records)
    for a, b in zip(records, back):
        assert a.keys() == b.keys()
        for k in a:
            if isinstance(a[k], np.ndarray):
                assert a[k].dtype == b[k].dtype, k
                np.testing.assert_array_equal(a[k], b[k])
            else:
                assert a[k] == b[k], k


def test_dataset_files_manifest_stats_and_card(dataset):
    manifest = json.loads((dataset / "manifest.json").read_text())
    assert manifest["rows"] == 48 and len(manifest["shards"]) == 4
    assert manifest["config"]["scenes"] == "kitchen_02,bathroom_28" and manifest["schema_version"] == 2
    assert manifest["platform"]["cpu"] and manifest["platform"]["pybullet"]  # where its bytes were made
    for shard in manifest["shards"]:
        assert shard["rows"] == 12 and set(shard["files"]) == {"parquet", "mcap"}
    stats = json.loads((dataset / "stats.json").read_text())
    assert sum(a["count"] for a in stats["actions"].values()) == 48
    assert stats["push_steps"] > 0 and 0 <= stats["share_of_pushes_that_moved_something"] <= 1
    assert stats["fields"]["depth"]["min"][0] > 0
    card = (dataset / "README.md").read_text()
    assert "48 transitions" in card and "Foxglove" in card and "pose_before" in card
    assert validate_dataset(dataset)[0] == []
    assert not list(dataset.rglob(".*.tmp"))


def test_parquet_reads_with_plain_pyarrow_and_no_project_code(dataset):
    """The column types carry image shapes and the field metadata the action names."""
    code = f"""
import json, sys, numpy as np, pyarrow as pa, pyarrow.dataset as ds
t = ds.dataset({str(dataset / "parquet")!r}, format="parquet").to_table()
kind, shape = t.schema.field("rgb").type, []
while pa.types.is_fixed_size_list(kind):
    shape.append(kind.list_size)
    kind = kind.value_type
values = t.column("rgb").combine_chunks()
while pa.types.is_fixed_size_list(values.type):
    values = values.flatten()
rgb = values.to_numpy().reshape(-1, *shape)
names = json.loads(t.schema.field("action").metadata[b"pushnav.names"])
assert not {{"sim", "data", "collect"}} & {{m.split(".")[0] for m in sys.modules}}
print(t.num_rows, rgb.shape, kind, names[t.column("action")[0].as_py()], len(t.column("pose_before")[0].as_py()[0]))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd="/", timeout=60)
    assert out.returncode == 0, out.stderr
    rows, *rest = out.stdout.split()
    first = next(iter_dataset(dataset, "parquet"))
    assert rows == "48" and "(48, 32, 32, 3)" in out.stdout and "uint8" in out.stdout
    assert rest[-2] == Action(first["action"]).name and rest[-1] == "7"


def test_same_config_and_seed_give_the_same_rows_with_any_worker_count(tmp_path, dataset):
    again = collect(small(tmp_path, "again", ["format=both", "workers=2"]))
    assert shard_digests(again) == shard_digests(dataset)
    other = collect(small(tmp_path, "other", ["format=both", "seed=1"]))
    assert shard_digests(other) != shard_digests(dataset)


def test_rerun_skips_finished_shards_and_refuses_a_different_config(tmp_path, dataset, capsys):
    out = tmp_path / "copy"
    collect(small(tmp_path, "copy", ["format=both"]))
    capsys.readouterr()
    collect(small(tmp_path, "copy", ["format=both"]))
    assert "4 already finished, 0 to collect" in capsys.readouterr().out
    # a damaged shard is collected again
    victim = out / "parquet" / "shard-00002.parquet"
    victim.write_bytes(victim.read_bytes()[:-100])
    collect(small(tmp_path, "copy", ["format=both"]))
    assert "3 already finished, 1 to collect" in capsys.readouterr().out
    assert shard_digests(out) == shard_digests(dataset)
    with pytest.raises(ConfigMismatch, match="steps_per_episode"):
        collect(small(tmp_path, "copy", ["format=both", "steps_per_episode=13"]))


def test_killed_collector_resumes_to_exactly_the_uninterrupted_dataset(tmp_path, dataset):
    out = tmp_path / "killed"
    args = ["scenes=kitchen_02,bathroom_28", *SMALL, "format=both", f"out={out}"]
    args[args.index("steps_per_episode=12")] = "steps_per_episode=12"
    proc = subprocess.Popen(
        [sys.executable, "-m", "collect", *args], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    deadline = time.time() + 60
    while time.time() < deadline and len(list((out / "shards").glob("*.json"))) < 1:
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (out / "manifest.json").exists()  # an unfinished dataset does not look finished
    done = len(list((out / "shards").glob("*.json")))
    assert 1 <= done < 4
    result = run_cli(*args)
    assert result.returncode == 0, result.stderr
    assert f"{done} already finished" in result.stdout
    assert shard_digests(out) == shard_digests(dataset)
    ids = [r["episode_id"] for r in iter_dataset(out) if r["step"] == 0]
    assert sorted(ids) == sorted(set(ids)) and len(ids) == 4
    assert not list(out.rglob(".*.tmp"))


def test_bad_scenes_value_lists_the_valid_names(tmp_path):
    result = run_cli("--scenes", "kitchenz", f"out={tmp_path / 'x'}")
    assert result.returncode == 2
    assert "kitchenz" in result.stderr and "kitchens" in result.stderr and "kitchen_01" in result.stderr
    assert not (tmp_path / "x").exists()


def test_truncated_or_corrupt_shards_are_found_and_refused_by_name(tmp_path, dataset):
    import shutil

    root = tmp_path / "broken"
    shutil.copytree(dataset, root)
    pq_file = root / "parquet" / "shard-00001.parquet"
    data = bytearray(pq_file.read_bytes())
    data[len(data) // 3] ^= 0xFF
    pq_file.write_bytes(bytes(data))
    mcap_file = root / "mcap" / "shard-00003.mcap"
    mcap_file.write_bytes(mcap_file.read_bytes()[: mcap_file.stat().st_size // 2])
    problems, _ = validate_dataset(root)
    assert any("shard-00001.parquet" in p and "sha256" in p for p in problems)
    assert any("shard-00003.mcap" in p for p in problems)
    with pytest.raises(ShardError, match="shard-00001.parquet"):
        read_parquet_shard(pq_file)
    truncated = root / "parquet" / "shard-00002.parquet"
    truncated.write_bytes(truncated.read_bytes()[:-64])
    with pytest.raises(ShardError, match="shard-00002.parquet"):
        ParquetShard(truncated)


def test_unknown_schema_version_is_refused(tmp_path, dataset, monkeypatch):
    import data.parquet_io as pio

    records = read_parquet_shard(dataset / "parquet" / "shard-00000.parquet")
    monkeypatch.setattr(pio, "SCHEMA_VERSION", 99)
    with pio.ParquetShardWriter(tmp_path / "v99.parquet", {}) as w:
        w.write(records[0])
    monkeypatch.undo()
    with pytest.raises(ShardError, match=r"v99.parquet.*schema version 99"):
        ParquetShard(tmp_path / "v99.parquet")


def test_dataloader_with_workers_yields_batches_of_the_right_split(dataset):
    dm = TransitionDataModule(dataset, batch_size=8, num_workers=2)
    dm.setup()
    batches = list(dm.train_dataloader())
    assert sum(len(b["action"]) for b in batches) == 24  # kitchen_02 is a train scene
    b = batches[0]
    assert b["rgb"].shape == (8, 3, 32, 32) and b["rgb"].dtype == torch.uint8
    assert b["depth"].shape == (8, 1, 32, 32) and b["pose_before"].shape == (8, 16, 7)
    assert set(b["scene"]) == {"kitchen_02"}
    assert len(TransitionDataset(dataset, "test")) == 24 and len(TransitionDataset(dataset, "val")) == 0


def test_batched_fetch_equals_sample_by_sample_decoding(dataset):
    from torch.utils.data import default_collate

    from data.dataset import record_to_sample

    ds = TransitionDataset(dataset)
    indices = [40, 3, 17, 4, 29]  # across row groups and shards, out of order
    batch = ds[indices]
    reference = default_collate([record_to_sample(ds.record(i), ds.max_objects) for i in indices])
    assert batch.keys() == reference.keys()
    for k, v in reference.items():
        if torch.is_tensor(v):
            assert batch[k].dtype == v.dtype and torch.equal(batch[k], v), k
        else:
            assert batch[k] == v, k


def test_two_worker_loader_gives_every_sample_once_and_each_worker_a_run_of_batches(dataset):
    from data.dataset import EpochBatchSampler, RowGroupShuffleSampler, batch_loader

    ds = TransitionDataset(dataset)
    order = list(EpochBatchSampler(RowGroupShuffleSampler(ds, seed=3), 5, workers=2))
    assert sorted(i for b in order for i in b) == list(range(len(ds)))
    plain = list(BatchSampler(RowGroupShuffleSampler(ds, seed=3), 5, drop_last=False))
    runs = [order[0::2], order[1::2]]  # what workers 0 and 1 are dealt
    assert runs[0] + runs[1] == plain  # each a contiguous run of the shuffled epoch
    loader = batch_loader(ds, 5, num_workers=2, sampler=RowGroupShuffleSampler(ds, seed=3))
    steps = [int(s) for b in loader for s in b["step"]]
    assert steps == [ds.record(i)["step"] for b in order for i in b]
    assert isinstance(next(iter(loader))["rgb"], torch.Tensor)


def test_convert_adds_parquet_shards_equal_to_the_mcap_ones(tmp_path):
    from data.convert import main as convert_main

    out = collect(small(tmp_path, "mcap_only", extra=["format=mcap", "episodes_per_scene=1"]))
    assert not (out / "parquet").exists()
    assert convert_main([f"dataset={out}"]) == 0
    assert validate_dataset(out)[0] == []
    for a, b in zip(iter_dataset(out, "mcap"), iter_dataset(out, "parquet"), strict=True):
        for k in a:
            if isinstance(a[k], np.ndarray):
                assert a[k].dtype == b[k].dtype and a[k].tobytes() == b[k].tobytes(), k
            else:
                assert a[k] == b[k], k
    assert convert_main([f"dataset={out}"]) == 0  # nothing left to convert: a no-op


def test_a_version_1_parquet_shard_is_refused_saying_what_changed(dataset, tmp_path, monkeypatch):
    import data.parquet_io as parquet_io

    records = list(ParquetShard(next((dataset / "parquet").glob("*.parquet"))))[:3]
    monkeypatch.setattr(parquet_io, "SCHEMA_VERSION", 1)
    with parquet_io.ParquetShardWriter(tmp_path / "old.parquet", {}) as w:
        for r in records:
            w.write(r)
    monkeypatch.undo()
    with pytest.raises(ShardError, match=r"old\.parquet: schema version 1 is retired \(intrinsics .*re-collect"):
        ParquetShard(tmp_path / "old.parquet")

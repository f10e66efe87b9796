import numpy as np
import pytest
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from google.protobuf.descriptor_pb2 import FileDescriptorSet
from mcap.reader import make_reader
from mcap.writer import Writer
from mcap_protobuf.decoder import DecoderFactory

import data.mcap_io as mcap_io
from collect.episode import EpisodeConfig, run_episode
from data.errors import ShardError
from data.mcap_io import McapShardWriter, iter_mcap_records, read_mcap_meta, read_mcap_shard, validate_mcap
from data.schema import FIELD_NAMES, SCHEMA_VERSION
from sim.actions import Action
from sim.catalog import CATEGORIES
from sim.config import WorldConfig
from sim.world import World

META = {"dataset": "test", "shard": 3}


@pytest.fixture(scope="module")
def records():
    cfg = WorldConfig()
    cfg.camera.resolution = 32
    world = World(cfg)
    try:
        return list(run_episode(world, "kitchen_02", 0, 123, EpisodeConfig(), steps=6))
    finally:
        world.close()


def write(path, records, meta=META):
    with McapShardWriter(path, meta) as w:
        for r in records:
            w.write(r)
    return path


@pytest.fixture
def shard(tmp_path, records):
    return write(tmp_path / "shard-00003.mcap", records)


def matrix(t) -> np.ndarray:
    x, y, z, w = t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w
    m = np.eye(4)
    m[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    m[:3, 3] = [t.translation.x, t.translation.y, t.translation.z]
    return m


def test_roundtrip_is_exact(shard, records):
    meta, back = read_mcap_shard(shard)
    assert meta == {**META, "schema_version": SCHEMA_VERSION}
    assert len(back) == len(records)
    for want, got in zip(records, back):
        assert tuple(got) == FIELD_NAMES
        for name in FIELD_NAMES:
            if isinstance(want[name], np.ndarray):
                assert got[name].dtype == want[name].dtype, name
                np.testing.assert_array_equal(got[name], want[name], err_msg=name)
            else:
                assert type(got[name]) is type(want[name]) and got[name] == want[name], name
    assert [r["step"] for r in iter_mcap_records(shard)] == list(range(len(records)))
    assert read_mcap_meta(shard)["shard"] == 3


def test_opens_as_foxglove_file(shard):
    with open(shard, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        names = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
        want = {
            "/camera/rgb": "foxglove.RawImage",
            "/camera/depth": "foxglove.RawImage",
            "/camera/segmentation": "foxglove.RawImage",
            "/camera/calibration": "foxglove.CameraCalibration",
            "/tf": "foxglove.FrameTransforms",
            "/objects": "foxglove.PosesInFrame",
        }
        for topic, name in want.items():
            assert names[topic].name == name and names[topic].encoding == "protobuf"
            files = [fd.name for fd in FileDescriptorSet.FromString(names[topic].data).file]
            assert "google/protobuf/timestamp.proto" in files  # dependencies included
        assert names["/transition"].encoding == "jsonschema"
        # mcap_protobuf decodes from the schema data alone, as Foxglove does.
        _, _, _, tf = next(iter(reader.iter_decoded_messages(topics=["/tf"])))
        frames = {t.parent_frame_id for t in tf.transforms} | {t.child_frame_id for t in tf.transforms}
        assert {"world", "agent", "camera", "object_1"} <= frames
        _, _, _, image = next(iter(reader.iter_decoded_messages(topics=["/camera/depth"])))
        assert (image.encoding, image.frame_id, image.width) == ("32FC1", "camera", 32)


def test_tf_composes_to_camera_pose(shard, records):
    with open(shard, "rb") as f:
        messages = list(make_reader(f, validate_crcs=True).iter_messages(topics=["/tf"]))
    assert len(messages) == len(records)
    for (_, _, message), record in zip(messages, records):
        tf = {t.child_frame_id: t for t in FrameTransforms.FromString(message.data).transforms}
        assert tf["agent"].parent_frame_id == "world" and tf["camera"].parent_frame_id == "agent"
        np.testing.assert_allclose(matrix(tf["agent"]) @ matrix(tf["camera"]), record["camera_before"], atol=1e-9)
        np.testing.assert_allclose(matrix(tf["object_1"])[:3, 3], record["pose_before"][0, :3], atol=0)


# Small test images compress well: the middle byte lies in the summary, a quarter in is inside the chunk.
@pytest.mark.parametrize("damage", ["truncate", "flip_middle", "flip_chunk"])
def test_damaged_file_is_refused(shard, damage):
    data = bytearray(shard.read_bytes())
    if damage == "truncate":
        data = data[: int(len(data) * 0.6)]
    else:
        data[len(data) // (2 if damage == "flip_middle" else 4)] ^= 0x40
    shard.write_bytes(bytes(data))
    for read in (read_mcap_shard, validate_mcap, read_mcap_meta):
        with pytest.raises(ShardError, match=shard.name):
            read(shard)


def test_every_byte_flip_is_caught(tmp_path, records):
    path = write(tmp_path / "small.mcap", records[:1])
    good = path.read_bytes()
    for i in range(0, len(good), 97):
        bad = bytearray(good)
        bad[i] ^= 0x01
        path.write_bytes(bytes(bad))
        with pytest.raises(ShardError, match=path.name):
            read_mcap_shard(path)


def test_unknown_schema_version_is_refused(tmp_path, records, monkeypatch):
    monkeypatch.setattr(mcap_io, "SCHEMA_VERSION", 99)
    path = write(tmp_path / "future.mcap", records[:2])
    monkeypatch.undo()
    with pytest.raises(ShardError, match=r"future\.mcap.*schema version 99"):
        read_mcap_shard(path)


def test_a_version_1_shard_is_refused_saying_what_changed(tmp_path, records, monkeypatch):
    monkeypatch.setattr(mcap_io, "SCHEMA_VERSION", 1)
    path = write(tmp_path / "old.mcap", records[:2], {**META, "schema_version": 1})
    monkeypatch.undo()
    with pytest.raises(ShardError, match=r"old\.mcap: schema version 1 is retired \(intrinsics .*; re-collect"):
        read_mcap_shard(path)


def test_transition_messages_carry_action_and_category_names(shard, records):
    import json

    with open(shard, "rb") as f:
        messages = [json.loads(m.data) for _, c, m in make_reader(f).iter_messages(topics=["/transition"])]
    for message, record in zip(messages, records, strict=True):
        assert message["action_name"] == Action(record["action"]).name
        assert message["object_category_name"] == [CATEGORIES[c] for c in record["object_category"]]


def test_missing_metadata_is_refused(tmp_path):
    path = tmp_path / "foreign.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        w.finish()
    with pytest.raises(ShardError, match=r"foreign\.mcap.*'pushnav' metadata"):
        read_mcap_shard(path)


def test_unpaired_messages_are_refused(tmp_path, records, monkeypatch):
    real = mcap_io._record_messages

    def drop_depth(record, stamp):
        messages = real(record, stamp)
        return [m for m in messages if m[0] != "/camera/depth"] if record["step"] == 2 else messages

    monkeypatch.setattr(mcap_io, "_record_messages", drop_depth)
    path = write(tmp_path / "unpaired.mcap", records)
    with pytest.raises(ShardError, match=r"unpaired\.mcap: record 2"):
        read_mcap_shard(path)


def test_validate_summarises(shard, records):
    summary = validate_mcap(shard)
    assert summary["rows"] == len(records) and summary["schema_version"] == SCHEMA_VERSION
    assert set(summary["topics"].values()) == {len(records)} and len(summary["topics"]) == 7


def test_output_is_deterministic(tmp_path, records):
    a = write(tmp_path / "a.mcap", records)
    b = write(tmp_path / "b.mcap", records)
    assert a.read_bytes() == b.read_bytes()


def test_failed_write_leaves_no_file(tmp_path, records):
    path = tmp_path / "crash.mcap"
    with pytest.raises(RuntimeError), McapShardWriter(path, META) as w:
        w.write(records[0])
        raise RuntimeError("collector crashed")
    assert list(tmp_path.iterdir()) == []

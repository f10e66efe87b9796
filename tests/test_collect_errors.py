"""Bad settings and failed writes: one line on stderr, exit status 2, nothing left behind."""

import dataclasses
import errno
import sys
import time
from pathlib import Path

import pytest
from conftest import run_module

from collect.__main__ import main as run
from collect.config import collect_config
from collect.run import collect
from data.mcap_io import McapShardWriter
from data.validate import validate_dataset

ROOT = Path(__file__).resolve().parents[1]
TINY = ["episodes_per_scene=1", "steps_per_episode=3", "resolution=32", "progress=false"]


@pytest.fixture
def cli(tmp_path, monkeypatch, capfd):
    """``python -m collect ARGS`` in this process: returns (exit status, stderr)."""

    def run_cli(*args) -> tuple[int, str]:
        monkeypatch.delenv("HYDRA_FULL_ERROR", raising=False)  # run() sets it; monkeypatch restores it
        monkeypatch.setattr(sys, "argv", ["collect", *args, *hydra_quiet(tmp_path)])
        with pytest.raises(SystemExit) as exit_:
            run()
        return exit_.value.code, capfd.readouterr().err

    return run_cli


def hydra_quiet(tmp_path) -> list[str]:
    """Keep Hydra's run folder out of the repository."""
    return [f"hydra.run.dir={tmp_path / 'hydra'}", "hydra.output_subdir=null", "hydra/job_logging=none"]


ABC = "episodes_per_scene: Value 'abc' of type 'str' could not be converted to Integer"
BAD = [
    # types are checked by Hydra against collect.config.CollectConfig, ranges by collect.config.validate
    (["episodes_per_scene=abc"], "episodes_per_scene: Value 'abc' of type 'str' could not be converted to Integer"),
    (["episodes_per_scene=true"], "episodes_per_scene: Value 'True' of type 'bool' could not be converted to Integer"),
    (["steps_per_episode=0"], "steps_per_episode=0 is too small; use 1 or more"),
    (["workers=0"], "workers=0 is too small; use 1 or more"),
    (["workers=-3"], "workers=-3 is too small; use 1 or more"),
    (["format=csv"], "format='csv'; valid: parquet, mcap, both"),
    (
        ["episode.objects_min=9", "episode.objects_max=2"],
        "episode.objects_min=9 is more than episode.objects_max=2; objects_min must be <= objects_max",
    ),
    (["split=foo"], "split='foo'; valid: train, val, test, or null for every split"),
    (["shards=3:9"], "shards='3:9' is outside the plan's 1 shards (0:1)"),
    (["world.camera.renderer=foo"], "world.camera.renderer='foo'; valid choices: tiny, egl"),
    (["world.camera.fov_deg=wide"], "world.camera.fov_deg: Value 'wide' of type 'str' could not be converted to Float"),
    (["+episode.colour=red"], "unknown setting episode.colour; valid settings here: objects_min, objects_max, "
     "spawn_radius_m, policy"),
    (["episode.policy.weights.Jump=1"], "unknown setting episode.policy.weights.Jump; valid settings here: "
     "MoveAhead, RotateLeft, RotateRight, LookDown, LookUp, PushAhead, PushBack, PushRight, PushLeft, End"),
    (["--scenes", "kitchenz"], "unknown scene 'kitchenz'; scenes are <room type>_<01..30> with room types kitchen, "
     "living_room, bedroom, bathroom (e.g. kitchen_01, bathroom_30), or one of the groups kitchens, living_rooms, "
     "bedrooms, bathrooms, all"),
]  # fmt: skip


@pytest.mark.parametrize("args, message", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_settings_are_one_line_before_anything_is_written(tmp_path, cli, args, message):
    out = tmp_path / "ds"
    code, err = cli("--scenes", "kitchen_02", f"out={out}", *TINY, *args)
    assert (code, err) == (2, f"error: {message}\n")
    assert not out.exists()


def test_hydra_errors_are_one_line_too(tmp_path, cli):
    code, err = cli("episodes_per_scenes=3", f"out={tmp_path / 'ds'}")
    assert code == 2 and err.startswith("error: unknown setting episodes_per_scenes; valid settings here: scenes,")
    assert "split, episodes_per_scene," in err
    assert len(err.splitlines()) == 1
    code, err = cli("+task=nope", f"out={tmp_path / 'ds'}")
    assert code == 2
    assert err.startswith("error: In 'collect': Could not find 'task/nope'") and len(err.splitlines()) == 1


def test_out_that_is_a_file_is_refused(tmp_path, cli):
    taken = tmp_path / "taken"
    taken.write_text("not a dataset")
    code, err = cli(f"out={taken}", *TINY)
    assert code == 2
    assert err == f"error: out={taken} is a file, not a directory; give a directory, e.g. out=datasets/kitchens\n"
    code, err = cli(f"out={taken / 'ds'}", *TINY)
    assert (code, err) == (2, f"error: out={taken / 'ds'}: {taken} is a file, not a directory\n")


def test_the_real_command_prints_one_line_and_no_traceback(tmp_path):
    out = tmp_path / "ds"
    args = ["--scenes", "kitchen_02", "episodes_per_scene=abc", f"out={out}", *hydra_quiet(tmp_path)]
    result = run_module("collect", *args, timeout=120)
    assert result.returncode == 2
    assert result.stderr == f"error: {ABC}\n"
    assert not out.exists()


def test_a_corrected_typo_collects_into_the_same_directory(tmp_path):
    out = tmp_path / "ds"
    with pytest.raises(ValueError, match="format='jpeg'"):
        collect_config(["scenes=kitchen_02", *TINY, f"out={out}", "format=jpeg"])
    config = dataclasses.asdict(collect_config(["scenes=kitchen_02", *TINY, f"out={out}"]))
    config["format"] = "jpeg"  # collect() validates a hand-made dict too
    with pytest.raises(ValueError, match="format='jpeg'"):
        collect(config)
    assert not out.exists()
    config["format"] = "both"
    collect(config)
    assert validate_dataset(out)[0] == []


def failing_writer(monkeypatch, error: int, other_worker_busy: bool):
    """McapShardWriter.write raises OSError(error) at shard 1's third row.

    With ``other_worker_busy``, shard 0 stalls mid-shard (until its worker is
    terminated) and shard 1 fails only once shard 0's temporaries exist.
    """
    write = McapShardWriter.write

    def patched(self, record):
        if self.rows == 2 and self.path.name.startswith(".shard-00000.") and other_worker_busy:
            time.sleep(60)
        if self.rows == 2 and self.path.name.startswith(".shard-00001."):
            deadline = time.time() + 30
            while other_worker_busy and not list(self.path.parent.glob(".shard-00000.*.tmp")):
                assert time.time() < deadline
                time.sleep(0.05)
            raise OSError(error, "injected")
        return write(self, record)

    monkeypatch.setattr(McapShardWriter, "write", patched)


@pytest.mark.parametrize(
    "workers, error, message",
    [
        (1, errno.ENOSPC, "the disk at {out} is full (No space left on device): this run wrote 1 shard ({size}); "
         "1 of 3 shards are finished and kept, partial files removed; free some space and rerun to continue"),
        (2, errno.ENOSPC, "the disk at {out} is full (No space left on device): this run wrote 0 shards (0 kB); "
         "0 of 3 shards are finished and kept, partial files removed; free some space and rerun to continue"),
        (1, errno.EIO, "could not write {out} (Input/output error): this run wrote 1 shard ({size}); "
         "1 of 3 shards are finished and kept, partial files removed; rerun once that is fixed"),
    ],
)  # fmt: skip
def test_a_failed_write_is_one_line_and_leaves_no_temporaries(tmp_path, monkeypatch, cli, workers, error, message):
    out = tmp_path / "ds"
    overrides = ["episodes_per_scene=3", "episodes_per_shard=1", "steps_per_episode=4", "resolution=32"]
    overrides += ["progress=false", f"workers={workers}", f"out={out}"]
    failing_writer(monkeypatch, error, other_worker_busy=workers > 1)
    code, err = cli("--scenes", "kitchen_02", *overrides)
    shard0 = sum(p.stat().st_size for p in [*out.glob("parquet/shard-00000.*"), *out.glob("mcap/shard-00000.*")])
    assert (code, err) == (2, "error: " + message.format(out=out, size=f"{shard0 / 1e3:.0f} kB") + "\n")
    assert not list(out.rglob(".*.tmp")) and not list(out.rglob(".*.lock"))
    monkeypatch.undo()  # the disk has room again: the same command finishes the dataset
    collect(collect_config(["scenes=kitchen_02", *overrides]))
    assert validate_dataset(out)[0] == []

"""Liveness that a zombie cannot fool, and collectors sharing one directory."""

import collections
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import run_module

from collect.config import collect_config
from collect.run import collect
from data.atomic import remove_stale_temporaries, try_lock
from data.validate import validate_dataset

ROOT = Path(__file__).resolve().parents[1]
SHARDS = ["episodes_per_shard=1", "steps_per_episode=5", "resolution=32", "progress=false", "format=both"]


def collector(out: Path, log: Path, episodes: int) -> subprocess.Popen:
    args = ["--scenes", "kitchen_02", f"episodes_per_scene={episodes}", *SHARDS, f"out={out}"]
    args += [f"hydra.run.dir={log.parent / 'hydra'}", "hydra.output_subdir=null", "hydra/job_logging=none"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}  # its log lines show up as they are printed
    return subprocess.Popen(
        [sys.executable, "-m", "collect", *args], cwd=ROOT, stdout=log.open("w"), stderr=subprocess.STDOUT, env=env
    )


def wait_until(condition, timeout=60.0):
    deadline = time.time() + timeout
    while not condition():
        assert time.time() < deadline, "timed out"
        time.sleep(0.01)


def is_zombie(pid: int) -> bool:
    return Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0] == "Z"


def temporaries(root: Path) -> list[Path]:
    return list(root.rglob(".*.tmp"))


def test_a_killed_writer_that_is_still_a_zombie_leaves_stale_temporaries(tmp_path):
    code = (
        "import sys, time; from data.atomic import atomic_path\n"
        f"with atomic_path({str(tmp_path / 'file.txt')!r}) as tmp:\n"
        "    tmp.write_text('partial'); print('writing', flush=True); time.sleep(60)\n"
    )
    writer = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        assert writer.stdout.readline() == "writing\n"
        assert remove_stale_temporaries(tmp_path) == [] and len(temporaries(tmp_path)) == 1  # its writer is alive
        os.kill(writer.pid, signal.SIGKILL)
        wait_until(lambda: is_zombie(writer.pid))  # dead, not reaped: os.kill(pid, 0) still succeeds
        assert len(remove_stale_temporaries(tmp_path)) == 1 and temporaries(tmp_path) == []
    finally:
        writer.kill()
        writer.wait()


def test_rerun_while_the_killed_collector_is_a_zombie_leaves_a_valid_dataset(tmp_path):
    out = tmp_path / "ds"
    first = collector(out, tmp_path / "first.log", episodes=3)
    try:
        wait_until(lambda: temporaries(out / "parquet") if (out / "parquet").exists() else False)
        os.kill(first.pid, signal.SIGKILL)
        wait_until(lambda: is_zombie(first.pid))
        assert temporaries(out)  # it died mid-shard
        collect(collect_config(["scenes=kitchen_02", "episodes_per_scene=3", *SHARDS, f"out={out}"]))
        assert temporaries(out) == [] and list(out.rglob(".*.lock")) == []
        assert validate_dataset(out)[0] == []
    finally:
        first.wait()


def collected(log: Path) -> list[int]:
    return [int(i) for i in re.findall(r"^shard-(\d+): collected", log.read_text(), re.MULTILINE)]


def test_two_collectors_in_one_directory_collect_each_shard_once(tmp_path):
    out, logs = tmp_path / "ds", [tmp_path / "a.log", tmp_path / "b.log"]
    procs = []
    try:
        # Hold shard 3 until both collectors have done all the rest and wait for it.
        with try_lock(out / "shards" / ".shard-00003.lock") as held:
            assert held
            procs = [collector(out, log, episodes=6) for log in logs]
            waiting = lambda: all("waiting for shards" in log.read_text() for log in logs)  # noqa: E731
            wait_until(lambda: waiting() or any(p.poll() is not None for p in procs))
            assert waiting(), [log.read_text() for log in logs]
        for p in procs:
            assert p.wait(timeout=120) == 0, [log.read_text() for log in logs]
    finally:
        for p in procs:
            p.kill()
            p.wait()
    texts = [log.read_text() for log in logs]
    assert collections.Counter(collected(logs[0]) + collected(logs[1])) == {i: 1 for i in range(6)}
    assert sum("shard-00003: finished by another process" in t for t in texts) == 1
    assert all(f"{out}: complete" in t for t in texts)  # each saw the dataset finished
    result = run_module("data.validate", f"dataset={out}", timeout=120)
    assert result.returncode == 0, result.stdout
    assert temporaries(out) == [] and list(out.rglob(".*.lock")) == []
    alone = collect(collect_config(["scenes=kitchen_02", "episodes_per_scene=6", *SHARDS, f"out={tmp_path / 'one'}"]))
    assert shard_files(out) == shard_files(alone)


def shard_files(root: Path) -> dict:
    manifest = json.loads((root / "manifest.json").read_text())
    return {s["index"]: (s["rows"], {f: v["sha256"] for f, v in s["files"].items()}) for s in manifest["shards"]}


def test_a_dataset_being_collected_says_so_and_by_whom(tmp_path):
    import os

    from data.readers import load_manifest
    from data.validate import validate_dataset

    (tmp_path / "shards").mkdir()
    with try_lock(tmp_path / "shards" / ".shard-00000.lock") as held:  # a collector at work
        assert held
        with pytest.raises(ValueError, match=rf"being collected by pid {os.getpid()} .*; wait for it to finish"):
            load_manifest(tmp_path)
        problems, _ = validate_dataset(tmp_path)
        assert len(problems) == 1 and f"being collected by pid {os.getpid()}" in problems[0]
    with pytest.raises(FileNotFoundError, match="not a finished dataset; rerun the collect command"):
        load_manifest(tmp_path)  # nobody at work: what to do

"""rl.episodes.generate gives the same episodes with any number of worker processes."""

import json
import multiprocessing as mp
import os

import pytest

from rl import episodes, tasks
from rl.episodes import generate
from rl.tasks import GenerationConfig

# Cheap settings: short episodes, one-push search, small renders. They still skip
# some seeds, so the running numbers in the ids are exercised.
GEN = GenerationConfig(min_distance_m=1.0, max_distance_m=3.0, search_depth=1, search_cells=2)


def _generate(workers: int, task="obsnav", scenes="bedrooms", count=8):
    return generate(task, "train", scenes, count, 0, GEN, resolution=32, progress=False, workers=workers)


@pytest.mark.parametrize("task, scenes", [("obsnav", "bedrooms"), ("objplace", "kitchens")])
def test_workers_give_the_serial_episodes(task, scenes, monkeypatch):
    serial, serial_skipped = _generate(1, task, scenes)
    if task == "obsnav":
        assert serial_skipped > 0  # else the renumbering is not tested
    for lookahead in (episodes.LOOKAHEAD, 1):  # all candidates submitted at once, and refilled one by one
        monkeypatch.setattr(episodes, "LOOKAHEAD", lookahead)
        parallel, parallel_skipped = _generate(2, task, scenes)
        assert [e.episode_id for e in parallel] == [e.episode_id for e in serial]
        assert parallel == serial
        assert parallel_skipped == serial_skipped
        assert mp.active_children() == []  # the pool is gone


@pytest.mark.parametrize("workers", [0, -1, 1.5, "2", True])
def test_bad_worker_counts_are_refused(workers):
    with pytest.raises(ValueError, match="workers"):
        _generate(workers)


def test_an_error_in_a_worker_reaches_the_caller(monkeypatch):
    def broken(world, scene, seed, index, cfg):
        raise ZeroDivisionError(scene)

    monkeypatch.setitem(tasks.GENERATORS, "obsnav", broken)  # the forked workers inherit it
    with pytest.raises(ZeroDivisionError):
        _generate(2)
    assert mp.active_children() == []


def test_a_killed_worker_breaks_the_run_instead_of_hanging_it(monkeypatch):
    import signal
    import time

    def killed(world, scene, seed, index, cfg):
        os.kill(os.getpid(), signal.SIGKILL)  # as the OOM killer would

    monkeypatch.setitem(tasks.GENERATORS, "obsnav", killed)
    start = time.monotonic()
    from cli import UsageError

    with pytest.raises(UsageError, match="worker died"):  # one line: a kill or the OOM killer, not a bug
        _generate(2)
    assert time.monotonic() - start < 60 and mp.active_children() == []


def test_an_episode_that_would_not_reload_is_skipped():
    """This seed's desk settles against a wall; spawning it there again is refused, so
    generation must skip the seed rather than store an episode every reset would fail on."""
    from rl.tasks import generate_episode, load_episode
    from sim.config import WorldConfig
    from sim.world import World

    cfg = WorldConfig()
    cfg.camera.resolution = 40
    seed, gen = 8543304834420022955, GenerationConfig(min_distance_m=2.0, max_distance_m=3.0)
    with World(cfg) as world:
        raw = tasks.GENERATORS["objplace"](world, "bedroom_13", seed, 0, gen)
        assert raw is not None
        with pytest.raises(ValueError, match="not free floor"):
            load_episode(world, raw)
        assert generate_episode("objplace", world, "bedroom_13", seed, 0, gen) is None


@pytest.mark.parametrize("workers", [1, 2])
def test_a_killed_generation_goes_on_from_what_it_made(tmp_path, monkeypatch, workers):
    """Each candidate's outcome goes to the progress file as it comes; a rerun reads it back and
    generates only the rest: the same episodes and skipped count as one uninterrupted run."""
    whole, whole_skipped = _generate(1)
    progress = tmp_path / ".train.progress.jsonl"
    calls, real = [], episodes.generate_episode

    def dies_after_five(*args):
        calls.append(1)
        if len(calls) > 5:
            raise KeyboardInterrupt
        return real(*args)

    monkeypatch.setattr(episodes, "generate_episode", dies_after_five)
    with pytest.raises(KeyboardInterrupt):
        generate("obsnav", "train", "bedrooms", 8, 0, GEN, 32, False, 1, progress)
    monkeypatch.undo()
    assert len(progress.read_text().splitlines()) == 1 + 5  # the header and five candidates
    with open(progress, "a") as f:
        f.write('{"k": 5, "episo')  # a line a kill cut
    again, skipped = generate("obsnav", "train", "bedrooms", 8, 0, GEN, 32, False, workers, progress)
    assert again == whole and skipped == whole_skipped
    other = GenerationConfig(min_distance_m=1.5, max_distance_m=3.0, search_depth=1, search_cells=2)
    generate("obsnav", "train", "bedrooms", 1, 0, other, 32, False, 1, progress)  # other settings: starts over
    assert json.loads(progress.read_text().splitlines()[0])["settings"]["generation"]["min_distance_m"] == 1.5


def test_an_output_that_cannot_be_written_is_refused_before_any_work(tmp_path):
    from cli import UsageError
    from rl.episodes import check_writable

    (tmp_path / "file").write_text("")
    for out in (tmp_path / "file", tmp_path / "file" / "episodes"):
        with pytest.raises(UsageError, match=r"out=.*: .*file is a file, not a folder"):
            check_writable(out)
    check_writable(tmp_path / "new" / "episodes")  # made on the way: fine


def test_an_episode_file_says_what_code_and_machine_made_it(tmp_path):
    """The same command can give other bytes with other code or on another machine, and a record keeps only
    the file's digest: the file's .json names its maker, so a digest that no longer matches can be traced."""
    import subprocess
    import sys
    from pathlib import Path

    from cli import code_version
    from cli.platform_info import platform_info, same_platform

    command = [sys.executable, "-m", "rl.episodes", "task=obsnav", "split=train", "scenes=bedrooms", "count=1"]
    command += ["resolution=32", "generation.search_depth=1", "generation.search_cells=2", "progress=false"]
    root = Path(__file__).resolve().parents[1]
    done = subprocess.run([*command, f"out={tmp_path}"], cwd=root, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    meta = json.loads((tmp_path / "train.json").read_text())
    assert meta["code_version"] == code_version() and meta["skipped_seeds"] >= 0
    assert same_platform(meta["platform"], platform_info())
    assert meta["generation"]["search_cells"] == 2  # the settings as before, beside the maker

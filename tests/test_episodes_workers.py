"""rl.episodes.generate gives the same episodes with any number of worker processes."""

import multiprocessing as mp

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
    import os
    import signal
    import time

    def killed(world, scene, seed, index, cfg):
        os.kill(os.getpid(), signal.SIGKILL)  # as the OOM killer would

    monkeypatch.setitem(tasks.GENERATORS, "obsnav", killed)
    start = time.monotonic()
    with pytest.raises(RuntimeError, match="worker died"):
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

"""The privileged scripted ObsNav agent (bench/obsnav_scripted.py) solves blocked episodes by pushing."""

import importlib.util
import math
from pathlib import Path

import pytest
from conftest import RL_RES, make_episodes

from rl.env import InteractiveNavEnv
from rl.metrics import SUCCESS_M

ROOT = Path(__file__).resolve().parents[1]
MAX_STEPS = 100


def _bench_module():
    spec = importlib.util.spec_from_file_location("obsnav_scripted", ROOT / "bench" / "obsnav_scripted.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def obsnav_env(tmp_path_factory):
    """Three ObsNav episodes of bedroom_02 (as tests/test_rl.py makes them), written and read back as a file."""
    from rl.episode_file import write

    eps = make_episodes("obsnav", "bedroom_02", 1000, 4)
    assert len(eps) >= 3
    path = write(tmp_path_factory.mktemp("obsnav"), "test", eps[:3], {"split": "test"})
    env = InteractiveNavEnv("obsnav", path, {"camera": {"resolution": RL_RES}}, MAX_STEPS, shuffle=False)
    yield env
    env.close()


def test_the_scripted_agent_pushes_through_and_ends_on_the_target(obsnav_env):
    bench = _bench_module()
    results = []
    for k in range(len(obsnav_env.episodes)):
        metrics = bench.scripted_episode(obsnav_env, k)
        a, (tx, ty) = obsnav_env.world.agent_pose, obsnav_env.spec_now.target
        results.append((metrics, math.hypot(a.x - tx, a.y - ty)))
    for metrics, distance in results:
        assert metrics["steps"] <= MAX_STEPS
        if metrics["success"]:
            assert distance <= SUCCESS_M
            assert 0 < metrics["spl"] <= 1
            assert metrics["fdt"] == 0.0
    assert sum(m["success"] for m, _ in results) >= 2, [(m["episode_id"], m["steps"], d) for m, d in results]
    # every episode starts blocked: getting through takes at least one push that moved something
    assert all(m["pushes"] >= 1 for m, _ in results if m["success"])

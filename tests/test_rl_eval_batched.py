"""Batched evaluation: N episodes in flight give every episode the outcome it has one at a time.

Each episode draws its actions from its own generator, seeded by (seed, episode index), so its
batch-mates do not change its draws; only the float rounding of another batch shape could, and on
these episodes it flips none."""

import json
from dataclasses import replace
from pathlib import Path

import pytest
import torch
from conftest import RL_RES, constant_segmenter

from nie_models import zoo
from rl.env import InteractiveNavEnv
from rl.episode_file import load_episodes
from rl.eval import EvalJob, RandomPolicy, episode_generator, evaluate, evaluate_job
from rl.perception import LearnedMasks
from sim.catalog import CATEGORIES

OUTCOME = ("success", "steps", "pushes", "fdt", "spl")


def many_episodes(episodes_file, count):
    """``count`` episodes from the fixture's two, each with an id of its own (their draws differ)."""
    two = load_episodes(episodes_file, "objplace")
    return [replace(two[k % 2], episode_id=f"{two[k % 2].episode_id}-{k}") for k in range(count)]


def outcomes(policy, episodes, batch, masks=None, videos=0, video_dir=None):
    needs = zoo.needs(policy.config)
    envs = [
        InteractiveNavEnv("objplace", episodes, {}, 12, shuffle=False, resolution=RL_RES, **needs) for _ in range(batch)
    ]
    try:
        result = evaluate(policy, envs, len(episodes), videos, video_dir, seed=3, masks=masks)
    finally:
        for env in envs:
            env.close()
    return [tuple(e[k] for k in OUTCOME) + (e["episode_id"],) for e in result["episodes"]]


@pytest.fixture(scope="module")
def policy():
    torch.manual_seed(0)
    return zoo.build("rgbd", "objplace", RL_RES).eval()


def test_fifty_episodes_batched_by_8_and_by_3_end_as_one_at_a_time(episodes_file, policy):
    episodes = many_episodes(episodes_file, 50)
    alone = outcomes(policy, episodes, 1)
    assert [o[-1] for o in alone] == [e.episode_id for e in episodes]  # in episode order
    assert len({o[:-1] for o in alone}) > 3  # the draws differ between episodes: a real comparison
    assert outcomes(policy, episodes, 8) == alone
    assert outcomes(policy, episodes, 3) == alone


def test_the_random_policy_batched_ends_as_one_at_a_time(episodes_file):
    episodes = many_episodes(episodes_file, 20)
    random_policy = RandomPolicy("objplace", RL_RES)
    assert outcomes(random_policy, episodes, 8) == outcomes(random_policy, episodes, 1)


def test_learned_masks_are_batched_too(episodes_file, tmp_path):
    torch.manual_seed(1)
    nie = zoo.build("nie", "objplace", RL_RES).eval()
    masks = LearnedMasks(constant_segmenter(tmp_path / "s.pt", CATEGORIES.index("Apple")), 1.25, torch.device("cpu"))
    episodes = many_episodes(episodes_file, 12)
    assert outcomes(nie, episodes, 4, masks) == outcomes(nie, episodes, 1, masks)


def test_videos_come_out_for_the_first_episodes(episodes_file, policy, tmp_path):
    episodes = many_episodes(episodes_file, 6)
    outcomes(policy, episodes, 4, videos=2, video_dir=tmp_path)
    assert sorted(p.stem for p in tmp_path.glob("*.mp4")) == sorted(e.episode_id for e in episodes[:2])


def test_episodes_shared_by_two_worker_processes_end_as_in_one(episodes_file, policy, tmp_path):
    episodes = many_episodes(episodes_file, 10)
    job = EvalJob(policy, "objplace", episodes, {"camera": {"resolution": RL_RES}}, 12, batch=3, seed=3)
    job.videos, job.video_dir = 3, tmp_path  # the first three episodes, whichever worker runs them
    two = evaluate_job(job, len(episodes), workers=2)
    assert [tuple(e[k] for k in OUTCOME) + (e["episode_id"],) for e in two["episodes"]] == outcomes(policy, episodes, 1)
    assert sorted(p.stem for p in tmp_path.glob("*.mp4")) == sorted(e.episode_id for e in episodes[:3])


def test_rl_eval_with_workers_records_them_and_the_same_episodes(episodes_file, tmp_path):
    from omegaconf import OmegaConf

    from cli import compose
    from rl.eval import check_config, run_eval

    def config(*settings):
        base = [
            "run=random",
            "task=objplace",
            f"resolution={RL_RES}",
            f"episodes={Path(episodes_file).with_name('test.jsonl')}",
            "count=4",
        ]
        return OmegaConf.to_container(compose("rl_eval", [*base, "max_episode_steps=12", "videos=0", *settings]))

    one, _ = run_eval(config(f"out={tmp_path / 'one'}"))
    two, path = run_eval(config(f"out={tmp_path / 'two'}", "workers=2", "batch=8"))
    assert two["episodes"] == one["episodes"] and (two["workers"], two["batch"], one["workers"]) == (2, 1, 1)
    assert json.loads(path.read_text())["workers"] == 2
    with pytest.raises(ValueError, match=r"workers=0; must be an integer >= 1 \(processes\)"):
        check_config(config("workers=0"))
    with pytest.raises(ValueError, match="workers=2 is for device=cpu; on cuda one process batches the episodes"):
        check_config(config("workers=2", "device=cuda"))


def test_an_episodes_generator_depends_on_seed_and_index_only():
    draws = [float(torch.rand(1, generator=episode_generator(s, k, torch.device("cpu")))) for s, k in [(0, 1)] * 2]
    assert draws[0] == draws[1]
    others = {float(torch.rand(1, generator=episode_generator(s, k, torch.device("cpu")))) for s, k in [(0, 2), (1, 1)]}
    assert draws[0] not in others and len(others) == 2


def test_settings_of_run_random_are_refused_with_a_trained_run(tmp_path):
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, "-m", "rl.eval", f"run={tmp_path}", "task=objplace"], capture_output=True, text=True
    )
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"error: task= is for run=random|planner only: {tmp_path} was trained with its own "
        "(rl.eval tests it as trained and writes into its folder); drop it"
    ]

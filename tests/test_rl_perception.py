"""segmentation=learned: the policy's masks come from the segmenter, within reach, and nothing else."""

import numpy as np
import pytest
import torch
from conftest import block, constant_segmenter, room

from rl.env import InteractiveNavEnv
from rl.perception import LearnedMasks
from rl.rollout import observe
from rl.tasks import EpisodeSpec
from sim.catalog import CATEGORIES, NUM_CATEGORIES

RES = 40
CORRIDOR = room("corridor", width=4.0, depth=2.0, furniture=[block(1.5, 0.0, 2.0, 1.25)])
BOX_AHEAD = EpisodeSpec(
    "obsnav", "corridor-box", CORRIDOR, "train", 0, (0.625, 1.625, 0.0), (3.625, 0.375), (("Box", 1, 1.75, 1.625, 0),)
)


@pytest.fixture
def env():
    e = InteractiveNavEnv("obsnav", [BOX_AHEAD], resolution=RES, segmentation=True, keypoints=True)
    yield e
    e.close()


def seen(env, path):
    obs, _ = env.reset(seed=0)
    masks = LearnedMasks(path, env.world.config.actions.reach_m, torch.device("cpu"))
    return obs, masks(obs, env.world.intrinsics, env.world.camera_pose)


def test_learned_masks_replace_the_simulators_and_drop_its_object_keys(env, tmp_path):
    box = CATEGORIES.index("Box")
    obs, out = seen(env, constant_segmenter(tmp_path / "s.pt", None))
    assert (obs["segmentation"] == box + 1).any()  # the ground truth sees the box ...
    assert not out["segmentation"].any() and not out["object_ids"].any()  # ... this segmenter sees nothing
    assert "object_poses" not in out and out["object_category"].tolist() == list(range(NUM_CATEGORIES))
    batch = observe({k: np.asarray(v)[None] for k, v in out.items()}, torch.device("cpu"), keypoints=True)
    assert not batch["keypoint_mask"].any()  # no category seen: no keypoints for the policy


def test_no_ground_truth_reaches_the_learned_path(env, tmp_path):
    path = constant_segmenter(tmp_path / "s.pt", CATEGORIES.index("Apple"))
    obs, out = seen(env, path)
    masks = LearnedMasks(path, env.world.config.actions.reach_m, torch.device("cpu"))
    garbled = obs | {
        "segmentation": np.full_like(obs["segmentation"], 7),
        "object_ids": np.full_like(obs["object_ids"], 3),
    }
    garbled |= {"object_poses": np.random.default_rng(0).normal(size=obs["object_poses"].shape)}
    again = masks(garbled, env.world.intrinsics, env.world.camera_pose)
    for key in out:
        np.testing.assert_array_equal(out[key], again[key])


def test_reach_is_decided_from_depth(env, tmp_path):
    apple = CATEGORIES.index("Apple")
    obs, out = seen(env, constant_segmenter(tmp_path / "s.pt", apple))
    near = out["segmentation"] == apple + 1
    assert near.any() and (~near).any()  # every pixel "is an apple"; only those within 1.25 m count
    assert obs["depth"][..., 0][near].max() < obs["depth"][..., 0][~near].max()


def test_a_bad_segmentation_mode_is_refused_in_one_line(tmp_path):
    from omegaconf import OmegaConf

    from cli import compose
    from rl.eval import check_config

    def config(**settings):
        return OmegaConf.to_container(compose("rl_eval", ["run=random"])) | settings

    with pytest.raises(ValueError, match="segmentation='gt'; valid: ground_truth, learned"):
        check_config(config(segmentation="gt"))
    with pytest.raises(FileNotFoundError, match="no such file; train one with `python -m train_seg"):
        check_config(config(segmentation="learned", segmenter=str(tmp_path / "none.pt")))

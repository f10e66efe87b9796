"""The model zoo: every policy of the paper's tables by name.

``python -m nie_models.zoo`` lists them with a line about each and the
checkpoints present. ``build(name, task, resolution, **overrides)`` makes one.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

from nie_models.policy import ActorCritic, PolicyConfig

MODELS: dict[str, tuple[str, dict]] = {
    "rgbd": ("PPO baseline: RGB and depth CNNs, goal, GRU", {}),
    "rgbd_s": ("RGB-D-S: plus a CNN over the (ground-truth) segmentation", {"segmentation": True}),
    "rgbd_k": ("RGB-D-K: the NIE network inside the policy, trained by PPO alone (alpha = 0)", {"nie": True}),
    "cpca": (
        "CPC|A: contrastive one-step prediction of the next visual embedding from GRU state + action",
        {"cpca": True},
    ),
    "nie": ("NIE: the paper's model, L_PPO + alpha * L_NIE, alpha = 3", {"nie": True, "nie_alpha": 3.0}),
    "nie_no_vo": (
        "NIE w/o VO: the NIE without the visual feature in its affine predictor",
        {"nie": True, "nie_alpha": 3.0, "nie_config": {"use_visual": False}},
    ),
    "nie_alpha1": ("NIE 1xL: alpha = 1", {"nie": True, "nie_alpha": 1.0}),
    "nie_alpha10": ("NIE 10xL: alpha = 10", {"nie": True, "nie_alpha": 10.0}),
}
CHECKPOINTS = Path("checkpoints")


def model_config(name: str, task: str, resolution: int, **overrides) -> PolicyConfig:
    if name not in MODELS:
        raise ValueError(f"unknown model {name!r}; the zoo has: {', '.join(MODELS)}")
    settings = dict(MODELS[name][1]) | overrides
    return replace(PolicyConfig(resolution=resolution, task=task), **settings)


def build(name: str, task: str, resolution: int, **overrides) -> ActorCritic:
    return ActorCritic(model_config(name, task, resolution, **overrides))


def needs(name: str) -> dict:
    """Which optional observations a model needs from the env."""
    cfg = model_config(name, "obsnav", 64)
    return {"segmentation": cfg.segmentation, "keypoints": cfg.nie}


def main() -> int:
    found = sorted(CHECKPOINTS.rglob("*.pt")) if CHECKPOINTS.exists() else []
    print("models (python -m rl.train model=NAME; +nie=pretrained|scratch selects the NIE):")
    for name, (about, _) in MODELS.items():
        print(f"  {name:<12} {about}")
    print(f"\ncheckpoints under {CHECKPOINTS}/:" + ("" if found else " none yet"))
    for path in found:
        print(f"  {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

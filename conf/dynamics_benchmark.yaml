# python -m train_nie.benchmark data=DIR: the dynamics models of the leaderboard, trained and scored
# on one dataset's splits. Every setting, with its default and what it means:
# train_nie.config.DynamicsBenchmarkConfig; the models: nie_models.predictors and nie_models.nie.
defaults:
  - dynamics_benchmark_schema
  - _self_

# Every model is `python -m train_nie` with the same recipe (train: below and train_nie's defaults)
# and the overrides listed; the static and ego-motion-only predictors are scored beside each.
models:
  nie:
    label: NIE (affine)
    about: the paper's engine, a 3x4 transform per slot and action, from image, keypoints, category and action
    train: []
  nie_no_vo:
    label: NIE w/o VO (affine)
    about: the same without the image (the paper's ablation)
    train: [nie.use_visual=false]
  displacement:
    label: keypoint-displacement MLP
    about: the NIE's inputs and MLP, a displacement per keypoint out instead of a transform
    train: [nie.predictor=displacement]
  rigid:
    label: SE(3) pose predictor
    about: no image; an SE(3) motion about the centroid from the slot's pose, category and action
    train: [nie.predictor=rigid, nie.use_visual=false]
  relational:
    label: relational (KINet-style GNN)
    about: no image; one round of messages between observed slots per action, a displacement per keypoint out
    train: [nie.predictor=relational, nie.use_visual=false]
train: [trainer.enable_progress_bar=false]

hydra:
  run:
    dir: ${runs}/hydra
  job:
    chdir: false

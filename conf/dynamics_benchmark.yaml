# python -m train_nie.benchmark data=DIR: the dynamics models of the leaderboard, trained and scored
# on one dataset's splits. Every setting, with its default and what it means, the leaderboard's
# models included: train_nie.config.DynamicsBenchmarkConfig; the models: nie_models.predictors.
defaults:
  - dynamics_benchmark_schema
  - _self_

hydra:
  run:
    dir: ${runs}/hydra
  job:
    chdir: false

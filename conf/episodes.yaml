# python -m rl.episodes task=obsnav split=train [count=N] [scenes=...]
# Every setting, with its default and what it means: rl.config.EpisodesConfig
# (generation.*: rl.tasks.GenerationConfig).
defaults:
  - episodes_schema
  - task: obsnav
  - _self_

hydra:
  run:
    dir: outputs/episodes/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false

# python -m collect scenes=kitchens [overrides]
# Random-policy transitions into Parquet (training) and MCAP (inspection) shards.
# Every setting, with its default and what it means: collect.config.CollectConfig
# (episode.*: collect.episode.EpisodeConfig; world.*: sim.config.WorldConfig).
defaults:
  - collect_schema
  - _self_

world:
  camera:
    resolution: ${resolution}

hydra:
  run:
    dir: outputs/collect/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/collect-multirun/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false

# python -m train_nie data=DIR [overrides]
# Supervised pretraining of the NIE's affine predictor on collected shards.
# Every setting, with its default and what it means: train_nie.config.TrainNIEConfig.
defaults:
  - train_nie_schema
  - _self_

hydra:
  run:
    dir: ${out}/hydra
  job:
    chdir: false

# python -m train_seg data=DIR [overrides]
# The learned segmenter (21 classes: background + 20 categories) used at test time.
# Every setting, with its default and what it means: train_seg.config.TrainSegConfig.
defaults:
  - train_seg_schema
  - _self_

hydra:
  run:
    dir: ${out}/hydra
  job:
    chdir: false

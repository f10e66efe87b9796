# python -m train_nie.eval checkpoint=FILE data=DIR
# Every setting, with its default and what it means: train_nie.config.EvalNIEConfig.
defaults:
  - eval_nie_schema
  - _self_

# python -m rl.eval run=runs/rl/obsnav-rgbd [split=test] [overrides]
# Every setting, with its default and what it means: rl.config.EvalConfig.
# task (conf/task) matters for run=random only: a trained run knows its task.
defaults:
  - rl_eval_schema
  - task: obsnav
  - _self_

hydra:
  run:
    dir: outputs/rl_eval/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false

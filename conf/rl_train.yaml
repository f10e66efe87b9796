# python -m rl.train [+nie=pretrained|scratch] [model=NAME] [task=obsnav|objplace] [overrides]
# Every setting, with its default and what it means: rl.config.TrainConfig (ppo.*: rl.ppo.PPOConfig,
# model.*: nie_models.zoo.ZooModel, world.*: sim.config.WorldConfig).
# task, model and ppo are config groups (conf/task, conf/model: the zoo, conf/ppo: default | paper);
# `nie` (conf/nie) is outside the defaults list: `+nie=...` adds it, and selects model=nie unless the
# command line names another.
defaults:
  - rl_train_schema
  - task: obsnav
  - model: rgbd
  - ppo: default
  - _self_

world:
  camera:
    resolution: ${resolution}

hydra:
  run:
    dir: outputs/rl/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false

# python -m rl.train [+nie=pretrained|scratch] [model=NAME] [task=obsnav|objplace] [overrides]
# `nie` is a config group outside the defaults list: `+nie=...` adds it.
task: obsnav
model: rgbd              # the zoo (python -m nie_models.zoo); +nie=... switches to the NIE policy
episodes: episodes/${task}/train.jsonl
resolution: 64
num_envs: 4
vector: async            # async: one process per env; sync: all in this process
total_steps: 20000
max_episode_steps: 500
seed: 0
device: cpu
torch_threads: null      # e.g. 1 when several runs share the cores
out: null                # default runs/rl/<task>-<model>[-nie-<pretrained|scratch>]
checkpoint_every: 20     # PPO updates between checkpoints (and at the end)
checkpoint_every_s: 60   # and at least this often in seconds (and after the first update)
resume: true             # continue from out/checkpoint.pt if it is there
progress: true
ppo:                     # the paper's hyperparameters (its 80 envs and 10M steps are overrides away)
  rollout: 30
  epochs: 3
  num_minibatches: 2     # groups of envs; sequences stay whole
  clip: 0.1
  value_coef: 0.5
  entropy_coef: 0.01
  lr: 0.0003             # decays linearly to 0
  gamma: 0.99
  gae_lambda: 0.95
  max_grad_norm: 0.5

hydra:
  run:
    dir: outputs/rl/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false

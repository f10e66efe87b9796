# The paper's scale, for GPUs: 10M env steps, 80 envs, 224 px, the paper's 10k / 2.5k episodes.
name: paper
task: obsnav
seeds: [0, 1, 2]
methods:
  rgbd: []
  rgbd_s: [model=rgbd_s]
  rgbd_k: [model=rgbd_k]
  cpca: [model=cpca]
  nie-scratch: [+nie=scratch]
  nie_no_vo-scratch: [model=nie_no_vo, +nie=scratch]
  nie_alpha1-scratch: [model=nie_alpha1, +nie=scratch]
  nie_alpha10-scratch: [model=nie_alpha10, +nie=scratch]
train: [episodes=episodes/obsnav/train.jsonl, total_steps=10000000, num_envs=80, resolution=224, device=cuda,
        progress=false]
eval: [episodes=episodes/obsnav/test.jsonl, count=2500, videos=3, device=cuda]
prepare:
  episodes/obsnav/train.jsonl:
    - [rl.episodes, task=obsnav, split=train, workers=16, progress=false]
  episodes/obsnav/test.jsonl:
    - [rl.episodes, task=obsnav, split=test, workers=16, progress=false]

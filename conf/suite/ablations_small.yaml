# The paper's other baseline and its ablations on the obsnav_small setting (same episodes and budget);
# PPO, RGB-D-S, RGB-D-K and the NIEs are in obsnav_small, and these runs are recorded beside them
# (results/obsnav_small/) so that one table compares them all.
name: ablations_small
task: obsnav
records_in: obsnav_small
seeds: [0, 1, 2]
methods:
  cpca: [model=cpca]                         # CPC|A
  nie_no_vo-scratch: [model=nie_no_vo, +nie=scratch]
  nie_alpha1-scratch: [model=nie_alpha1, +nie=scratch]
  nie_alpha10-scratch: [model=nie_alpha10, +nie=scratch]
train: [episodes=episodes/obsnav_small/train.jsonl, total_steps=30000, max_episode_steps=100, num_envs=4,
        vector=sync, torch_threads=1, progress=false]
eval: [episodes=episodes/obsnav_small/test.jsonl, count=250, max_episode_steps=100, videos=0, torch_threads=1]
prepare:
  episodes/obsnav_small/train.jsonl:
    - [rl.episodes, task=obsnav, split=train, scenes=bedrooms, count=200, generation.min_distance_m=1.0,
       generation.max_distance_m=3.0, out=episodes/obsnav_small, workers=2, progress=false]
  episodes/obsnav_small/test.jsonl:
    - [rl.episodes, task=obsnav, split=test, scenes=bedrooms, count=250, generation.min_distance_m=1.0,
       generation.max_distance_m=3.0, out=episodes/obsnav_small, workers=2, progress=false]

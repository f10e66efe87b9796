# ObsNav on bedrooms at a CPU-sized budget: 200 train episodes of the 20 train bedrooms,
# 250 test episodes of the 5 test bedrooms (unseen scenes, unseen variant 5), 30k env steps a run.
name: obsnav_small
task: obsnav
seeds: [0, 1, 2]
methods:
  rgbd: []                                   # PPO
  nie-pretrained: [+nie=pretrained, nie.checkpoint=checkpoints/nie/bedrooms_64.pt]   # NIE (pretrained, frozen)
  nie-scratch: [+nie=scratch]                # NIE (joint): the paper's method, L_PPO + 3 L_NIE
train: [episodes=episodes/obsnav_small/train.jsonl, total_steps=30000, max_episode_steps=100, num_envs=4,
        vector=sync, torch_threads=1, progress=false]
eval: [episodes=episodes/obsnav_small/test.jsonl, count=250, max_episode_steps=100, videos=0]
prepare:
  episodes/obsnav_small/train.jsonl:
    - [rl.episodes, task=obsnav, split=train, scenes=bedrooms, count=200, generation.min_distance_m=1.0,
       generation.max_distance_m=3.0, out=episodes/obsnav_small, workers=2, progress=false]
  episodes/obsnav_small/test.jsonl:
    - [rl.episodes, task=obsnav, split=test, scenes=bedrooms, count=250, generation.min_distance_m=1.0,
       generation.max_distance_m=3.0, out=episodes/obsnav_small, workers=2, progress=false]
  checkpoints/nie/bedrooms_64.pt:
    - [collect, --scenes, bedrooms, out=datasets/bedrooms_64, workers=2, progress=false]
    - [train_nie, data=datasets/bedrooms_64, export=checkpoints/nie/bedrooms_64.pt, trainer.enable_progress_bar=false]

# The budget ladder: ObsNav in bedrooms where agents learn. 2,000 train episodes of the
# 20 train bedrooms, obsnav_small's 250 test episodes of the 5 unseen test bedrooms (variant 5),
# the paper's PPO recipe (ppo=paper), 300k env steps a run, each tested at 30k, 100k and 150k too.
# 8 envs in one process and one torch thread a run: two runs side by side on 2 cores (jobs=2).
name: obsnav_ladder
task: obsnav
seeds: [0, 1, 2, 3, 4]
methods:
  rgbd: []                                   # PPO
  nie-scratch: [+nie=scratch]                # NIE (joint): the paper's method, L_PPO + 3 L_NIE
  nie-pretrained: [+nie=pretrained, nie.checkpoint=checkpoints/nie/bedrooms_64.pt]   # NIE (pretrained, frozen)
method_seeds: {nie-pretrained: [0, 1, 2]}
eval_at: [30000, 100000, 150000]
random_baseline: true
train: [episodes=episodes/obsnav_ladder/train.jsonl, ppo=paper, total_steps=300000, max_episode_steps=100,
        num_envs=8, vector=sync, torch_threads=1, progress=false, checkpoint_every_s=300]
eval: [episodes=episodes/obsnav_small/test.jsonl, count=250, max_episode_steps=100, videos=0, torch_threads=1]
learned_seg: []
prepare:
  episodes/obsnav_ladder/train.jsonl:
    - [rl.episodes, task=obsnav, split=train, scenes=bedrooms, count=2000, generation.min_distance_m=1.0,
       generation.max_distance_m=3.0, out=episodes/obsnav_ladder, workers=2, progress=false]
  episodes/obsnav_small/test.jsonl:
    - [rl.episodes, task=obsnav, split=test, scenes=bedrooms, count=250, generation.min_distance_m=1.0,
       generation.max_distance_m=3.0, out=episodes/obsnav_small, workers=2, progress=false]
  checkpoints/nie/bedrooms_64.pt:
    - [collect, scenes=bedrooms, out=datasets/bedrooms_64, workers=2, progress=false]
    - [train_nie, data=datasets/bedrooms_64, export=checkpoints/nie/bedrooms_64.pt, trainer.enable_progress_bar=false]

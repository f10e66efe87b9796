# Why the joint NIE trails PPO at 30k: the ladder's recipe (obsnav_ladder: 2,000 train
# episodes, ppo=paper, 8 envs) at 30k env steps, 3 seeds each. With the recipe's fixed lr horizon a
# 30k run is the first 30k of a ladder run, so PPO and the joint NIE here equal the ladder's 30k rung.
# Every run logs its gradient diagnostics at each update (diagnostics_every=1).
name: obsnav_diagnosis
task: obsnav
seeds: [0, 1, 2]
methods:
  rgbd: []                                                  # PPO
  nie-scratch: [+nie=scratch]                               # NIE (joint), as is
  nie-detached: [+nie=scratch, model=nie_detached]          # the summary detached before the GRU
  nie-own-encoder: [+nie=scratch, model=nie_own_encoder]    # the engine's own encoder
  # pretrained, frozen for the first third, then trained jointly
  nie-thawed: [+nie=thawed, nie.checkpoint=checkpoints/nie/bedrooms_64.pt, nie.unfreeze_at=10000]
labels:   # the zoo models' own names: each is a variant of the joint NIE
  nie-detached: NIE, summary detached
  nie-own-encoder: NIE, own encoder
random_baseline: false
train: [episodes=episodes/obsnav_ladder/train.jsonl, ppo=paper, total_steps=30000, max_episode_steps=100,
        num_envs=8, vector=sync, torch_threads=1, progress=false, diagnostics_every=1]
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

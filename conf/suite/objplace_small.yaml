# ObjPlace on bedrooms at a CPU-sized budget (object-target 2-3 m, at most 200 steps).
name: objplace_small
task: objplace
seeds: [0, 1, 2]
methods:
  rgbd: []
  nie-pretrained: [+nie=pretrained, nie.checkpoint=checkpoints/nie/bedrooms_64.pt]
  nie-scratch: [+nie=scratch]
train: [episodes=episodes/objplace_small/train.jsonl, total_steps=30000, max_episode_steps=200, num_envs=4,
        vector=sync, torch_threads=1, progress=false]
eval: [episodes=episodes/objplace_small/test.jsonl, count=250, max_episode_steps=200, videos=0, torch_threads=1]
prepare:
  episodes/objplace_small/train.jsonl:
    - [rl.episodes, task=objplace, split=train, scenes=bedrooms, count=200, generation.min_distance_m=2.0,
       generation.max_distance_m=3.0, out=episodes/objplace_small, workers=2, progress=false]
  episodes/objplace_small/test.jsonl:
    - [rl.episodes, task=objplace, split=test, scenes=bedrooms, count=250, generation.min_distance_m=2.0,
       generation.max_distance_m=3.0, out=episodes/objplace_small, workers=2, progress=false]
  checkpoints/nie/bedrooms_64.pt:
    - [collect, --scenes, bedrooms, out=datasets/bedrooms_64, workers=2, progress=false]
    - [train_nie, data=datasets/bedrooms_64, export=checkpoints/nie/bedrooms_64.pt, trainer.enable_progress_bar=false]

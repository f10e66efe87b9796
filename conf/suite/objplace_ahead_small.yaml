# ObjPlace, the rung below objplace_small: the same episodes' recipe, but the target always lies straight on
# past the object, where one PushAhead from the start leaves it (generation.target_push_actions=[PushAhead]):
# every episode is solved by PushAhead, then End, and the agent need not tell directions apart, only push
# and stop. It shows what the learner does when choosing a push is taken out; objplace_small puts it back.
name: objplace_ahead_small
task: objplace
seeds: [0, 1, 2]
methods:
  rgbd: []                                   # PPO
  nie-scratch: [+nie=scratch]                # NIE (joint): the paper's method
  nie-pretrained: [+nie=pretrained, nie.checkpoint=checkpoints/nie/bedrooms_64.pt]
random_baseline: true
train: [episodes=episodes/objplace_ahead_small/train.jsonl, total_steps=30000, max_episode_steps=100, num_envs=4,
        vector=sync, torch_threads=1, progress=false]
eval: [episodes=episodes/objplace_ahead_small/test.jsonl, count=250, max_episode_steps=100, videos=0, torch_threads=1]
prepare:
  episodes/objplace_ahead_small/train.jsonl:
    - [rl.episodes, task=objplace, split=train, scenes=bedrooms, count=200, generation.min_distance_m=0.3,
       generation.max_distance_m=1.0, generation.distractors_in_way=0,
       generation.agent_max_distance_m=1.0, generation.target_pushes=1,
       "generation.target_push_actions=[PushAhead]", out=episodes/objplace_ahead_small, workers=2, progress=false]
  episodes/objplace_ahead_small/test.jsonl:
    - [rl.episodes, task=objplace, split=test, scenes=bedrooms, count=250, generation.min_distance_m=0.3,
       generation.max_distance_m=1.0, generation.distractors_in_way=0,
       generation.agent_max_distance_m=1.0, generation.target_pushes=1,
       "generation.target_push_actions=[PushAhead]", out=episodes/objplace_ahead_small, workers=2, progress=false]
  checkpoints/nie/bedrooms_64.pt:
    - [collect, scenes=bedrooms, out=datasets/bedrooms_64, workers=2, progress=false]
    - [train_nie, data=datasets/bedrooms_64, export=checkpoints/nie/bedrooms_64.pt, trainer.enable_progress_bar=false]

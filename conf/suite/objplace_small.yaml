# ObjPlace on bedrooms at a CPU-sized budget: the first rung of a curriculum, not the paper's setting.
# The object starts within 1 m of the agent, which faces it (the paper's: anywhere in the room), and its
# target is where one push from the start, simulated when the episode is made, leaves it: 0.3-1.0 m away
# (the paper's and `rl.episodes`' default: any point at least 2 m away). So every episode is solvable in
# two actions (the right push, then End). Episodes last at most 100 steps; the room holds 3 distractors
# (other movable objects) anywhere, none put in the way. The random policy is tested on the same
# episodes: its rows say what "learnt" has to clear.
# History (records at 00ff56e, since replaced): with the target any free point 0.5-1.0 m from the object
# and the agent not facing it, PPO and the joint NIE (3 seeds each) learnt to End at once, below random.
name: objplace_small
task: objplace
seeds: [0, 1, 2]
methods:
  rgbd: []                                   # PPO
  nie-scratch: [+nie=scratch]                # NIE (joint): the paper's method
  nie-pretrained: [+nie=pretrained, nie.checkpoint=checkpoints/nie/bedrooms_64.pt]
random_baseline: true
train: [episodes=episodes/objplace_small/train.jsonl, total_steps=30000, max_episode_steps=100, num_envs=4,
        vector=sync, torch_threads=1, progress=false]
eval: [episodes=episodes/objplace_small/test.jsonl, count=250, max_episode_steps=100, videos=0, torch_threads=1]
prepare:
  episodes/objplace_small/train.jsonl:
    - [rl.episodes, task=objplace, split=train, scenes=bedrooms, count=200, generation.min_distance_m=0.3,
       generation.max_distance_m=1.0, generation.distractors_in_way=0,
       generation.agent_max_distance_m=1.0, generation.target_pushes=1, out=episodes/objplace_small, workers=2, progress=false]
  episodes/objplace_small/test.jsonl:
    - [rl.episodes, task=objplace, split=test, scenes=bedrooms, count=250, generation.min_distance_m=0.3,
       generation.max_distance_m=1.0, generation.distractors_in_way=0,
       generation.agent_max_distance_m=1.0, generation.target_pushes=1, out=episodes/objplace_small, workers=2, progress=false]
  checkpoints/nie/bedrooms_64.pt:
    - [collect, scenes=bedrooms, out=datasets/bedrooms_64, workers=2, progress=false]
    - [train_nie, data=datasets/bedrooms_64, export=checkpoints/nie/bedrooms_64.pt, trainer.enable_progress_bar=false]

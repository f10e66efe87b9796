# A pilot on the ladder: PPO with a cost on a failed End (task.rewards.failed_end: an End
# away from the target; the paper has no such term), against the early-End collapse (the ladder's PPO
# seed 1 ended every episode within a few steps until 110k). Everything else is obsnav_ladder's: its
# episodes, recipe, budget and rungs, so the runs join its records (records_in) and its table compares
# them with PPO's 5 seeds, rung by rung.
# A cost of 1 (as much as 100 steps of the step penalty) traded that collapse for the other: seed 0
# never learnt to call End (1.2 % test SR at 300k, episodes at the step limit): a failed End cost
# more than walking to the step limit. A cost of 0.1 (ten steps' penalty) is the next pilot: ending
# at once no longer pays, trying End near the target still does.
name: obsnav_ladder_failed_end
records_in: obsnav_ladder
task: obsnav
seeds: [0, 1, 2]
methods:
  rgbd-failed-end: [task.rewards.failed_end=-1.0]       # PPO (failed-end)
  rgbd-failed-end-0.1: [task.rewards.failed_end=-0.1]   # PPO (failed-end-0.1)
labels:   # one row each beside the ladder's PPO
  rgbd-failed-end: PPO (failed-end)
  rgbd-failed-end-0.1: PPO (failed-end-0.1)
eval_at: [30000, 100000, 150000]
random_baseline: false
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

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
method_seeds: {nie-pretrained: [0, 1, 2], planner-ego: [0], planner-nie: [0], planner-nie-ego-exact: [0],
               planner-nie-no-vo: [0], planner-pybullet: [0]}
labels: {planner-nie: "Planner (NIE)", planner-nie-ego-exact: "Planner (NIE, ego-exact)",
         planner-nie-no-vo: "Planner (NIE w/o VO)", planner-pybullet: "Planner (pybullet world: the ceiling)"}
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
  checkpoints/nie/ego_exact.pt:
    - [train_nie, data=datasets/bedrooms_64, nie.ego_exact=true, export=checkpoints/nie/ego_exact.pt,
       trainer.enable_progress_bar=false]
  checkpoints/nie/no_visual.pt:   # the dynamics benchmark's nie_no_vo run (python -m train_nie.benchmark), exported
    - [train_nie, data=datasets/bedrooms_64, nie.use_visual=false, out=runs/dynamics/bedrooms_64/nie_no_vo,
       export=checkpoints/nie/no_visual.pt, trainer.enable_progress_bar=false]
# no policy at all: search over a dynamics model (rl.planner) for the agent's way to the goal, the objects
# the model predicts as obstacles; one seed of CEM draws, 32 sequences x 2 iterations a step, on the first
# 100 test episodes; the pybullet copy of the world (about 0.7 s of CPU a step) on the first 20
planners:
  planner-ego: [planner.model=ego, planner.samples=32, planner.iterations=2, count=100]
  planner-nie: [planner.model=engine, planner.engine=checkpoints/nie/bedrooms_64.pt, planner.samples=32,
                planner.iterations=2, count=100]
  planner-nie-ego-exact: [planner.model=engine, planner.engine=checkpoints/nie/ego_exact.pt, planner.samples=32,
                          planner.iterations=2, count=100]
  planner-nie-no-vo: [planner.model=engine, planner.engine=checkpoints/nie/no_visual.pt, planner.samples=32,
                      planner.iterations=2, count=100]
  planner-pybullet: [planner.model=pybullet, planner.samples=32, planner.iterations=2, count=20]

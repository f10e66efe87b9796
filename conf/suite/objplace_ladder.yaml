# The ObjPlace ladder: objplace_small's setting at the ObsNav ladder's budget and
# recipe. The object starts within 1 m of the agent, which faces it; its target is where one push from
# the start leaves it (0.3-1.0 m away); 3 distractors, none in the way; 100 steps an episode (see
# objplace_small.yaml). 2,000 train episodes of the 20 train bedrooms, objplace_small's 250 test
# episodes of the 5 unseen test bedrooms, the paper's PPO recipe (ppo=paper), 300k env steps a run,
# each tested at 30k, 100k and 150k too. PPO and the frozen pretrained NIE, 3 seeds; the random
# policy beside them. If nothing learns which push, the next step is the curriculum of item 6
# (rl.train init_from= a policy trained on objplace_ahead_small).
# 8 envs in one process and one torch thread a run: two runs side by side on 2 cores (jobs=2).
name: objplace_ladder
task: objplace
seeds: [0, 1, 2]
methods:
  rgbd: []                                   # PPO
  nie-pretrained: [+nie=pretrained, nie.checkpoint=checkpoints/nie/bedrooms_64.pt]   # NIE (pretrained, frozen)
eval_at: [30000, 100000, 150000]
random_baseline: true
labels: {planner-nie: "Planner (NIE)", planner-nie-ego-exact: "Planner (NIE, ego-exact)",
         planner-nie-no-vo: "Planner (NIE w/o VO)",
         planner-pybullet: "Planner (pybullet world: the ceiling)"}
method_seeds: {planner-ego: [0], planner-nie: [0], planner-nie-ego-exact: [0], planner-nie-no-vo: [0],
               planner-pybullet: [0]}
# Its records predate the End term that ppo=paper now holds on ObjPlace: ppo.end_imitation=0 keeps them its runs.
train: [episodes=episodes/objplace_ladder/train.jsonl, ppo=paper, ppo.end_imitation=0, total_steps=300000, max_episode_steps=100,
        num_envs=8, vector=sync, torch_threads=1, progress=false, checkpoint_every_s=300]
eval: [episodes=episodes/objplace_small/test.jsonl, count=250, max_episode_steps=100, videos=0, torch_threads=1]
learned_seg: []
prepare:
  episodes/objplace_ladder/train.jsonl:
    - [rl.episodes, task=objplace, split=train, scenes=bedrooms, count=2000, generation.min_distance_m=0.3,
       generation.max_distance_m=1.0, generation.distractors_in_way=0,
       generation.agent_max_distance_m=1.0, generation.target_pushes=1, out=episodes/objplace_ladder, workers=2, progress=false]
  episodes/objplace_small/test.jsonl:
    - [rl.episodes, task=objplace, split=test, scenes=bedrooms, count=250, generation.min_distance_m=0.3,
       generation.max_distance_m=1.0, generation.distractors_in_way=0,
       generation.agent_max_distance_m=1.0, generation.target_pushes=1, out=episodes/objplace_small, workers=2, progress=false]
  checkpoints/nie/bedrooms_64.pt:
    - [collect, scenes=bedrooms, out=datasets/bedrooms_64, workers=2, progress=false]
    - [train_nie, data=datasets/bedrooms_64, export=checkpoints/nie/bedrooms_64.pt, trainer.enable_progress_bar=false]
# no policy at all: search over a dynamics model (rl.planner), one seed of CEM draws at the D2 planners'
# settings (32 sequences x 2 iterations a step), on all 250 test episodes (they are a few steps long);
# the pybullet copy of the world (about 0.7 s of CPU a step) on the first 50
planners:
  planner-ego: [planner.model=ego, planner.samples=32, planner.iterations=2]
  planner-nie: [planner.model=engine, planner.engine=checkpoints/nie/bedrooms_64.pt, planner.samples=32,
                planner.iterations=2]
  planner-nie-ego-exact: [planner.model=engine, planner.engine=checkpoints/nie/ego_exact.pt, planner.samples=32,
                          planner.iterations=2]
  planner-nie-no-vo: [planner.model=engine, planner.engine=checkpoints/nie/no_visual.pt, planner.samples=32,
                      planner.iterations=2]
  planner-pybullet: [planner.model=pybullet, planner.samples=32, planner.iterations=2, count=50]

# ObjPlace at difficulty D2, the middle rung of the ObjPlace difficulty ladder (D1: objplace_ladder,
# one push; D3: objplace_d3, the paper's setting). The object starts within 1 m of the agent, which
# faces it; the target is where 3 simulated pushes from the start leave it (never one undoing the last),
# 0.8-1.5 m from the object; 3 distractors, none in the way; 200 steps an episode. 2,000 train episodes
# of the 20 train bedrooms, 250 test episodes of the 5 unseen test bedrooms (unseen variant too), the
# paper's PPO recipe (ppo=paper: on ObjPlace it holds the End term, ppo.end_imitation=1), 300k env
# steps a run, tested at 100k too. PPO with and without the End term, the frozen pretrained NIE and
# the joint NIE; the random policy beside them, the privileged pusher (bench/objplace_pusher.py) in
# results/objplace_d2/scripted.json.
# 8 envs in one process and one torch thread a run: two runs side by side on 2 cores (jobs=2).
name: objplace_d2
task: objplace
seeds: [0, 1, 2]
methods:
  rgbd: []                                                 # PPO (with the End term: ppo=paper's on ObjPlace)
  rgbd-no-end: [ppo.end_imitation=0]                       # PPO without the End term
  nie-pretrained: [+nie=pretrained, nie.checkpoint=checkpoints/nie/bedrooms_64.pt]   # NIE (pretrained, frozen)
  nie-scratch: [+nie=scratch]                              # NIE (joint)
method_seeds: {rgbd-no-end: [0], planner-ego: [0], planner-nie: [0], planner-nie-ego-exact: [0], planner-nie-no-vo: [0],
               planner-pybullet: [0]}
labels: {rgbd: PPO (End term), rgbd-no-end: PPO (no End term), nie-pretrained: "NIE (pretrained, frozen; End term)",
         nie-scratch: "NIE (joint; End term)", planner-nie: "Planner (NIE)",
         planner-nie-ego-exact: "Planner (NIE, ego-exact)",
         planner-nie-no-vo: "Planner (NIE w/o VO)", planner-pybullet: "Planner (pybullet world: the ceiling)"}
eval_at: [100000]
random_baseline: true
train: [episodes=episodes/objplace_d2/train.jsonl, ppo=paper, total_steps=300000, max_episode_steps=200,
        num_envs=8, vector=sync, torch_threads=1, progress=false, checkpoint_every_s=300]
eval: [episodes=episodes/objplace_d2/test.jsonl, count=250, max_episode_steps=200, videos=0, torch_threads=1]
learned_seg: []
prepare:
  episodes/objplace_d2/train.jsonl:
    - [rl.episodes, task=objplace, split=train, scenes=bedrooms, count=2000, generation.min_distance_m=0.8,
       generation.max_distance_m=1.5, generation.distractors_in_way=0, generation.agent_max_distance_m=1.0,
       generation.target_pushes=3, out=episodes/objplace_d2, workers=2, progress=false]
  episodes/objplace_d2/test.jsonl:
    - [rl.episodes, task=objplace, split=test, scenes=bedrooms, count=250, generation.min_distance_m=0.8,
       generation.max_distance_m=1.5, generation.distractors_in_way=0, generation.agent_max_distance_m=1.0,
       generation.target_pushes=3, out=episodes/objplace_d2, workers=2, progress=false]
  checkpoints/nie/bedrooms_64.pt:
    - [collect, scenes=bedrooms, out=datasets/bedrooms_64, workers=2, progress=false]
    - [train_nie, data=datasets/bedrooms_64, export=checkpoints/nie/bedrooms_64.pt, trainer.enable_progress_bar=false]
# no policy at all: search over a dynamics model (rl.planner, rl.eval run=planner), one seed of CEM draws,
# 32 sequences x 2 iterations a step (bench/planner.py: under 100 ms a step on one core for the learnt
# engines), on all 250 test episodes (the NIE and ego-motion only) or the first 100 (the other engines);
# the pybullet copy of the world (the ceiling, about 0.7 s of CPU a step) on the first 20 only: an
# anecdote of the ceiling, as much as one session's cores allowed
planners:
  planner-ego: [planner.model=ego, planner.samples=32, planner.iterations=2, count=250]
  planner-nie: [planner.model=engine, planner.engine=checkpoints/nie/bedrooms_64.pt, planner.samples=32,
                planner.iterations=2, count=250]
  planner-nie-ego-exact: [planner.model=engine, planner.engine=checkpoints/nie/ego_exact.pt, planner.samples=32,
                          planner.iterations=2, count=100]
  planner-nie-no-vo: [planner.model=engine, planner.engine=checkpoints/nie/no_visual.pt, planner.samples=32,
                      planner.iterations=2, count=100]
  planner-pybullet: [planner.model=pybullet, planner.samples=32, planner.iterations=2, count=20]

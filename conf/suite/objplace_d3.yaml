# ObjPlace at difficulty D3, the paper's setting (the top rung of the ObjPlace difficulty ladder): the
# object anywhere in the room, its target 2-6 m away, 3 distractors, 1 of them on the object's way,
# 500 steps an episode. The target is where pushes the agent can make leave the object on the way to a
# point drawn 2-6 m away (generation.reachable_target, the default: a target some push sequence is
# known to reach). 2,000 train episodes of the 20 train bedrooms, 250 test episodes of the 5 unseen
# test bedrooms, the paper's PPO recipe (ppo=paper, with the End term on ObjPlace), 300k env steps a
# run, tested at 100k too. PPO from scratch, and the curriculum: PPO from objplace_d2's PPO policy of
# the same seed (init_from; run `python -m rl.suite suite=objplace_d2 only=rgbd` first), and the frozen NIE
# from objplace_d2's frozen-NIE policy the same way (`only=nie-pretrained` there first). The privileged
# pusher's record is results/objplace_d3/scripted.json.
name: objplace_d3
task: objplace
seeds: [0, 1, 2]
methods:
  rgbd: []                                                 # PPO (with the End term)
  rgbd-from-d2: ['init_from=runs/suites/objplace_d2/rgbd/seed\${seed}/policy.pt']   # PPO, curriculum from D2
  nie-pretrained: [+nie=pretrained, nie.checkpoint=checkpoints/nie/bedrooms_64.pt]   # NIE (pretrained, frozen)
  nie-scratch: [+nie=scratch]                              # NIE (joint)
  nie-pretrained-from-d2: [+nie=pretrained, nie.checkpoint=checkpoints/nie/bedrooms_64.pt,
                           'init_from=runs/suites/objplace_d2/nie-pretrained/seed\${seed}/policy.pt']   # curriculum
labels: {rgbd: PPO (End term), rgbd-from-d2: "PPO (End term; from the D2 policy)",
         nie-pretrained: "NIE (pretrained, frozen; End term)", nie-scratch: "NIE (joint; End term)",
         nie-pretrained-from-d2: "NIE (pretrained, frozen; End term; from the D2 policy)",
         planner-nie: "Planner (NIE)", planner-nie-ego-exact: "Planner (NIE, ego-exact)"}
method_seeds: {planner-nie: [0], planner-nie-ego-exact: [0]}
eval_at: [100000]
random_baseline: true
train: [episodes=episodes/objplace_d3/train.jsonl, ppo=paper, total_steps=300000, max_episode_steps=500,
        num_envs=8, vector=sync, torch_threads=1, progress=false, checkpoint_every_s=300]
eval: [episodes=episodes/objplace_d3/test.jsonl, count=250, max_episode_steps=500, videos=0, torch_threads=1]
learned_seg: []
prepare:
  episodes/objplace_d3/train.jsonl:
    - [rl.episodes, task=objplace, split=train, scenes=bedrooms, count=2000, out=episodes/objplace_d3, workers=2,
       progress=false]
  episodes/objplace_d3/test.jsonl:
    - [rl.episodes, task=objplace, split=test, scenes=bedrooms, count=250, out=episodes/objplace_d3, workers=2,
       progress=false]
  checkpoints/nie/bedrooms_64.pt:
    - [collect, scenes=bedrooms, out=datasets/bedrooms_64, workers=2, progress=false]
    - [train_nie, data=datasets/bedrooms_64, export=checkpoints/nie/bedrooms_64.pt, trainer.enable_progress_bar=false]
# no policy at all (rl.planner) at the D2 planners' settings; 500-step episodes make them costly here
# (the NIE planner about 8 s an episode on one core), so the NIE planner on all 250 test episodes and
# the ego-exact one (about 50 s an episode) on the first 20 only (an anecdote), as much as the sessions'
# cores allowed
planners:
  planner-nie-ego-exact: [planner.model=engine, planner.engine=checkpoints/nie/ego_exact.pt, planner.samples=32,
                          planner.iterations=2, count=20]
  planner-nie: [planner.model=engine, planner.engine=checkpoints/nie/bedrooms_64.pt, planner.samples=32,
                planner.iterations=2, count=250]

# ObsNav on bedrooms at a CPU-sized budget: 200 train episodes of the 20 train bedrooms,
# 250 test episodes of the 5 test bedrooms (unseen scenes, unseen variant 5), 30k env steps a run.
# PPO, both NIE variants and the two baselines that also see masks; those four are tested with the
# learned segmenter's masks too.
name: obsnav_small
task: obsnav
seeds: [0, 1, 2, 3, 4]
methods:
  rgbd: []                                   # PPO
  nie-pretrained: [+nie=pretrained, nie.checkpoint=checkpoints/nie/bedrooms_64.pt]   # NIE (pretrained, frozen)
  nie-finetuned: [+nie=finetuned, nie.checkpoint=checkpoints/nie/bedrooms_64.pt]     # NIE (pretrained, fine-tuned)
  nie-scratch: [+nie=scratch]                # NIE (joint): the paper's method, L_PPO + 3 L_NIE
  rgbd_s: [model=rgbd_s]                     # RGB-D-S: a segmentation stream beside RGB-D
  rgbd_k: [model=rgbd_k]                     # RGB-D-K: the NIE network trained by PPO alone
  # the dynamics benchmark's SE(3) pose engine (results/dynamics_bedrooms_64) in place of the affine one
  nie-pretrained-rigid: [+nie=pretrained, nie.checkpoint=checkpoints/nie/bedrooms_64_rigid.pt]
# the baselines and the engine comparison: 3 seeds (the fewest a verdict is given on)
method_seeds: {rgbd_s: [0, 1, 2], rgbd_k: [0, 1, 2], nie-pretrained-rigid: [0, 1, 2]}
# its records predate the engine's name in records (their config names the zoo's affine one)
labels: {nie-pretrained-rigid: "NIE (pretrained, frozen; rigid engine)"}
train: [episodes=episodes/obsnav_small/train.jsonl, total_steps=30000, max_episode_steps=100, num_envs=4,
        vector=sync, torch_threads=1, progress=false]
eval: [episodes=episodes/obsnav_small/test.jsonl, count=250, max_episode_steps=100, videos=0, torch_threads=1]
# trained on the simulator's masks, these are also tested on the learned segmenter's (results/segmenter)
learned_seg: [nie-pretrained, nie-scratch, rgbd_s, rgbd_k]
segmenter: checkpoints/seg/segmenter.pt
prepare:
  episodes/obsnav_small/train.jsonl:
    - [rl.episodes, task=obsnav, split=train, scenes=bedrooms, count=200, generation.min_distance_m=1.0,
       generation.max_distance_m=3.0, out=episodes/obsnav_small, workers=2, progress=false]
  episodes/obsnav_small/test.jsonl:
    - [rl.episodes, task=obsnav, split=test, scenes=bedrooms, count=250, generation.min_distance_m=1.0,
       generation.max_distance_m=3.0, out=episodes/obsnav_small, workers=2, progress=false]
  checkpoints/nie/bedrooms_64.pt:
    - [collect, scenes=bedrooms, out=datasets/bedrooms_64, workers=2, progress=false]
    - [train_nie, data=datasets/bedrooms_64, export=checkpoints/nie/bedrooms_64.pt, trainer.enable_progress_bar=false]
  checkpoints/nie/bedrooms_64_rigid.pt:  # as train_nie.benchmark trains its "rigid" model
    - [collect, scenes=bedrooms, out=datasets/bedrooms_64, workers=2, progress=false]
    - [train_nie, data=datasets/bedrooms_64, nie.predictor=rigid, nie.use_visual=false,
       out=runs/train_nie/bedrooms_64_rigid, export=checkpoints/nie/bedrooms_64_rigid.pt,
       trainer.enable_progress_bar=false]
  checkpoints/seg/segmenter.pt:  # results/segmenter/README.md (which trained 3 epochs, then resumed to 6)
    - [collect, scenes=all, episodes_per_scene=2, resolution=64, out=datasets/seg_all_64, workers=2, progress=false]
    - [train_seg, data=datasets/seg_all_64, out=runs/train_seg/seg_all_64_rgbd, max_epochs=6, torch_threads=1,
       trainer.enable_progress_bar=false]

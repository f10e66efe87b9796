# python -m train_nie data=DIR [overrides]
# Supervised pretraining of the NIE's affine predictor on collected shards.
data: datasets/kitchens   # a dataset directory made by `python -m collect`
out: runs/train_nie/${basename:${data}}
export: checkpoints/nie/pretrained.pt   # where rl's +nie=pretrained loads the engine from
seed: 0
batch_size: 64
num_workers: 0            # decode in the training process: on 2 cores, worker processes slow torch's threads more than decoding costs
max_epochs: 8
max_objects: 16
lr: 0.001
weight_decay: 0.0
nie:
  use_visual: true        # false: the paper's "NIE w/o VO" ablation
  embed_dim: 64
  hidden_dim: 64
  state_dim: 64
  summary_dim: 64
  heads: 4
trainer:                  # passed to lightning.Trainer; multi-GPU / multi-node by config alone
  accelerator: auto
  devices: 1
  num_nodes: 1
  strategy: auto          # e.g. ddp
  precision: 32-true
  log_every_n_steps: 10
  enable_progress_bar: true
  gradient_clip_val: 1.0
  limit_train_batches: 1.0
  limit_val_batches: 1.0
plots:
  samples: 6              # test transitions drawn with true and predicted keypoints

hydra:
  run:
    dir: ${out}/hydra
  job:
    chdir: false

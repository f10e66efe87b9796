data: datasets/all_64
out: runs/train_nie/${slug:${data}}
export: checkpoints/nie/pretrained.pt
seed: 0
batch_size: 64
num_workers: 2
max_epochs: 8
max_objects: 16
lr: 0.001
weight_decay: 0.0
nie:
  use_visual: true
  embed_dim: 64
  hidden_dim: 64
  state_dim: 64
  summary_dim: 64
  heads: 4
trainer:
  accelerator: auto
  devices: 1
  num_nodes: 1
  strategy: auto
  precision: 32-true
  log_every_n_steps: 10
  enable_progress_bar: false
  gradient_clip_val: 1.0
  limit_train_batches: 1.0
  limit_val_batches: 1.0
plots:
  samples: 6

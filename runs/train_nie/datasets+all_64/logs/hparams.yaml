resolution: 64
nie:
  use_visual: true
  embed_dim: 64
  hidden_dim: 64
  state_dim: 64
  summary_dim: 64
  heads: 4
lr: 0.001
weight_decay: 0.0

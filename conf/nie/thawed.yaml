# @package _global_
# +nie=thawed: the pretrained engine, frozen until nie.unfreeze_at env steps, then trained jointly with
# L_PPO + alpha * L_NIE (alpha: model.nie_alpha). It selects model=nie unless another NIE model is named.
defaults:
  - override /model: nie
nie:
  name: thawed
  label: pretrained, frozen then joint   # the report's tables: "NIE (pretrained, frozen then joint)"
  checkpoint: checkpoints/nie/pretrained.pt
  freeze: true
  unfreeze_at: 10000     # the first third of a 30k-step run

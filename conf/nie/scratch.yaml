# @package _global_
# +nie=scratch: the paper's joint training from scratch, L_PPO + alpha * L_NIE (alpha: model.nie_alpha).
# It selects model=nie unless the command line names another NIE model (model=nie_alpha10 ...).
defaults:
  - override /model: nie
nie:
  name: scratch
  label: joint           # the report's tables: "NIE (joint)", the paper's method as DESIGN.md names it
  checkpoint: null
  freeze: false

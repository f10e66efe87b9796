# @package _global_
# +nie=pretrained: the engine pretrained by `python -m train_nie`, frozen by default.
# It selects model=nie unless the command line names another NIE model (model=nie_alpha10 ...).
# No alpha here: the weight of L_NIE (when fine-tuned) is the model's, model.nie_alpha.
defaults:
  - override /model: nie
nie:
  name: pretrained
  label: pretrained      # rl.report's tables: "NIE (pretrained)"
  checkpoint: checkpoints/nie/pretrained.pt
  freeze: true           # false: fine-tune it jointly with L_PPO + alpha * L_NIE

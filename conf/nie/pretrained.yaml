# @package _global_
# +nie=pretrained: the engine pretrained by `python -m train_nie`, frozen (+nie=finetuned trains it on).
# It selects model=nie unless the command line names another NIE model (model=nie_alpha10 ...).
# No alpha here: the weight of L_NIE (when fine-tuned) is the model's, model.nie_alpha.
defaults:
  - override /model: nie
nie:
  name: pretrained
  label: pretrained, frozen   # the report's tables: "NIE (pretrained, frozen)", as DESIGN.md names it
  checkpoint: checkpoints/nie/pretrained.pt
  freeze: true           # +nie=finetuned: the same engine, fine-tuned with L_PPO + alpha * L_NIE

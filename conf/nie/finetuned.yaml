# @package _global_
# +nie=finetuned: the engine pretrained by `python -m train_nie`, fine-tuned jointly with
# L_PPO + alpha * L_NIE (alpha: model.nie_alpha). It selects model=nie unless another NIE model is named.
defaults:
  - override /model: nie
nie:
  name: finetuned
  label: pretrained, fine-tuned   # the report's tables: "NIE (pretrained, fine-tuned)"
  checkpoint: checkpoints/nie/pretrained.pt
  freeze: false

# @package _global_
# +nie=ego_exact: the ego-exact engine (`python -m train_nie nie.ego_exact=true`, or the dynamics benchmark's
# ego_exact: runs/dynamics/<dataset>/ego_exact/nie.pt), frozen; its camera's motion is computed from the
# camera pose the env sends. It selects model=nie unless the command line names another NIE model.
defaults:
  - override /model: nie
nie:
  name: ego_exact
  label: ego-exact, pretrained, frozen   # the report's tables: "NIE (ego-exact, pretrained, frozen)"
  checkpoint: checkpoints/nie/ego_exact.pt
  freeze: true

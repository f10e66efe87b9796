# +nie=pretrained: the engine pretrained by `python -m train_nie`, frozen by default.
name: pretrained
checkpoint: checkpoints/nie/pretrained.pt
freeze: true     # false: fine-tune it jointly with L_PPO + alpha * L_NIE
alpha: 3.0

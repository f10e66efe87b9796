# +nie=scratch: the paper's joint training from scratch, L_PPO + alpha * L_NIE.
name: scratch
checkpoint: null
freeze: false
alpha: 3.0

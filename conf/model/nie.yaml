name: nie
label: NIE
about: "NIE: the paper's model, L_PPO + alpha * L_NIE, alpha = 3"
row: 5
nie: true
nie_alpha: 3.0

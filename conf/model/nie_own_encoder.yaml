name: nie_own_encoder
label: NIE, own encoder
about: "NIE whose engine has a visual encoder of its own: L_NIE never reaches the policy's encoder"
row: 10
nie: true
nie_alpha: 3.0
nie_separate_encoder: true

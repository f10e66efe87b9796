name: nie_alpha1
label: NIE 1xL
about: "NIE 1xL: alpha = 1"
row: 7
nie: true
nie_alpha: 1.0

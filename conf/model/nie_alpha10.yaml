name: nie_alpha10
label: NIE 10xL
about: "NIE 10xL: alpha = 10"
row: 8
nie: true
nie_alpha: 10.0

name: nie_no_vo
label: NIE w/o VO
about: "NIE w/o VO: the NIE without the visual feature in its affine predictor"
row: 6
nie: true
nie_alpha: 3.0
nie_config:
  use_visual: false

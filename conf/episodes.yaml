# python -m rl.episodes task=obsnav split=train [count=N] [scenes=...]
task: obsnav             # obsnav | objplace
split: train             # train | val | test: scenes (and object variants) of that split
scenes: all              # scene names or groups, as for collect; only the split's scenes are used
count: ${paper_count:${split}}   # the paper's 10k / 2.5k / 2.5k unless overridden
seed: 0
out: episodes/${task}
resolution: 64           # rendering for the solvability search only
generation:
  min_distance_m: 2.0
  max_distance_m: 6.0
  max_obstacles: 6
  search_depth: 2
  search_cells: 6
  tries: 40
progress: true
workers: 1              # processes; the output does not depend on it

hydra:
  run:
    dir: outputs/episodes/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false

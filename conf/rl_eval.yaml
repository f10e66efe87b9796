# python -m rl.eval run=runs/rl/obsnav-rgbd [split=test] [overrides]
run: null                # a directory written by rl.train (holds policy.pt), or "random"
task: obsnav             # for run=random only (a trained run knows its task)
resolution: 64           # for run=random only
out: null                # for run=random only: where to write (default runs/rl/<task>-random)
split: test              # the test split by default (not val)
episodes: null           # default episodes/<task>/<split>.jsonl
count: 100               # at most this many episodes (in file order)
videos: 3                # mp4s of the first episodes: agent view beside the top-down trajectory
greedy: false            # true: argmax actions; false: sample (seeded)
seed: 0
max_episode_steps: 500

hydra:
  run:
    dir: outputs/rl_eval/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false

# python -m rl.suite suite=<name> [jobs=2] [only=method[/seed]] [launcher=threads|local|slurm]
# Every setting, with its default and what it means: rl.config.SuiteConfig (launcher.*: LauncherConfig);
# the suites: conf/suite/; the launchers: conf/launcher/.
defaults:
  - rl_suite_schema
  - suite: obsnav_small
  - launcher: threads
  - _self_

hydra:
  run:
    dir: outputs/rl_suite/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/rl_suite-multirun/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false

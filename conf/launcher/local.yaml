# launcher=local: each cell a job of submitit's local executor on this machine, `jobs` at a time;
# rl.suite waits for them. A job past launcher.time_min checkpoints and starts again (rl.launcher).
name: local

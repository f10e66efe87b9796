"""What the Lightning trainers (``train_nie``, ``train_seg``) share: runs that resume exactly.

``training.run_folder``: the folder a run owns and resumes; ``training.trainer``: the Lightning
trainer and its defaults; ``training.resume``: atomic checkpoints, a damaged ``last.ckpt`` refused in one
line, and a ``logs/metrics.csv`` that holds every step exactly once across kills.
"""

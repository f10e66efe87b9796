# launcher=slurm: the cells as one Slurm job array, `jobs` tasks at a time (--array=0-N%jobs), with
# launcher.partition, time_min, cpus_per_task, mem_gb, sbatch and setup (rl.launcher). A task near its
# time limit checkpoints and requeues itself; its next start resumes the run exactly.
name: slurm

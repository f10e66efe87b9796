"""Where ``rl.suite``'s cells run as jobs: submitit's local executor or Slurm (``launcher.name``).

Each (method, seed) cell of a suite is one submitit job (``rl.suite.CellJob``): it trains,
evaluates and records that run. This module makes the executors from the ``launcher.*`` settings
(:class:`rl.config.LauncherConfig`) and holds the local executor's job controller.

Slurm (:func:`slurm_executor`): one sbatch job array for the cells to run, ``jobs`` of them at a
time (``--array=0-N%jobs``), each with ``launcher.partition``, ``time_min``, ``cpus_per_task``,
``mem_gb``, the ``launcher.sbatch`` options and ``launcher.setup`` lines, and
``--signal=USR2@signal_delay_s``: before its time limit (or where the cluster sends it at a
preemption) the job checkpoints and requeues itself (``scontrol requeue``), and its next start
resumes the run exactly. submitit's folder (``launcher.folder``) holds the sbatch script, the
pickled cells, and each job's stdout and stderr; it must be on a file system the nodes share.

Local (:class:`LocalExecutor`): submitit's local executor, each job a controller process that
runs the cell as its task, sends it ``SIGUSR2`` ``signal_delay_s`` before ``time_min`` and starts it
again when it asks to be requeued, as Slurm would. Two departures from submitit's own, both for
stopping: the controller runs in a session of its own, so Ctrl-C at the terminal reaches
``rl.suite`` alone (which then stops each job in order, rather than every process at once); and
``SIGTERM`` to the controller is a stop: it passes ``SIGUSR2`` to the task (a checkpoint at the next
safe point) and does not start it again. Its restarts are bounded by ``max_requeues``, not by
submitit's 6, and it starts the task with ``SIGUSR2`` held, so that a signal that comes while the
task imports waits for the cell to take it rather than killing it.
"""

from __future__ import annotations

import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import submitit
from submitit.local import local as submitit_local

from rl import stop

LIVE_SLURM_STATES = ("PENDING", "RUNNING", "REQUEUED", "REQUEUE_HOLD", "REQUEUE_FED", "CONFIGURING", "COMPLETING")
LIVE_SLURM_STATES += ("RESIZING", "SUSPENDED", "STAGE_OUT", "SIGNALING", "PREEMPTED")


class LocalExecutor(submitit.LocalExecutor):
    """submitit's local executor, its controllers started by :func:`start_controller`."""

    def __init__(self, folder: str | Path, max_num_timeout: int, python: str | None = None):
        super().__init__(folder, max_num_timeout=max_num_timeout, python=python)
        self.max_starts = max_num_timeout + 1

    def _submit_command(self, command: str) -> submitit_local.LocalJob:
        process = start_controller(
            self.folder,
            command,
            timeout_s=int(60 * self.parameters.get("timeout_min", 5.0)),
            signal_delay_s=int(self.parameters.get("signal_delay_s", 30)),
            max_starts=self.max_starts,
            setup=self.parameters.get("setup", ()),
        )
        return submitit_local.LocalJob(folder=self.folder, job_id=str(process.pid), process=process, tasks=[0])


def start_controller(
    folder: Path, command: str, timeout_s: int, signal_delay_s: int, max_starts: int, setup=()
) -> subprocess.Popen:
    """submitit's ``start_controller`` for one task and no GPU, in a new session, with this module's controller."""
    env = dict(os.environ)
    env.update(
        SUBMITIT_LOCAL_NTASKS="1",
        SUBMITIT_LOCAL_COMMAND=command,
        SUBMITIT_LOCAL_TIMEOUT_S=str(timeout_s),
        SUBMITIT_LOCAL_SIGNAL_DELAY_S=str(signal_delay_s),
        SUBMITIT_LOCAL_NODEID="0",
        SUBMITIT_LOCAL_JOB_NUM_NODES="1",
        SUBMITIT_STDERR_TO_STDOUT="",
        SUBMITIT_EXECUTOR="local",
        SUBMITIT_LOCAL_WITH_SHELL="",
        PUSHNAV_LOCAL_MAX_STARTS=str(max_starts),
    )
    controller = [sys.executable, "-m", "rl.launcher", str(folder)]
    if setup:  # as submitit: the setup lines, then the controller, in one shell (its pid the job id)
        controller = " && ".join([*setup, "exec " + shlex.join(controller)])
    return subprocess.Popen(controller, shell=bool(setup), env=env, start_new_session=True)


class Controller(submitit_local.Controller):
    """submitit's local job controller; SIGTERM stops the job (see the module's docstring)."""

    def __init__(self, folder: Path):
        super().__init__(folder)
        self.pid = str(os.getpid())  # the job id the task sees (submitit's, without a setup shell)
        self.stopping = False
        signal.signal(signal.SIGTERM, self._stop)
        signal.signal(signal.SIGINT, self._stop)

    def _stop(self, signum, frame) -> None:
        self.stopping = True
        self._forward_signal(submitit_local.LocalJobEnvironment._usr_sig())

    def run(self, max_retry: int = 6) -> None:
        for _ in range(max_retry):
            try:
                with stop.blocked():  # the task holds SIGUSR2 until its cell takes it (rl.suite.CellJob)
                    self.start_tasks()
                codes = self.wait()
                if self.stopping or not any(c == submitit_local.LOCAL_REQUEUE_RETURN_CODE for c in codes):
                    break
            finally:
                self.kill_tasks()


def slurm_executor(launcher, folder: Path, jobs: int, job_name: str) -> submitit.SlurmExecutor:
    """A Slurm executor with the ``launcher.*`` settings; ``jobs``: the array's parallelism."""
    executor = submitit.SlurmExecutor(folder, max_num_timeout=launcher.max_requeues, python=launcher.python)
    params = {
        "job_name": job_name,
        "time": int(launcher.time_min),
        "cpus_per_task": launcher.cpus_per_task,
        "mem": f"{launcher.mem_gb:g}GB",
        "signal_delay_s": launcher.signal_delay_s,
        "array_parallelism": jobs,
        "ntasks_per_node": 1,
        "stderr_to_stdout": True,
    }
    params |= {"partition": launcher.partition} if launcher.partition else {}
    params |= {"setup": list(launcher.setup)} if launcher.setup else {}
    params |= {"additional_parameters": dict(launcher.sbatch)} if launcher.sbatch else {}
    executor.update_parameters(**params)
    return executor


def local_executor(launcher, folder: Path) -> LocalExecutor:
    executor = LocalExecutor(folder, max_num_timeout=launcher.max_requeues, python=launcher.python)
    params = {"timeout_min": launcher.time_min, "signal_delay_s": launcher.signal_delay_s}
    params |= {"setup": list(launcher.setup)} if launcher.setup else {}
    executor.update_parameters(**params)
    return executor


def slurm_states(folder: Path, job_ids: list[str]) -> dict[str, str]:
    """{job id: its state} from sacct, for the jobs an earlier submission made ({} where it can't say)."""
    out = {}
    for job_id in job_ids:
        try:
            out[job_id] = submitit.SlurmJob(folder, job_id).watcher.get_state(job_id, mode="force")
        except Exception:  # no sacct here, or it failed: nothing known of that job  # noqa: BLE001
            out[job_id] = "UNKNOWN"
    return out


def wait_for(jobs: list, poll_s: float = 1.0) -> None:
    """Until every job is done (their states as submitit sees them)."""
    while not all(job.done() for job in jobs):
        time.sleep(poll_s)


if __name__ == "__main__":  # a local job's controller: python -m rl.launcher <submitit folder>
    Controller(Path(sys.argv[1])).run(max_retry=int(os.environ.get("PUSHNAV_LOCAL_MAX_STARTS", "6")))

"""A stop asked of a running ``rl.train``: checkpoint at the next safe point, then exit to be resumed.

``SIGUSR2`` is the signal Slurm sends (``#SBATCH --signal=USR2@N``, as submitit writes it) some
seconds before a job's time limit, and the one ``rl.suite`` passes to its training child when its
job is to be requeued or the suite is stopped. ``rl.train`` then finishes the update under way,
writes ``checkpoint.pt`` (what it writes every ``checkpoint_every_s`` anyway, so the run computes
the same as one never stopped), and exits with :data:`STOPPED_EXIT` and one line; the same command
resumes it. It trains at least one update per invocation, so a job requeued again and again still
goes on.

While the envs are made the signal is blocked (:func:`blocked`): env processes forked or spawned
then inherit the block, so a signal sent to every process of a job (Slurm's way) never kills them,
and a signal that came early is held until :func:`listen` is ready for it. A parent may start
``rl.train`` with the signal blocked too (``rl.suite`` does): then nothing is lost while it imports.
"""

from __future__ import annotations

import contextlib
import signal
import threading

STOP_SIGNAL = signal.SIGUSR2
STOPPED_EXIT = 75  # sysexits' EX_TEMPFAIL: not done, try again (the same command resumes)


class Stopped(Exception):
    """rl.train stopped at a checkpoint on request; its command, rerun, goes on from there."""

    def __init__(self, update: int, updates: int):
        super().__init__(
            f"stopped at update {update}/{updates} ({STOP_SIGNAL.name}): checkpoint saved; "
            "rerun the same command to go on"
        )
        self.update = update


@contextlib.contextmanager
def blocked():
    """Hold :data:`STOP_SIGNAL` in this thread (and in the processes it starts meanwhile)."""
    before = signal.pthread_sigmask(signal.SIG_BLOCK, {STOP_SIGNAL})
    try:
        yield
    finally:
        if STOP_SIGNAL not in before:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {STOP_SIGNAL})


class Request:
    """Whether a stop was asked (``asked``), from the moment :func:`listen` returned it to ``close()``."""

    def __init__(self) -> None:
        self.asked = False
        self._before = None

    def _handler(self, signum, frame) -> None:
        self.asked = True

    def close(self) -> None:
        """Give the signal back to whoever had it before (a test's process goes on as it was)."""
        if self._before is not None:
            signal.signal(STOP_SIGNAL, self._before)
            self._before = None


def listen() -> Request:
    """Take :data:`STOP_SIGNAL` from now on (a held one arrives here at once). Only the main thread
    can take signals: elsewhere (a test's thread) the request is never asked."""
    request = Request()
    if threading.current_thread() is threading.main_thread():
        request._before = signal.signal(STOP_SIGNAL, request._handler)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {STOP_SIGNAL})
    return request

"""``python -m rl.suite suite=<name> [jobs=N] [only=method[/seed]] [launcher=...]``: a seeded grid of runs, to records.

A suite (``conf/suite/<name>.yaml``) declares methods x seeds on one task, the
rl.train settings of every run and how each is evaluated. Each (method, seed)
is a cell: it trains (``python -m rl.train``), evaluates on the test episodes
(``python -m rl.eval``, after the training, in the same job) and writes one small record,
``results/<suite>/<method>/seed<k>.json``: the resolved config, the code
version, the training curve, every test episode's outcome, and where it ran
(``launcher``, ``job_id``, ``job_starts``). Records are
what the tables come from (``python -m report dir=results/<suite>``). A suite
that shares another's episodes and budget can record into that one's folder
(``records_in:``), so that one table holds both (ablations_small joins
obsnav_small); the record still names the suite that ran it. One that would join with
another task, test, rungs or budget is refused.

Where the cells run (``launcher=``, :mod:`rl.launcher`): ``threads`` (the default) runs ``jobs``
of them side by side in this process's threads; ``local`` makes each a job of submitit's local
executor, ``jobs`` at a time, and waits for them; ``slurm`` submits them as one Slurm job array,
``jobs`` tasks at a time, and returns (``launcher.wait=true`` waits). A job is idempotent: the cell's
lock in its run folder (``.cell.lock``) lets one job run it at a time (a second says who holds it and
does nothing), and its record says it is done. A job told to stop before its time limit or at a
preemption (SIGUSR2, submitit's checkpoint hook) has its training checkpoint at the next update
(rl.stop), and is requeued; the requeued job resumes it exactly, so the record is the one an
uninterrupted job makes. Ctrl-C or SIGTERM to rl.suite stops its cells the same way and waits for
them (a second one kills them); rerunning the same command goes on.

It resumes: a run with a record is skipped (a torn or non-finite record counts as not done, said in
one line), and a killed run resumes from
its checkpoint (rl.train's own resume). Missing inputs (episode files, a
pretrained engine) are made first by the commands the suite lists under
``prepare``. A record keeps the sha256 of the episode files it was made on:
records made on other episodes than the files hold now (they were made again)
stop the suite instead of being counted as done, and so does an existing
episode file whose ``.json`` says it was made with other settings than its
``prepare:`` command gives.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import submitit

from cli import UsageError, code_version, config_group, hydra_command, python_m
from cli.platform_info import platform_info
from data.atomic import non_finite, try_lock, write_json_atomic
from rl import stop
from rl.config import PLANNER, RANDOM, SuiteConfig, SuiteSpec, as_config
from rl.run_log import DIAGNOSTICS, read_metrics

CURVE_COLUMNS = ("update", "global_step", "success", "spl", "fdt", "reward", "entropy", "nie_loss")
CURVE_COLUMNS += tuple(DIAGNOSTICS)  # blank (None) in records of runs logged before them
MAX_CURVE_ROWS = 200  # the record keeps at most this many rows of metrics.csv, evenly spaced
_PRINT = threading.Lock()  # the jobs' threads and the main one print whole lines, never into each other's
CELL_LOCK = ".cell.lock"  # in a run folder: held by the one job running that cell
CELL_HOLDER = ".cell.json"  # beside it: who holds it (pid, host, launcher, job id), for the others to say
STOPPED = "stopped; rerun the same command to go on"


def as_suite_config(cfg) -> SuiteConfig:
    """The SuiteConfig of ``cfg`` (itself, Hydra's DictConfig or its dict), checked on the way."""
    return as_config(SuiteConfig, cfg, "rl.suite")


def as_suite(suite) -> SuiteSpec:
    return as_config(SuiteSpec, suite, "rl.suite: suite")


def _say(line: str) -> None:
    with _PRINT:
        print(line, flush=True)


def plan(suite: SuiteSpec | dict, only: str | list | None) -> list[tuple[str, int]]:
    """(method, seed) of every run of the suite, or of the part ``only`` names."""
    suite = as_suite(suite)
    methods = [*suite.methods, *suite.planners]
    seeds = {m: suite.method_seeds.get(m, suite.seeds) for m in methods}
    runs = [(m, int(s)) for m in methods for s in seeds[m]]
    runs += [(RANDOM, int(s)) for s in suite.seeds] if suite.random_baseline else []
    if only is None:
        return runs
    picked = []
    for part in only if isinstance(only, list | tuple) else [only]:
        method, _, seed = str(part).strip().partition("/")
        these = [(m, s) for m, s in runs if m == method and (not seed or str(s) == seed)]
        if not these:
            valid = ", ".join(f"{m}/{s}" for m, s in runs)
            raise UsageError(f"only={part!r} is no run of suite {suite.name}; valid: a method or one of {valid}")
        picked += [run for run in these if run not in picked]
    return [run for run in runs if run in picked]  # in the grid's order


def results_folder(cfg: SuiteConfig) -> Path:
    """Where the suite's records go: results/<suite>/, or the folder of the suite it joins (records_in)."""
    return Path(cfg.results) / (cfg.suite.records_in or cfg.suite.name)


JOINED_TRAIN_KEYS = ("episodes", "ppo", "total_steps")  # what a run's budget is; methods may differ in the rest


def check_joined(suite: SuiteSpec | dict) -> None:
    """A suite whose records join another's table (``records_in``) must be tested as that one is:
    the same task, test episodes, rungs and budget; else its rows would read as comparable and not be."""
    suite = as_suite(suite)
    joined = suite.records_in
    if not joined:
        return
    suites = config_group("suite")
    if joined not in suites:
        raise UsageError(f"suite {suite.name}: records_in={joined!r} is no suite; valid: {', '.join(suites)}")
    other = suites[joined]

    def budget(train: list) -> list[str]:
        return [a for a in train or [] if str(a).split("=")[0] in JOINED_TRAIN_KEYS]

    # the other is its file as written, this one composed: a setting left out is its default (empty)
    differ = [k for k in ("task", "eval", "eval_at") if (getattr(suite, k) or None) != (other.get(k) or None)]
    differ += ["train's " + "/".join(JOINED_TRAIN_KEYS)] if budget(suite.train) != budget(other.get("train")) else []
    if differ:
        raise UsageError(
            f"suite {suite.name} joins {joined}'s table (records_in) with another {', '.join(differ)}; "
            f"give it {joined}'s, or record into its own folder (drop records_in)"
        )


def record_path(cfg: SuiteConfig, method: str, seed: int) -> Path:
    return results_folder(cfg) / method / f"seed{seed}.json"


def run_folder(cfg: SuiteConfig, method: str, seed: int) -> Path:
    return Path(cfg.runs) / cfg.suite.name / method / f"seed{seed}"


def needed_inputs(suite: SuiteSpec | dict, runs: list[tuple[str, int]]) -> list[str]:
    """The ``prepare:`` paths that the settings of these runs name (``episodes=``, ``nie.checkpoint=``,
    the segmenter of a learned_seg method): ``only=rgbd`` builds no engine it does not use. ``suite``:
    a SuiteSpec, or a dict of its train, eval, methods and prepare (learned_seg and segmenter optional)."""
    if isinstance(suite, dict):
        from types import SimpleNamespace

        suite = SimpleNamespace(**({"learned_seg": [], "segmenter": None} | suite))
    trained = any(method in suite.methods for method, _ in runs)  # the random policy and planners train nothing
    values = {str(a).partition("=")[2] for a in [*(suite.train if trained else []), *suite.eval]}
    for method, _ in runs:
        overrides = [*suite.methods.get(method, []), *(getattr(suite, "planners", None) or {}).get(method, [])]
        values |= {str(a).partition("=")[2] for a in overrides}
        values |= {suite.segmenter} if method in suite.learned_seg else set()
    return [path for path in suite.prepare if path in values]


def prepare(suite: SuiteSpec | dict, dry_run: bool, runs: list[tuple[str, int]] | None = None) -> None:
    """Make each missing input the suite's ``runs`` (default: all) need, with the commands it lists for
    it. An episode file that exists must have been made with the settings its command gives (its
    ``.json`` says). ``suite``: a SuiteSpec, or the dict of one's ``name`` and ``prepare`` (and the rest,
    for ``runs``)."""
    typed = isinstance(suite, SuiteSpec)
    name, commands_of = (suite.name, suite.prepare) if typed else (suite["name"], suite["prepare"])
    needed = list(commands_of) if runs is None else needed_inputs(as_suite(suite), runs)
    for path, commands in commands_of.items():
        if path not in needed:
            continue
        if Path(path).exists():
            for args in commands:
                if args and args[0] == "rl.episodes" and (differ := _episode_settings_differ(path, args[1:])):
                    raise UsageError(
                        f"suite {name}: {path} was made with other settings than its prepare: command "
                        f"gives ({'; '.join(differ)}): delete it (and its .json) to make it again with these"
                    )
            if not dry_run:  # (a dry run only says what would run)
                check_input(path)
            continue
        for args in commands:
            _say(f"{name}: making {path}: python -m {' '.join(map(str, args))}")
            if not dry_run:
                python_m(args)
        if not dry_run and not Path(path).exists():
            raise UsageError(f"the commands suite {name} lists for {path} did not make it")


def check_input(path: str) -> None:
    """An input that exists must load: a torn engine (a killed export) would otherwise poison every run
    that uses it. Torch files are read whole (every member's CRC), episode files parsed."""
    if path.endswith((".pt", ".ckpt")):
        from data.torch_file import load_torch_file

        load_torch_file(path, "delete it, and rl.suite makes it again with the commands its prepare: lists")
    elif path.endswith(".jsonl"):
        from rl.episode_file import load_episodes

        load_episodes(path)


def episode_files(suite: SuiteSpec, trained: bool = True) -> list[str]:
    """The episode files the suite's runs train and test on (their ``episodes=`` settings); ``trained``
    false: those the untrained methods (the random policy, the planners) test on, the eval's only."""
    files = [
        a.partition("=")[2] for a in [*(suite.train if trained else []), *suite.eval] if str(a).startswith("episodes=")
    ]
    return list(dict.fromkeys(files))


def episodes_sha256(suite: SuiteSpec, trained: bool = True) -> dict[str, str]:
    """{file: its sha256} of :func:`episode_files`; the files of a suite whose runs are all untrained are
    hashed where they exist (a planner needs no train episodes; the records it checks name theirs)."""
    files = episode_files(suite, trained)
    return {
        path: hashlib.sha256(Path(path).read_bytes()).hexdigest() for path in files if trained or Path(path).exists()
    }


def stale_records(suite: SuiteSpec, records: list[Path]) -> list[str]:
    """Records made on other episodes than the suite's files hold now (a changed ``prepare:`` setting,
    regenerated files): they would be counted as done, and tabled beside runs on the new episodes.
    Records from before fingerprints were kept can't be checked and pass, and so do files not made yet
    (a suite's planners need no train episodes)."""
    now = episodes_sha256(suite, trained=False) | {
        path: hashlib.sha256(Path(path).read_bytes()).hexdigest()
        for path in episode_files(suite)
        if Path(path).exists()
    }
    stale = []
    for path in records:
        made_on = json.loads(path.read_text()).get("episodes_sha256")
        changed = [f for f, sha in (made_on or {}).items() if now.get(f, sha) != sha]
        stale += [f"{path} ({', '.join(made_by(f) for f in changed)} changed since)"] if changed else []
    return stale


def made_by(episodes: str) -> str:
    """An episode file's name with what made it, as its ``.json`` says (code version, CPU, torch's kernels):
    the same command regenerated by other code or on another machine can give other bytes."""
    try:
        meta = json.loads(Path(episodes).with_suffix(".json").read_text())
    except (OSError, ValueError):
        return episodes
    if not isinstance(meta, dict) or "code_version" not in meta:
        return episodes
    machine = meta.get("platform") or {}
    return (
        f"{episodes}: now made by {meta['code_version']} on {machine.get('cpu')} "
        f"({machine.get('torch_cpu_capability')}, {machine.get('os')})"
    )


def record_fault(path: Path) -> str | None:
    """Why the record at ``path`` does not count as done (torn, not JSON, not a record, a NaN or
    infinity in it), or None for an intact one (or none at all)."""
    if not path.exists():
        return None

    def no_constants(name: str):
        raise ValueError(f"{name} is no number strict JSON has")

    try:
        record = json.loads(path.read_text(), parse_constant=no_constants)
    except (ValueError, UnicodeDecodeError) as err:  # (JSONDecodeError is a ValueError)
        return f"torn or not strict JSON ({str(err).splitlines()[0]})"
    if not isinstance(record, dict) or "method" not in record or "episodes" not in record:
        return "not a suite record (no method or episodes)"
    if (where := non_finite(record)) is not None:
        return f"{where} is not a finite number"
    return None


def _episode_settings_differ(path: str, overrides: list) -> list[str]:
    """The ``rl.episodes`` settings that the episode file's ``.json`` records with another value than
    the command's ``overrides`` give: every generation.* setting (one the command leaves out has its
    default), and task, split, scenes and count where the command gives them."""
    from dataclasses import asdict

    from hydra.core.override_parser.overrides_parser import OverridesParser

    from rl.tasks import GenerationConfig

    meta = Path(path).with_suffix(".json")
    if not meta.exists():  # not an rl.episodes file as it writes them: loading it will say so
        return []
    made = json.loads(meta.read_text())
    wanted = {f"generation.{k}": v for k, v in asdict(GenerationConfig()).items()}
    for override in OverridesParser.create().parse_overrides(list(map(str, overrides))):
        wanted[override.key_or_group] = override.value()
    recorded = {f"generation.{k}": v for k, v in made.get("generation", {}).items()}
    recorded |= {k: made[k] for k in ("task", "split", "scenes", "count") if k in made}
    return [
        f"{key}: {recorded[key]!r} in the file, {wanted[key]!r} in the command"
        for key in recorded
        if key in wanted and recorded[key] != wanted[key]
    ]


# ------------------------------------------------------------------------------------------ a cell ----


def cell_commands(cfg: SuiteConfig, method: str, seed: int) -> list[list[str]]:
    """The commands one cell runs, in order (``python -m`` each): train (none for the random
    policy), then its evaluations: the test episodes, with learned masks where the suite says, and
    each rung's kept policy."""
    suite, folder = cfg.suite, run_folder(cfg, method, seed)
    rungs = suite.eval_at or []
    if method == RANDOM:  # nothing to train: the same test episodes, the policy's draws seeded by `seed`
        train = []
        evaluations = [["rl.eval", "run=random", f"task={suite.task}", *suite.eval, f"seed={seed}", f"out={folder}"]]
    elif method in suite.planners:  # nothing to train either: a search over a model (rl.planner), seeded
        train = []
        planner = ["run=planner", f"task={suite.task}", *suite.eval, *suite.planners[method]]  # (may set count=)
        evaluations = [["rl.eval", *planner, f"seed={seed}", f"out={folder}"]]
    else:
        train = [["rl.train", f"task={suite.task}", *suite.train, *suite.methods[method], f"seed={seed}"]]
        train[0] += [f"out={folder}"] + ([f"eval_at=[{','.join(map(str, rungs))}]"] if rungs else [])
        evaluations = [["rl.eval", f"run={folder}", *suite.eval, f"seed={seed}"]]
    if method in suite.learned_seg:  # the same episodes and seed, the segmenter's masks for the simulator's
        evaluations.append([*evaluations[0], "segmentation=learned", f"segmenter={suite.segmenter}"])
    # the rungs: the policies kept on the way, on the same episodes (the random policy has one, untrained)
    evaluations += [[*evaluations[0], f"rung={r}"] for r in rungs if train]
    return [[str(a) for a in args] for args in [*train, *evaluations]]


def run_one(
    cfg: SuiteConfig | dict,
    method: str,
    seed: int,
    where: dict | None = None,
    own_session: bool = True,
    phases: dict | None = None,
) -> tuple[str, Path, str]:
    """Train, evaluate and record one run (resuming a killed one), holding the cell's lock; returns
    (what happened: "recorded", "in use" or "would record", the record's path, a detail for the line
    that says so). ``where``: the record's launcher fields; ``own_session``: the commands run in a
    session of their own (threads: Ctrl-C at the terminal reaches rl.suite alone, which stops them);
    ``phases``: {phase: seconds} of the commands an earlier start of this job finished (skipped now),
    kept up to date (a requeued job's memory)."""
    cfg = as_suite_config(cfg)
    folder, record = run_folder(cfg, method, seed), record_path(cfg, method, seed)
    where = where or {"launcher": "threads", "job_id": None, "job_starts": None}
    commands = cell_commands(cfg, method, seed)
    if cfg.dry_run:
        _say("\n".join(f"python -m {' '.join(args)}" for args in commands))
        return "would record", record, ""
    if _stopping():
        raise SuiteStopped()
    with try_lock(folder / CELL_LOCK) as held:
        if not held:
            return "in use", record, _holder(folder)
        write_json_atomic(folder / CELL_HOLDER, where | {"pid": os.getpid(), "host": socket.gethostname()})
        try:
            if record.exists() and record_fault(record) is None:  # done meanwhile (another job, a requeue)
                return "recorded", record, "by an earlier job"
            started, phases = time.time(), {} if phases is None else phases
            for args in commands:
                if phase_name(args) in phases:
                    continue
                began = time.perf_counter()
                run_command(args, folder / "suite.log", own_session)
                phases[phase_name(args)] = round(time.perf_counter() - began, 1)
            made = make_record(cfg, method, seed, folder, time.time() - started) | {"phases_s": dict(phases)} | where
            write_json_atomic(record, made)
        finally:
            (folder / CELL_HOLDER).unlink(missing_ok=True)
    return "recorded", record, ""


def _holder(folder: Path) -> str:
    """Who runs a cell, as its holder file says (the pid alone where it has none yet)."""
    try:
        holder = json.loads((folder / CELL_HOLDER).read_text())
    except (OSError, ValueError):
        pid = (folder / CELL_LOCK).read_text().strip() if (folder / CELL_LOCK).exists() else "?"
        return f"pid {pid}"
    job = f", {holder['launcher']} job {holder['job_id']}" if holder.get("job_id") else ""
    return f"pid {holder.get('pid')} on {holder.get('host')}{job}"


# --------------------------------------------------------------------------- commands and stops ----

# A command's child: ``python -c GUARD <parent pid> <command...>`` asks the kernel to kill it with its
# parent (a killed rl.suite or job leaves no training behind to hold the run folder), then becomes the
# command. Linux only; elsewhere the command runs as it is.
GUARD = (
    "import ctypes, os, sys\n"
    "try:\n"
    "    ctypes.CDLL(None, use_errno=True).prctl(1, 9)  # PR_SET_PDEATHSIG, SIGKILL\n"
    "except (OSError, AttributeError):\n"
    "    pass\n"
    "if os.getppid() != int(sys.argv[1]):\n"
    "    os._exit(1)  # the parent died before that took\n"
    "os.execv(sys.argv[2], sys.argv[2:])\n"
)
_CHILDREN: dict[int, tuple[subprocess.Popen, str]] = {}  # pid -> (the running command, its module)
_STOP = threading.Event()  # a stop was asked: the running commands are told, no new one starts


class _Stop:
    """What the stop asked (module state, as the signal handlers that set it are).

    ``requeue``: a job's checkpoint signal, where an evaluation goes on to its end (its safe point)
    until ``deadline`` and the stop takes effect once the command under way when it came has ended
    (each start of a job gets at least one command done); otherwise a stop of the suite, which
    ends evaluations at once."""

    signal: int | None = None
    requeue = False
    deadline: float | None = None  # time.monotonic() past which a command still running is killed
    progress = False  # a command ended well in this process since the stop's state was reset
    grace_s = 0.0  # a requeue's time for the command under way (a job's signal_delay_s, less a margin)

    @classmethod
    def reset(cls) -> None:
        _STOP.clear()
        cls.signal, cls.requeue, cls.deadline, cls.progress = None, False, None, False


class SuiteStopped(Exception):
    """The suite (or this cell's job) was asked to stop; its commands stopped at a checkpoint."""

    def __init__(self):
        super().__init__(STOPPED)


def _stopping() -> bool:
    """Whether a command about to start must not (a requeue lets the first of a start through)."""
    return _STOP.is_set() and (not _Stop.requeue or _Stop.progress)


def run_command(args: list[str], log: Path, own_session: bool = True) -> None:
    """``python -m <args>``, its output to ``log``; a failure raises with the log's last line. The child
    starts with the stop signal held (rl.stop): a stop asked while it imports is not lost."""
    if _stopping():
        raise SuiteStopped()
    command = [sys.executable, "-m", *map(str, args)]
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "a") as out:
        out.write(f"$ {' '.join(command[1:])}\n")
        out.flush()
        with stop.blocked():
            child = subprocess.Popen(
                [sys.executable, "-c", GUARD, str(os.getpid()), *command],
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=own_session,
            )
            _CHILDREN[child.pid] = (child, args[0])
        try:
            if _STOP.is_set():  # asked while it started: it is told too
                _tell_to_stop(child, args[0])
            code = _wait(child)
        finally:
            _CHILDREN.pop(child.pid, None)
    if code == stop.STOPPED_EXIT or (code != 0 and _STOP.is_set()):
        raise SuiteStopped()
    if code != 0:
        if code < 0:  # killed: its log ends with whatever it printed last, often the command line
            why = f"killed by {signal.Signals(-code).name}; rerun to resume it"
        else:
            tail = log.read_text().strip().splitlines()[-1:] if log.exists() else []
            why = f"exit {code}: {' '.join(tail)}"
        raise UsageError(f"`python -m {' '.join(map(str, args))}` failed (see {log}): {why}")
    _Stop.progress = True


def _wait(child: subprocess.Popen) -> int:
    """The child's exit status; past a stop's deadline it is killed (with its process group)."""
    while True:
        try:
            return child.wait(timeout=0.5)
        except subprocess.TimeoutExpired:
            if _Stop.deadline is not None and time.monotonic() > _Stop.deadline:
                _kill(child.pid)


def _kill(pid: int) -> None:
    try:
        os.killpg(pid, signal.SIGKILL) if os.getpgid(pid) == pid else os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def _tell_to_stop(child: subprocess.Popen, module: str) -> None:
    """rl.train: checkpoint at the next update and exit (rl.stop); an evaluation: SIGTERM, or, for a
    requeue, nothing (it ends before the deadline, or is killed then)."""
    if module != "rl.train" and _Stop.requeue:
        return
    try:
        os.kill(child.pid, stop.STOP_SIGNAL if module == "rl.train" else signal.SIGTERM)
    except ProcessLookupError:
        pass


def stop_children(kill: bool = False) -> list[int]:
    """Tell every running command to stop (``kill``: SIGKILL, with its process group where it has
    its own); their pids. Safe in a signal handler: takes no lock, reaps nothing."""
    children = _CHILDREN.copy()
    for pid, (child, module) in children.items():
        _kill(pid) if kill else _tell_to_stop(child, module)
    return list(children)


def _on_stop(signum, frame) -> None:
    """rl.suite's SIGINT and SIGTERM: stop the running commands at a checkpoint; a second: kill them."""
    if _STOP.is_set():
        stop_children(kill=True)
        return
    _Stop.signal = signum
    _STOP.set()
    stop_children()
    # (not through _PRINT: the main thread, interrupted here, may hold it)
    sys.stderr.write(f"{signal.Signals(signum).name}: stopping the cells at their next checkpoint (again: kill them)\n")


def _on_checkpoint_signal(signum, frame) -> None:
    """A job's SIGUSR2 (its time limit is near, or a preemption): the training checkpoints at its next
    update, an evaluation goes on to its end; the job is requeued at the next safe point (CellJob)."""
    if _STOP.is_set():
        return
    _Stop.requeue = True
    _Stop.deadline = time.monotonic() + max(1.0, _Stop.grace_s)
    _STOP.set()
    stop_children()


class _StopsHandled:
    """SIGINT and SIGTERM are rl.suite's own while it runs cells (in the main thread only)."""

    def __init__(self, handler=_on_stop):
        self.handler, self.before = handler, {}

    def __enter__(self):
        _Stop.reset()
        if threading.current_thread() is threading.main_thread():
            self.before = {s: signal.signal(s, self.handler) for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def __exit__(self, *exc):
        for s, handler in self.before.items():
            signal.signal(s, handler)
        return False


# ---------------------------------------------------------------------------------- the record ----


def phase_name(args: list[str]) -> str:
    """The record's name for one command of a run: train, eval, eval_learned_seg or eval_step<rung>."""
    if args[0] == "rl.train":
        return "train"
    rung = next((a.split("=", 1)[1] for a in args if a.startswith("rung=")), None)
    learned = any(a == "segmentation=learned" for a in args)
    return "eval" + ("_learned_seg" if learned else "") + (f"_step{rung}" if rung else "")


def make_record(cfg: SuiteConfig, method: str, seed: int, folder: Path, seconds: float) -> dict:
    """The committed trace of one run: what ran, on which code, how it learnt, every test outcome.
    ``seconds`` and ``phases_s`` time this invocation of the suite; ``train_s`` is rl.train's own clock,
    summed over the invocations that trained the policy (a killed run's redone work counted once), and
    ``invocations`` how many there were; ``train_platforms`` the platforms they ran on (one, unless the
    run was resumed on another machine: then ``platform``, the suite's, is only the last one's), and
    ``train_code_versions`` the code they trained at (``code_version`` is the code that wrote the record).
    rl.suite adds where it ran: ``launcher``, ``job_id`` and ``job_starts`` (a requeued job's starts)."""
    import torch

    suite = cfg.suite
    evaluation = json.loads((folder / "eval_test.json").read_text())
    untrained = method == RANDOM or method in suite.planners
    if method == RANDOM:
        policy = {"config": {"policy": RANDOM, "task": {"name": suite.task}, "seed": seed}}
    elif method in suite.planners:  # what rl.eval says of the search and its model
        planner = evaluation["planner"]
        policy = {"config": {"policy": PLANNER, "task": {"name": suite.task}, "seed": seed, "planner": planner}}
    else:
        policy = torch.load(folder / "policy.pt", map_location="cpu", weights_only=False)
    learned = {}
    if method in suite.learned_seg:
        with_learned = json.loads((folder / "eval_test_learned_seg.json").read_text())
        learned = {
            "test_learned_seg": {k: with_learned[k] for k in ("overall", "per_scene", "segmenter")},
            "episodes_learned_seg": with_learned["episodes"],
        }
    return {
        "suite": suite.name,
        "method": method,
        "seed": seed,
        "task": suite.task,
        "code_version": code_version(),
        "platform": platform_info() | run_threads(policy["config"]),
        "seconds": round(seconds, 1),
        **({} if untrained else training_wall(policy)),
        "episodes_sha256": episodes_sha256(suite, trained=not untrained),
        "config": policy["config"],
        "curve": [] if untrained else read_curve(folder / "metrics.csv"),
        "test": {k: evaluation[k] for k in ("overall", "per_scene", "episodes_file", "split")},
        "episodes": evaluation["episodes"],
        **learned,
        **rung_results(cfg, method, folder),
        **row_fields(cfg, method, policy),
    }


def row_fields(cfg: SuiteConfig, method: str, policy: dict) -> dict:
    """What the report names the record's row by (report.tables.row_label): the suite's ``labels:`` entry
    for the method, and the engine the policy really used (a loaded one keeps its own predictor)."""
    label = (cfg.suite.labels or {}).get(method)
    fields = {"label": label} if label else {}
    nie = (policy.get("policy_config") or {}).get("nie") and (policy["policy_config"].get("nie_config") or {})
    return fields | ({"engine": nie.get("predictor")} if nie else {})


def training_wall(policy: dict) -> dict:
    """What rl.train's policy.pt says of the training's time, platforms and code (None where it predates them)."""
    wall = policy.get("wall", {})
    return {
        "train_s": wall.get("train_s"),
        "invocations": wall.get("invocations"),
        "train_platforms": wall.get("platforms"),
        "train_code_versions": wall.get("code_versions"),
    }


def run_threads(config: dict) -> dict:
    """The torch threads the run itself used, where its config set them (this process may use others)."""
    return {"torch_threads": config["torch_threads"]} if config.get("torch_threads") else {}


def rung_results(cfg: SuiteConfig, method: str, folder: Path) -> dict:
    """``{"rungs": [...]}``: each eval_at rung's test (the step its policy was kept at, the training's
    seconds to it, overall, every episode) and the final policy's, in order of steps; {} for a suite without rungs."""
    import torch

    rungs = cfg.suite.eval_at or []
    if not rungs or method == RANDOM or method in cfg.suite.planners:
        return {}
    out = []
    for rung in rungs:
        evaluation = json.loads((folder / f"eval_test_step{rung}.json").read_text())
        kept = torch.load(folder / "rungs" / f"step{rung}.pt", map_location="cpu", weights_only=False)
        out.append(_rung(rung, kept["training"]["global_step"], evaluation, kept))
    final = torch.load(folder / "policy.pt", map_location="cpu", weights_only=False)
    last = read_curve(folder / "metrics.csv")[-1]["global_step"]
    evaluation = json.loads((folder / "eval_test.json").read_text())
    if not any(r["global_step"] == int(last) for r in out):
        out.append(_rung(final["config"]["total_steps"], int(last), evaluation, final))
    return {"rungs": out}


def _rung(rung: int, step: int, evaluation: dict, policy: dict) -> dict:
    """One rung's part of the record; ``train_s``: the training's wall seconds to that policy (rl.train's clock)."""
    return {
        "rung": rung,
        "global_step": step,
        "train_s": policy.get("wall", {}).get("train_s"),
        "test": evaluation["overall"],
        "episodes": evaluation["episodes"],
    }


def read_curve(path: Path) -> list[dict]:
    """The record's curve: at most MAX_CURVE_ROWS rows of metrics.csv, evenly spaced, the last kept;
    None where a cell is blank or not finite (records are strict JSON)."""
    rows = read_metrics(path, CURVE_COLUMNS)
    step = max(1, -(-len(rows) // MAX_CURVE_ROWS))
    return rows[::step] + ([rows[-1]] if rows and (len(rows) - 1) % step else [])


# ----------------------------------------------------------------------------------- the jobs ----


class CellJob(submitit.helpers.Checkpointable):
    """One cell as a submitit job (launcher=local or slurm): :func:`run_one` where it runs.

    The job's checkpoint signal (SIGUSR2, ``signal_delay_s`` before its time limit, or at a
    preemption where the cluster sends it) is taken here: the training checkpoints at its next
    update and exits, an evaluation goes on to its end (killed if it would outlast the time left),
    and at that safe point submitit's checkpoint hook requeues the job with this object, which
    runs the cell again: the commands it finished are skipped, rl.train resumes where it stopped.
    Each start gets at least the command it began done, so a job requeued again and again goes on."""

    MARGIN_S = 10.0  # of the signal_delay_s left: for the checkpoint's write and the requeue itself

    def __init__(self, cfg: SuiteConfig, method: str, seed: int, launcher: str):
        self.cfg, self.method, self.seed, self.launcher = cfg, method, seed, launcher
        self.cwd = os.getcwd()  # the suite's paths are relative to where rl.suite ran
        self.starts = 0  # of this job: 1 + its requeues
        self.phases: dict[str, float] = {}  # the commands its earlier starts finished, and their seconds

    def __call__(self) -> dict:
        self.starts += 1
        os.chdir(self.cwd)
        env = submitit.JobEnvironment()
        where = {"launcher": self.launcher, "job_id": env.job_id, "job_starts": self.starts}
        _Stop.reset()
        _Stop.grace_s = self.cfg.launcher.signal_delay_s - min(self.MARGIN_S, self.cfg.launcher.signal_delay_s / 4)
        requeue = signal.signal(stop.STOP_SIGNAL, _on_checkpoint_signal)  # submitit's hook, called below
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {stop.STOP_SIGNAL})  # one held since the start comes now
        try:
            status, record, detail = run_one(self.cfg, self.method, self.seed, where, False, self.phases)
        except SuiteStopped:
            if _Stop.requeue and callable(requeue):
                requeue(stop.STOP_SIGNAL, None)  # checkpoints this object (phases and all), requeues, exits
            raise
        return {"cell": f"{self.method}/{self.seed}", "status": status, "record": str(record), "detail": detail}

    def checkpoint(self, *args, **kwargs) -> submitit.helpers.DelayedSubmission:
        """submitit's hook: this job, as it stands, to be run again (its commands are stopped by now)."""
        return super().checkpoint(*args, **kwargs)

    def commands(self) -> list[list[str]]:
        """What the job runs (``python -m`` each), for people and the tests of what submitit writes."""
        return cell_commands(self.cfg, self.method, self.seed)


def submitit_folder(cfg: SuiteConfig) -> Path:
    return Path(cfg.launcher.folder or Path(cfg.runs) / cfg.suite.name / "submitit")


def launch_threads(cfg: SuiteConfig, todo: list[tuple[str, int]]) -> None:
    """The cells in ``jobs`` threads of this process."""
    failures = []
    with ThreadPoolExecutor(cfg.jobs) as pool:
        futures = {pool.submit(run_one, cfg, m, s): (m, s) for m, s in todo}
        for future in futures:
            _outcome(cfg, *futures[future], future.result, failures)
    _raise_failures(failures)


def _outcome(cfg: SuiteConfig, method: str, seed: int, result, failures: list, job: str = "") -> None:
    """Say in one line what became of one cell (``result()``: run_one's, or raises its failure,
    which goes to ``failures``)."""
    try:
        status, record, detail = result()
    except SuiteStopped:
        status, record, detail = "stopped", None, ""
    except UsageError as err:
        failures.append(err)
        status, record, detail = "failed", None, str(err)
    line = f"{cfg.suite.name}: {method} seed {seed}{job}: {status} {record or ''}".rstrip()
    line += {"in use": f" (run by {detail}: left to it)"}.get(status, f": {detail}" if detail else "")
    _say(line)


def _raise_failures(failures: list[UsageError]) -> None:
    if len(failures) == 1:
        raise failures[0]
    if failures:
        raise UsageError(f"{len(failures)} runs failed (each said above); the first: {failures[0]}")


def launch_local(cfg: SuiteConfig, todo: list[tuple[str, int]]) -> None:
    """Each cell a job of submitit's local executor, ``jobs`` at a time; waits for them."""
    from rl.launcher import local_executor

    executor = local_executor(cfg.launcher, submitit_folder(cfg))
    pending, running, told, failures = list(todo), {}, set(), []
    while pending or running:
        while pending and len(running) < cfg.jobs and not _STOP.is_set():
            method, seed = pending.pop(0)
            job = executor.submit(CellJob(cfg, method, seed, "local"))
            running[job] = (method, seed)
            _say(f"{cfg.suite.name}: {method} seed {seed}: local job {job.job_id} (log: {job.paths.stdout})")
        if _STOP.is_set():
            pending.clear()
            for job in set(running) - told:  # its controller passes the stop to the cell, and starts it no more
                told.add(job)
                if job._process is not None and job._process.poll() is None:
                    job._process.send_signal(signal.SIGTERM)
        for job in [j for j in running if j.done()]:
            method, seed = running.pop(job)
            _outcome(cfg, method, seed, lambda j=job: _job_result(j), failures, f" (local job {job.job_id})")
        time.sleep(0.2)
    _raise_failures(failures)


def _job_result(job) -> tuple[str, Path | None, str]:
    """run_one's outcome from a finished job; a failure raises in one line naming the job's log."""
    try:
        out = job.result()
    except Exception as err:  # submitit's: the job's traceback, or no result at all  # noqa: BLE001
        if _STOP.is_set():
            raise SuiteStopped() from None
        lines = [line for line in str(err).strip().splitlines() if line.strip()]
        raise UsageError(f"job {job.job_id} failed (see {job.paths.stdout}, {job.paths.stderr}): {lines[-1]}") from None
    return out["status"], Path(out["record"]), out["detail"]


def launch_slurm(cfg: SuiteConfig, todo: list[tuple[str, int]]) -> None:
    """The cells as one Slurm job array, ``jobs`` at a time; returns after submitting (or, with
    ``launcher.wait``, once they end). Cells whose job from an earlier submission is still queued or
    running are not submitted again."""
    from rl.launcher import LIVE_SLURM_STATES, slurm_executor, slurm_states, wait_for

    folder = submitit_folder(cfg)
    ledger = folder / "submitted.json"  # cell -> its job id and commands, of every submission from here
    submitted = json.loads(ledger.read_text()) if ledger.exists() else {}
    known = {cell: entry["job_id"] for cell, entry in submitted.items() if cell in {f"{m}/{s}" for m, s in todo}}
    states = slurm_states(folder, list(known.values())) if known else {}
    live = {cell for cell, job_id in known.items() if states.get(job_id) in LIVE_SLURM_STATES}
    for cell in sorted(live):
        _say(f"{cfg.suite.name}: {cell.replace('/', ' seed ')}: Slurm job {known[cell]} is {states[known[cell]]}")
    todo = [(m, s) for m, s in todo if f"{m}/{s}" not in live]
    if not todo:
        return
    executor = slurm_executor(cfg.launcher, folder, cfg.jobs, f"{cfg.suite.name}")
    cells = [CellJob(cfg, m, s, "slurm") for m, s in todo]
    with executor.batch():
        jobs = [executor.submit(cell) for cell in cells]
    for cell, job in zip(cells, jobs):
        submitted[f"{cell.method}/{cell.seed}"] = {"job_id": job.job_id, "commands": cell.commands()}
    write_json_atomic(ledger, submitted)
    array = jobs[0].job_id.split("_")[0]
    where = f"partition {cfg.launcher.partition}" if cfg.launcher.partition else "the default partition"
    _say(
        f"{cfg.suite.name}: {len(jobs)} cells submitted as Slurm job {array} to {where}, {cfg.jobs} at a time; "
        f"logs: {folder}; follow: squeue -j {array}; then rerun this command (done cells are skipped)"
    )
    if not cfg.launcher.wait:
        return
    wait_for(jobs, poll_s=30)
    failures = []
    for cell, job in zip(cells, jobs):
        _outcome(cfg, cell.method, cell.seed, lambda j=job: _job_result(j), failures, f" (Slurm job {job.job_id})")
    _raise_failures(failures)


LAUNCH = {"threads": launch_threads, "local": launch_local, "slurm": launch_slurm}


def run_suite(cfg: SuiteConfig | dict) -> list[Path]:
    """Every run of the plan that has no record yet; returns the records of the plan."""
    cfg = as_suite_config(cfg)
    suite = cfg.suite
    runs = plan(suite, cfg.only)
    check_joined(suite)
    torn = {(m, s): fault for m, s in runs if (fault := record_fault(record_path(cfg, m, s)))}
    for (method, seed), fault in torn.items():
        _say(f"{suite.name}: {record_path(cfg, method, seed)}: {fault}: not done; {method} seed {seed} runs again")
    todo = [(m, s) for m, s in runs if not record_path(cfg, m, s).exists() or (m, s) in torn]
    _say(f"suite {suite.name}: {len(runs)} runs, {len(runs) - len(todo)} recorded, {len(todo)} to run")
    prepare(suite, cfg.dry_run, todo)
    if cfg.prepare_only:
        _say(f"suite {suite.name}: its runs' inputs are made; run it without prepare_only to train them")
        return [record_path(cfg, m, s) for m, s in runs]
    done = [record_path(cfg, m, s) for m, s in runs if (m, s) not in todo]
    if not cfg.dry_run and (stale := stale_records(suite, done)):
        raise UsageError(
            f"suite {suite.name}: {len(stale)} records were made on other episodes than the suite's files "
            "hold now: " + "; ".join(stale) + ". Delete (or move) them to rerun those runs on these episodes, "
            "or restore the episode files they were made on"
        )
    if suite.learned_seg and not cfg.dry_run and not Path(suite.segmenter).exists():
        raise FileNotFoundError(
            f"segmenter={suite.segmenter}: no such file; list it under the suite's prepare: or train one "
            "with `python -m train_seg data=DIR export=PATH`"
        )
    if cfg.dry_run or not todo:
        for method, seed in todo:
            run_one(cfg, method, seed)
            _say(f"{suite.name}: {method} seed {seed}: would record {record_path(cfg, method, seed)}")
        return [record_path(cfg, m, s) for m, s in runs]
    with _StopsHandled():
        try:
            LAUNCH[cfg.launcher.name](cfg, todo)
        finally:
            stopped = _STOP.is_set()
        if stopped:
            raise SuiteStopped()
    return [record_path(cfg, m, s) for m, s in runs]


def _suite_job(cfg: SuiteConfig) -> None:
    try:
        records = run_suite(cfg)
    except SuiteStopped:
        print(STOPPED, file=sys.stderr, flush=True)
        sys.exit(128 + (_Stop.signal or signal.SIGTERM))
    if not cfg.dry_run:
        print(f"tables: python -m report dir={results_folder(cfg)} ({len(records)} records of this suite there)")


main = hydra_command("rl_suite", _suite_job, typed=True)

if __name__ == "__main__":
    main()

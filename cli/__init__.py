"""One way in for every command: Hydra composition, the shared resolvers, one-line errors.

Every entry point (``python -m collect``, ``rl.train``, ``train_nie``, ...) goes
through :func:`hydra_command` or :func:`run_main`, so a bad input always ends
the same way: one line on stderr starting with ``error:``, exit status 2. Bad
input is a :class:`UsageError`; anything else is a bug and keeps its traceback,
exit status 1. The machine's faults are one family (:func:`machine_fault`): a
full disk or a read-only file system anywhere, and a missing path, a symlink
loop, no permission or a file where a folder belongs (or the reverse) on a path
that came from the command's settings, are one line naming the path and what to
do, exit 2. The boundary tells those from the code's own files by where the path
came from (the settings' values), not by the exception's class: an OSError on a
path of the code's own keeps its traceback. Ctrl-C and SIGTERM stop a command
with one line, "stopped ...; rerun the same command to go on" (exit 130, 143).
Hydra's own errors (an unknown key, override syntax, a missing config group
option) become one line too, naming the keys that exist where one was wrong;
set ``HYDRA_FULL_ERROR=1`` for Hydra's full report.

This package imports nothing else of the project: it sits below ``sim``.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import NoReturn

from omegaconf import DictConfig, OmegaConf

CONF_DIR = Path(__file__).resolve().parents[1] / "conf"


class UsageError(ValueError):
    """Bad input a user can fix (a setting, a file, a folder): the command says it in one line, exit 2.

    Everything else a command raises is a bug and keeps its traceback (exit 1). A ValueError, so
    that library callers catching ValueError keep working."""


class MissingInput(UsageError, FileNotFoundError):
    """A file or folder a setting names is not there (a FileNotFoundError too, for library callers)."""


class Stopped(KeyboardInterrupt):
    """SIGTERM, raised in the main process as Ctrl-C is, so that every cleanup on the way out runs."""

    def __init__(self, signum: int = signal.SIGTERM):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


# what a command reports in one line: UsageError (and machine faults, told apart by machine_fault)
USER_ERRORS = (UsageError,)

# the paths a command's settings name (hydra_command and cli.args.settings fill it): an OSError on one of
# them, or inside one, is the machine's or the user's to fix; one elsewhere is the code's own (a bug)
_SETTING_PATHS: set[str] = set()

# errors that are the machine's whichever path they hit
_ANYWHERE = {errno.ENOSPC: "the disk is full", errno.EDQUOT: "the disk quota is used up", errno.EROFS: None}
_WHAT_TO_DO = {
    errno.ENOSPC: "free some space and rerun the same command (finished work is kept)",
    errno.EDQUOT: "free some space and rerun the same command (finished work is kept)",
    errno.EROFS: "it is on a read-only file system: give a path on a writable one",
    errno.ELOOP: "it is a symlink loop: fix or remove the link",
    errno.ENOTDIR: "a file stands where a folder belongs: give a folder, or move the file away",
    errno.EISDIR: "a folder stands where a file belongs: give a file's path",
    errno.ENOENT: "no such file or folder: check the path",
    errno.EACCES: "no permission: give a path you may read and write, or change its permissions",
    errno.EPERM: "not permitted: give a path you may read and write, or change its permissions",
    errno.EEXIST: "something of that name is there already: give another path, or move it away",
    errno.ENAMETOOLONG: "the name is too long: give a shorter path",
}


# raised with a message for the user (e.g. "segmenter=X: no such file; train one with ..."): said as it is
_SAID_AS_IS = (FileNotFoundError, FileExistsError, NotADirectoryError, IsADirectoryError, PermissionError)


def note_setting_paths(values: Iterable) -> None:
    """Remember the strings among a command's settings (nested dicts and lists too) as paths it was given."""
    stack = list(values)
    while stack:
        value = stack.pop()
        if isinstance(value, dict):
            stack += list(value.values())
        elif isinstance(value, (list, tuple)):
            stack += list(value)
        elif isinstance(value, str) and value and value not in (".", "/") and "\n" not in value:
            _SETTING_PATHS.add(os.path.abspath(value))


def _setting_path(path) -> str | None:
    """The setting's path that ``path`` is or lies in, else None (cwd and its parents never count)."""
    if path is None:
        return None
    try:
        where = os.path.abspath(os.fsdecode(path))
    except (TypeError, ValueError):
        return None
    here = os.getcwd()
    for given in sorted(_SETTING_PATHS, key=len, reverse=True):
        if given == here or here.startswith(given.rstrip("/") + "/"):
            continue
        if where == given or where.startswith(given.rstrip("/") + "/"):
            return given
    return None


def machine_fault(err: BaseException) -> str | None:
    """The one line for an OSError that is the machine's or a setting's path's (see the module's doc),
    or None for a bug (an OSError on the code's own files keeps its traceback)."""
    if not isinstance(err, OSError):
        return None
    if err.errno is None:  # a missing-path error the code raised with its own message (no path, no errno)
        return str(err) if isinstance(err, _SAID_AS_IS) else None
    path = err.filename if err.filename is not None else err.filename2
    anywhere = err.errno in _ANYWHERE
    if not anywhere and _setting_path(path) is None and _setting_path(err.filename2) is None:
        return None
    reason = os.strerror(err.errno) if err.errno else str(err)
    where = f"{os.fsdecode(path)}: " if path is not None else ""
    if path is not None and err.filename2 is not None:
        where = f"{os.fsdecode(path)} -> {os.fsdecode(err.filename2)}: "
    todo = _WHAT_TO_DO.get(err.errno, "check the path and rerun the same command")
    return f"{where}{reason} ({_ANYWHERE.get(err.errno) or errno.errorcode.get(err.errno, 'OSError')}); {todo}"


def stopped_message(err: KeyboardInterrupt) -> str:
    how = "SIGTERM" if isinstance(err, Stopped) else "Ctrl-C"
    return f"stopped ({how}); rerun the same command to go on"


def _exit_stopped(err: KeyboardInterrupt) -> NoReturn:
    print(stopped_message(err), file=sys.stderr)
    sys.exit(128 + (err.signum if isinstance(err, Stopped) else signal.SIGINT))


@contextlib.contextmanager
def stop_on_sigterm():
    """SIGTERM raises :class:`Stopped` in this process (the main thread), so that it stops as Ctrl-C
    does: every ``finally`` on the way out runs. A forked child that inherited the handler dies as by
    default (pools terminate their workers with SIGTERM)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    main_pid = os.getpid()

    def handler(signum, frame):
        if os.getpid() != main_pid:
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        raise Stopped(signum)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _slug(text) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "+", str(text)).strip("+")


OmegaConf.register_new_resolver("slug", _slug, replace=True)
OmegaConf.register_new_resolver("basename", lambda p: Path(str(p)).name, replace=True)
OmegaConf.register_new_resolver("split_suffix", lambda s: f"_{s}" if s else "", replace=True)


def compose(config_name: str, overrides: list[str] = ()) -> DictConfig:
    """A config from ``conf/`` with Hydra overrides, outside a command (scripts, tests)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return hydra_compose(config_name=config_name, overrides=list(overrides))


def config_group(group: str) -> dict[str, dict]:
    """The options of a config group in conf/ (``task``, ``model``, ``nie``) by name, as written."""
    options = {}
    for path in sorted((CONF_DIR / group).glob("*.yaml")):
        node = OmegaConf.to_container(OmegaConf.load(path))
        node.pop("defaults", None)
        options[path.stem] = node.get(group, node) if group == "nie" else node  # nie files are @package _global_
    return options


def fail(message) -> NoReturn:
    """The end of every bad input: one line on stderr, exit status 2."""
    lines = [line.strip() for line in str(message).splitlines() if line.strip()]
    print(f"error: {'; '.join(lines)}", file=sys.stderr)
    sys.exit(2)


def run_main(
    main: Callable[[], int | None],
    errors: tuple[type[Exception], ...] = USER_ERRORS,
    config_name: str | None = None,
) -> NoReturn:
    """Run a command's main; the errors it raises for bad input become one line, exit 2.

    ``config_name``: the config the main composes with :func:`compose`, so that
    Hydra's errors about its overrides are one line naming the valid keys too.
    """
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    try:
        with stop_on_sigterm():
            code = main()
    except errors as err:
        fail(err)
    except (HydraException, OmegaConfBaseException) as err:
        if config_name is None or os.environ.get("HYDRA_FULL_ERROR") == "1":
            raise
        fail(hydra_message(err, config_name))
    except KeyboardInterrupt as err:
        _exit_stopped(err)
    except OSError as err:
        if (line := machine_fault(err)) is None:
            raise
        fail(line)
    sys.exit(code or 0)


def hydra_command(
    config_name: str,
    job: Callable[[dict], None],
    errors: tuple[type[Exception], ...] = USER_ERRORS,
    rewrite_argv: Callable[[list[str]], list[str]] | None = None,
    typed: bool = False,
) -> Callable[[], None]:
    """The ``main`` of a Hydra command: ``job`` gets the resolved config as a plain dict, or with
    ``typed`` as its schema's dataclass (``OmegaConf.to_object``: ``cfg.ppo.lr``, checked on the way in).

    ``python -m pkg`` calls the returned function; ``-m`` multiruns, ``--cfg job``
    and launchers work as in any Hydra app.
    """
    import hydra

    @hydra.main(config_path=str(CONF_DIR), config_name=config_name, version_base="1.3")
    def _main(cfg: DictConfig) -> None:
        from hydra.core.hydra_config import HydraConfig

        output_dir = HydraConfig.get().runtime.output_dir
        try:
            with contextlib.suppress(Exception):  # (an interpolation that fails is said below, by to_object)
                note_setting_paths([OmegaConf.to_container(cfg, resolve=True)])
            if typed:
                refuse_unknown_keys(cfg)  # a `+key=` the schema lacks would be dropped without a word
            job(OmegaConf.to_object(cfg) if typed else OmegaConf.to_container(cfg, resolve=True))
        except errors as err:
            remove_hydra_output(output_dir)  # a refused command leaves nothing behind
            fail(err)
        except OSError as err:
            if (line := machine_fault(err)) is None:
                raise
            remove_hydra_output(output_dir)
            fail(line)

    def main() -> None:
        from hydra.errors import HydraException
        from omegaconf.errors import OmegaConfBaseException

        if rewrite_argv is not None:
            sys.argv = [sys.argv[0], *rewrite_argv(sys.argv[1:])]
        # Hydra prints its own errors over several lines and exits 1; told to raise
        # them instead, it lets us say them in one line (unless the user asked for them).
        before = os.environ.get("HYDRA_FULL_ERROR")
        os.environ["HYDRA_FULL_ERROR"] = "1"
        # the paths given on the command line, for a fault before the job starts (Hydra's ${out}/hydra)
        note_setting_paths([a.partition("=")[2] for a in sys.argv[1:] if "=" in a])
        try:
            with stop_on_sigterm():
                _main()
        except (HydraException, OmegaConfBaseException) as err:
            if before == "1":
                raise
            fail(hydra_message(err, config_name))
        except KeyboardInterrupt as err:
            _exit_stopped(err)
        except OSError as err:  # e.g. Hydra's own output folder on a full or read-only disk
            if (line := machine_fault(err)) is None:
                raise
            fail(line)
        finally:  # as it was: a command run in-process (tests) leaves no trace
            if before is None:
                os.environ.pop("HYDRA_FULL_ERROR", None)
            else:
                os.environ["HYDRA_FULL_ERROR"] = before

    return main


def refuse_unknown_keys(cfg: DictConfig, prefix: str = "") -> None:
    """A key that the node's dataclass does not declare (added with ``+key=``) is one line naming the valid ones."""
    import dataclasses

    schema = OmegaConf.get_type(cfg)
    names = [f.name for f in dataclasses.fields(schema)] if dataclasses.is_dataclass(schema) else None
    for key in cfg.keys():
        if names is not None and key not in names:
            raise UsageError(f"unknown setting {prefix}{key}; valid settings here: {', '.join(names)}")
        child = cfg._get_node(key)
        if isinstance(child, DictConfig) and not child._is_missing() and not child._is_none():
            refuse_unknown_keys(child, f"{prefix}{key}.")


def remove_hydra_output(output_dir: str | os.PathLike) -> None:
    """Remove what Hydra wrote for a refused command: its output folder, where it holds nothing else
    than Hydra's own files (``.hydra/``, the job's log), and the folders above it left empty: up to the
    cwd, or outside it those a setting names (``${out}/hydra``: out)."""
    folder = Path(output_dir).resolve()
    here = Path.cwd().resolve()
    if folder == here or here.is_relative_to(folder) or not folder.is_dir():
        return
    entries = list(folder.iterdir())
    if any(not (e.name == ".hydra" or (e.is_file() and e.suffix == ".log")) for e in entries):
        return  # someone else's files too: keep all
    with contextlib.suppress(OSError):
        for entry in entries:
            shutil.rmtree(entry) if entry.is_dir() else entry.unlink()
        folder.rmdir()
        for parent in folder.parents:
            named = str(parent) in _SETTING_PATHS or parent.is_relative_to(here)
            if parent == here or not named or any(parent.iterdir()):
                break
            parent.rmdir()


def hydra_message(err: Exception, config_name: str) -> str:
    """Hydra's own error in one line; an unknown key lists the keys that exist beside it."""
    from omegaconf.errors import ConfigAttributeError, ConfigKeyError

    cause = err.__cause__
    if isinstance(cause, (ConfigAttributeError, ConfigKeyError)) and cause.full_key:
        parent = cause.full_key.rpartition(".")[0]
        valid = _keys_at(config_name, parent)
        listed = f"; valid settings here: {', '.join(valid)}" if valid else ""
        return f"unknown setting {cause.full_key}{listed}"
    if getattr(cause, "full_key", None):  # a value of the wrong type, checked against the config's schema
        return f"{cause.full_key}: {str(cause).strip().splitlines()[0]}"
    lines = [line.strip() for line in str(err).split("Config search path")[0].splitlines()]
    lines = [line for line in lines if line.strip("^ ")]  # drop the caret under the bad character
    return " ".join(line if line.endswith(":") else line + ";" for line in lines).rstrip(";")


def _keys_at(config_name: str, parent: str) -> list[str]:
    """The keys of the default config at ``parent`` ("" for the top), or [] if there are none."""
    try:
        node = compose(config_name)
        node = OmegaConf.select(node, parent) if parent else node
    except Exception:  # the default config itself is broken: no list to offer
        return []
    return [str(k) for k in node.keys()] if OmegaConf.is_dict(node) else []


def code_version() -> str:
    """Which code made a file: the git commit (with ``+dirty`` if tracked files differ from it), else the version.

    Changes under results/ don't count: records are what runs make, not code (a suite tree whose
    old records were removed still runs its commit's code)."""
    import subprocess
    from importlib.metadata import PackageNotFoundError, version

    try:
        pkg = version("pushnav")
    except PackageNotFoundError:
        pkg = "unknown"
    here = Path(__file__).parent
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5
        ).stdout.strip()
        changed = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "--", ":(top)", ":(top,exclude)results"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=5,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        sha, changed = "", ""
    return f"pushnav {pkg}" + (f" git {sha}{'+dirty' if changed else ''}" if sha else "")


def generated_block(readme: str, key: str) -> str | None:
    """The part of a README a command generates: between ``<!-- KEY -->`` and ``<!-- end KEY -->``; None if absent."""
    start, end = f"<!-- {key} -->\n", f"<!-- end {key} -->"
    if start not in readme:
        return None
    return readme.split(start, 1)[1].split(end, 1)[0]


def renew_generated_block(readme_path: Path, key: str, text: str) -> bool:
    """Put ``text`` between ``key``'s markers in the README at ``readme_path``; False if it has none."""
    readme = readme_path.read_text()
    old = generated_block(readme, key)
    if old is None:
        return False
    start = f"<!-- {key} -->\n"
    # atomically, as data.atomic writes (cli sits below data): a temporary of the same name pattern, renamed
    tmp = readme_path.with_name(f".{readme_path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w") as f:
            f.write(readme.replace(start + old, start + text, 1))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, readme_path)
    finally:
        tmp.unlink(missing_ok=True)
    return True


def python_m(args: list[str], log: Path | None = None) -> None:
    """``python -m <args>``, its output to ``log``; a failure raises with the log's last line."""
    command = [sys.executable, "-m", *map(str, args)]
    if log is None:
        done = subprocess.run(command)
    else:
        log.parent.mkdir(parents=True, exist_ok=True)
        with open(log, "a") as out:
            out.write(f"$ {' '.join(command[1:])}\n")
            out.flush()
            done = subprocess.run(command, stdout=out, stderr=subprocess.STDOUT)
    if done.returncode != 0:
        where = f" (see {log})" if log else ""
        if done.returncode < 0:  # killed: its log ends with whatever it printed last, often the command line
            why = f"killed by {signal.Signals(-done.returncode).name}; rerun to resume it"
        else:
            tail = log.read_text().strip().splitlines()[-1:] if log and log.exists() else []
            why = f"exit {done.returncode}: {' '.join(tail)}"
        raise UsageError(f"`python -m {' '.join(map(str, args))}` failed{where}: {why}")

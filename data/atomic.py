"""Files that appear only when complete.

Everything the pipeline writes goes to a hidden temporary name in the same
folder and is renamed into place after it is closed and flushed to disk, so a
crash or a kill never leaves a partial file under a final name.

The writer holds an flock on its temporary while it writes. The kernel drops
that lock when the process ends, killed or not and before it is reaped (a
zombie holds no lock), so a rerun tells stale temporaries from live ones even
with other writers in the same folder. Temporary names also carry the
writer's pid, for people and for the instant between creating and locking.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
from pathlib import Path

from cli import UsageError

TMP_SUFFIX = ".tmp"


def temp_name(final: Path) -> Path:
    return final.with_name(f".{final.name}.{os.getpid()}{TMP_SUFFIX}")


@contextlib.contextmanager
def atomic_path(final: str | Path):
    """Yield a locked temporary path; on success fsync it and rename it to ``final``."""
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_name(final)
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)  # the writer may reopen the path: same file, lock kept
        yield tmp
        os.fsync(fd)  # flushes the file, whichever descriptor wrote it
        os.replace(tmp, final)
    finally:
        tmp.unlink(missing_ok=True)
        os.close(fd)


def write_text_atomic(final: str | Path, text: str) -> None:
    with atomic_path(final) as tmp:
        Path(tmp).write_text(text)


def write_bytes_atomic(final: str | Path, data: bytes) -> None:
    with atomic_path(final) as tmp:
        Path(tmp).write_bytes(data)


def write_image_atomic(final: str | Path, bgr) -> None:
    """An image (BGR, as OpenCV has it) in the format its suffix names, written atomically."""
    import cv2

    ok, encoded = cv2.imencode(Path(final).suffix or ".png", bgr)
    if not ok:
        raise UsageError(f"{final}: OpenCV cannot write {Path(final).suffix!r} images; use .png or .jpg")
    write_bytes_atomic(final, encoded.tobytes())


def save_figure_atomic(fig, final: str | Path, dpi: int = 110) -> None:
    """A matplotlib figure in the format its suffix names, written atomically; the figure is closed."""
    import matplotlib.pyplot as plt

    with atomic_path(final) as tmp:
        fig.savefig(tmp, dpi=dpi, format=Path(final).suffix.lstrip(".") or "png")
    plt.close(fig)


def write_json_atomic(final: str | Path, obj) -> None:
    """``obj`` as strict JSON (no NaN or infinity: a ValueError names the field), written atomically."""
    if (where := non_finite(obj)) is not None:
        raise UsageError(f"{final}: {where} is {_at(obj, where)}, not a finite number; nothing was written")
    write_text_atomic(final, json.dumps(obj, indent=2, sort_keys=True, allow_nan=False) + "\n")


def finite_or_none(obj):
    """A copy of a JSON-like object with every NaN and infinity as None (null): strict JSON."""
    if isinstance(obj, float):
        return obj if obj == obj and obj not in (float("inf"), float("-inf")) else None
    if isinstance(obj, dict):
        return {k: finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_or_none(v) for v in obj]
    return obj


def non_finite(obj, path: str = "") -> str | None:
    """The path (``a.b[3].c``) of the first NaN or infinity in a JSON-like object, None if there is none."""
    if isinstance(obj, float) and (obj != obj or obj in (float("inf"), float("-inf"))):
        return path or "(the value)"
    items = obj.items() if isinstance(obj, dict) else enumerate(obj) if isinstance(obj, (list, tuple)) else ()
    for key, value in items:
        where = non_finite(value, f"{path}[{key}]" if isinstance(key, int) else f"{path}.{key}" if path else str(key))
        if where is not None:
            return where
    return None


def _at(obj, path: str):
    for part in path.replace("[", ".[").split("."):
        if part and part != "(the value)":
            obj = obj[int(part[1:-1])] if part.startswith("[") else obj[part]
    return obj


def remove_stale_temporaries(folder: str | Path) -> list[Path]:
    """Delete temporaries left by writers that are no longer running."""
    return [tmp for tmp in Path(folder).rglob(f".*{TMP_SUFFIX}") if _remove_if_stale(tmp)]


def _remove_if_stale(tmp: Path) -> bool:
    pid = tmp.name.rsplit(".", 2)[-2]
    if not pid.isdigit():
        return False  # not one of ours
    try:
        fd = os.open(tmp, os.O_RDONLY)
    except FileNotFoundError:
        return False  # renamed into place meanwhile
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False  # its writer is alive
        if _running(int(pid)):
            return False  # just created, not locked yet
        tmp.unlink(missing_ok=True)
        return True
    finally:
        os.close(fd)


def _running(pid: int) -> bool:
    """Whether ``pid`` is a running process; a zombie (dead, not yet reaped) is not."""
    if pid == os.getpid():
        return False  # our own unlocked leftovers from an earlier call are stale too
    if os.path.exists("/proc/self/stat"):
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
        except OSError:
            return False
        return stat.rpartition(")")[2].split()[0] not in ("Z", "X")
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@contextlib.contextmanager
def try_lock(path: str | Path, wait: bool = False):
    """Hold an flock on the lock file ``path``; yields False if another process holds it.

    Without ``wait`` it never blocks. The file is removed on release, so no lock
    file outlives its holder (unless killed: then the next holder removes it);
    a waiter that finds it removed takes the new one.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            os.close(fd)
            yield False
            return
        if _same_file(fd, path):
            break
        os.close(fd)  # its holder removed it after we opened it
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())  # who holds it, for the error a second process gets
    try:
        yield True
    finally:
        path.unlink(missing_ok=True)
        os.close(fd)


class FolderInUse(UsageError):
    """Another live process owns the folder (its lock file says which)."""


LOCK_NAME = ".lock"


@contextlib.contextmanager
def own_folder(folder: str | Path, setting: str = "out", lock: str = LOCK_NAME, clean: bool = True):
    """Hold ``folder``'s lock for a whole command (one writer per run folder), and remove the stale
    temporaries of dead writers in it; a second process gets ``FolderInUse`` naming the holder's pid.
    ``lock``: the lock file's name, for commands that may share a folder with another kind (rl.eval
    beside a training run).
    The lock is the kernel's flock: it goes with its holder, killed or not, and the next one takes it."""
    folder = Path(folder)
    with try_lock(folder / lock) as held:
        if not held:
            raise FolderInUse(
                f"{setting}={folder} is in use by pid {lock_holder(folder / lock) or '?'}: wait for it to "
                f"finish, stop it, or use another {setting}="
            )
        if clean:  # (not where another command may be writing beside this one)
            remove_stale_temporaries(folder)
        yield folder


def held_by(path: str | Path) -> int | None:
    """The pid of the live process holding the lock file ``path`` (0 if it wrote none), None if nobody
    holds it. Only looks: takes nothing, removes nothing."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return lock_holder(Path(path)) or 0
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


def lock_holder(path: Path) -> int | None:
    """The pid written in a lock file, if any."""
    try:
        text = Path(path).read_text().strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None


def _same_file(fd: int, path: Path) -> bool:
    try:
        return os.stat(path).st_ino == os.fstat(fd).st_ino
    except FileNotFoundError:
        return False


def sha256_of(path: str | Path, chunk: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()

"""The run directory's lock: one process trains in a run directory at a time (an flock that dies with it).

``<run>/.lock`` holds ``<pid> <host>`` while a process holds the lock and is emptied when it releases it (truncated,
not removed: removing it could race the next holder); a killed process leaves its line but no flock, so
`lock_holder` names a holder only while its flock is held."""

from __future__ import annotations

import contextlib
import fcntl
import os
import socket
from collections.abc import Iterator
from pathlib import Path

from core.run_format import LOCK_FILE
from runtime.runs.errors import RunDirError

_HELD: dict[Path, int] = {}  # run directories this process holds the lock of, with the nesting depth


class RunLocked(RunDirError):
    """Another live process trains in the run directory (it holds the directory's lock)."""


def _holder_text(data: bytes) -> str:
    pid, _, host = data.decode(errors="replace").strip().partition(" ")
    return f"pid {pid} on {host}" if pid and host else f"pid {pid}" if pid else "pid unknown"


def _acquire(path: Path) -> int:
    """Create ``path`` and take its lock file's exclusive flock; the open descriptor (RunLocked when taken)."""
    lock = path / LOCK_FILE
    while True:
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise RunDirError(f"cannot create the run directory {path} ({err.strerror or err})") from None
        try:
            fd = os.open(lock, os.O_CREAT | os.O_RDWR, 0o666)
        except OSError as err:
            raise RunDirError(f"cannot open the run directory's lock file {lock} ({err.strerror or err})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder_text(os.pread(fd, 256, 0))
            os.close(fd)
            raise RunLocked(f"{path} is in use: another process ({holder}) is training this run now; wait for it "
                            "to end, or stop it, then rerun") from None
        except OSError:  # a filesystem without locks (some network mounts): go on unlocked
            pass
        with contextlib.suppress(FileNotFoundError):  # not replaced or removed (a wipe, a failed start) meanwhile
            if os.fstat(fd).st_ino == os.stat(lock).st_ino:
                break
        os.close(fd)
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()} {socket.gethostname()}\n".encode(), 0)
    return fd


@contextlib.contextmanager
def run_lock(path: Path) -> Iterator[None]:
    """Hold the run directory's lock inside the block (created if missing); RunLocked when another process has it.

    An OS lock (flock) on ``<run>/.lock``: it dies with its process, so a SIGKILL never leaves a stale lock.
    Re-entrant within a process (a sweep worker holds it around `train`, which takes it again)."""
    key = Path(path).absolute()
    if key in _HELD:
        _HELD[key] += 1
        try:
            yield
        finally:
            _HELD[key] -= 1
        return
    fd = _acquire(key)
    _HELD[key] = 1
    try:
        yield
    finally:
        del _HELD[key]
        with contextlib.suppress(OSError):
            os.ftruncate(fd, 0)  # released: no holder named (the lock file stays; removing it would race)
        os.close(fd)


def lock_holder(path: Path) -> str | None:
    """Who holds the lock of run directory ``path`` (``pid N on HOST``), or None when no live process does."""
    try:
        fd = os.open(Path(path) / LOCK_FILE, os.O_RDONLY)
    except OSError:
        return None
    try:
        data = os.pread(fd, 256, 0)
        pid, _, host = data.decode(errors="replace").strip().partition(" ")
        if not pid:
            return None  # released (or being taken this instant)
        if host == socket.gethostname() and pid.isdigit():
            try:
                os.kill(int(pid), 0)
            except ProcessLookupError:
                return None  # killed: its lock died with it
            except PermissionError:
                pass
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return _holder_text(data)
        except OSError:
            return None
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)

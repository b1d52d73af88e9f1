"""A run directory's ``.lock`` holds what the README and core/run_format.py say: ``<pid> <host>`` while a process
holds the lock, nothing once it is released, and a killed holder's line with no lock behind it."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

from core.run_format import LOCK_FILE
from runtime.runs import lock_holder, run_lock

HOLD = ("import sys; from pathlib import Path; from runtime.runs import run_lock\n"
        "with run_lock(Path(sys.argv[1])):\n    print('held', flush=True); sys.stdin.read()")
"""A child that holds a run directory's lock until its stdin closes."""


def _holder(path: Path) -> subprocess.Popen[str]:
    child = subprocess.Popen([sys.executable, "-c", HOLD, str(path)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                             text=True)
    assert child.stdout is not None and child.stdout.readline().strip() == "held"
    return child


def test_the_lock_file_names_its_holder_while_held_and_is_empty_after(tmp_path):
    run = tmp_path / "run"
    child = _holder(run)
    try:
        assert (run / LOCK_FILE).read_text() == f"{child.pid} {socket.gethostname()}\n"
        assert lock_holder(run) == f"pid {child.pid} on {socket.gethostname()}"
    finally:
        child.communicate("")  # released: the block ends normally
    assert child.returncode == 0
    assert (run / LOCK_FILE).is_file() and (run / LOCK_FILE).read_text() == ""
    assert lock_holder(run) is None


def test_in_process_the_same(tmp_path):
    run = tmp_path / "run"
    with run_lock(run):
        assert (run / LOCK_FILE).read_text() == f"{os.getpid()} {socket.gethostname()}\n"
    assert (run / LOCK_FILE).read_text() == "" and lock_holder(run) is None


def test_a_killed_holder_leaves_its_line_but_no_lock(tmp_path):
    run = tmp_path / "run"
    child = _holder(run)
    child.send_signal(signal.SIGKILL)
    child.wait()
    assert (run / LOCK_FILE).read_text() == f"{child.pid} {socket.gethostname()}\n"
    assert lock_holder(run) is None
    with run_lock(run):  # free: the next process takes it and names itself
        assert (run / LOCK_FILE).read_text() == f"{os.getpid()} {socket.gethostname()}\n"


def test_the_docs_say_so():
    root = Path(__file__).resolve().parents[2]
    (line,) = [ln for ln in (root / "README.md").read_text().splitlines() if ln.strip().startswith(LOCK_FILE + " ")]
    assert '"<pid> <host>"' in line and "emptied when it releases" in line
    source = (root / "core" / "run_format.py").read_text()
    doc = " ".join(source.split(f'LOCK_FILE = "{LOCK_FILE}"\n', 1)[1].split('"""')[1].split())
    assert "``<pid> <host>``" in doc and "emptied when the lock is released" in doc

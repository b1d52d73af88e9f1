"""Stops that keep work: SIGINT and SIGTERM end a run at its next rollout boundary with a checkpoint.

The first signal only asks (`StopRequest.signal`); the session checks at each rollout boundary, writes a
checkpoint there and raises `RunStopped`, whose message says exactly what was kept. A second signal raises
KeyboardInterrupt at once (the run keeps its last checkpoint). A signal whose handler is SIG_IGN stays ignored
(a sweep's workers ignore the terminal's SIGINT: their driver stops them with SIGTERM).
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Iterator
from pathlib import Path
from types import FrameType
from typing import Any

EXIT_STOPPED = 75
"""Exit status of a run stopped by a signal after writing its checkpoint (sysexits' EX_TEMPFAIL: rerun to resume);
a second signal's immediate stop exits 128 + the signal's number (130 for SIGINT, 143 for SIGTERM)."""
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class RunStopped(Exception):
    """A run stopped by a signal; ``checkpoint_step`` is the step a rerun resumes from (None: it starts at 0)."""

    def __init__(self, path: Path, signal_name: str, step: int, checkpoint_step: int | None,
                 immediate: bool = False) -> None:
        self.path, self.signal_name, self.step = path, signal_name, step
        self.checkpoint_step, self.immediate = checkpoint_step, immediate
        super().__init__(self.describe())

    @property
    def exit_code(self) -> int:
        """`EXIT_STOPPED` after a checkpoint at the stop; 128 + the signal number for an immediate stop."""
        if not self.immediate:
            return EXIT_STOPPED
        return 128 + int(getattr(signal, self.signal_name, signal.SIGINT))

    def describe(self) -> str:
        """One line: what stopped the run, what was kept and what a rerun does."""
        how = "a second " + self.signal_name if self.immediate else self.signal_name
        if self.checkpoint_step is None:
            kept = f"no checkpoint was written, so steps 0-{self.step} are lost; a rerun starts from step 0"
        elif not self.immediate:
            kept = f"checkpoint at step {self.checkpoint_step} written; rerun the same command to resume"
        else:
            lost = f", steps {self.checkpoint_step}-{self.step} are lost" if self.step > self.checkpoint_step else ""
            kept = f"the checkpoint at step {self.checkpoint_step} is kept{lost}; rerun the same command to resume"
        return f"{self.path}: stopped by {how} at step {self.step}: {kept}"


class StopRequest:
    """The signals asking this process's run to stop: the first one's name, once one arrived."""

    def __init__(self) -> None:
        self.signal: str | None = None
        self.step: Any = None
        """A callable giving the run's current step, for the notice printed when a signal arrives (optional)."""

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        name = signal.Signals(signum).name
        if self.signal is not None:  # the second signal: stop at once
            raise KeyboardInterrupt
        self.signal = name
        at = f" at step {self.step()}" if callable(self.step) else ""
        # os.write, not print: a handler may run while the main thread is inside a print
        os.write(2, f"\n[stop] {name} received{at}: finishing the current step and writing a checkpoint "
                    f"(send it again to stop at once, keeping only the last checkpoint)\n".encode())


@contextlib.contextmanager
def stop_on_signals() -> Iterator[StopRequest]:
    """Within the block, SIGINT and SIGTERM ask for a stop (`StopRequest`) instead of ending the process.

    Re-entrant: an inner block shares the outer block's request (``harness run`` over several tasks). Outside
    the main thread (where no handler can be set) the request simply never fills."""
    global _ACTIVE
    if _ACTIVE is not None:
        yield _ACTIVE
        return
    request = StopRequest()
    saved: dict[signal.Signals, Any] = {}
    if threading.current_thread() is threading.main_thread():
        for sig in STOP_SIGNALS:
            if signal.getsignal(sig) is signal.SIG_IGN:
                continue
            saved[sig] = signal.signal(sig, request._handle)
    _ACTIVE = request
    try:
        yield request
    finally:
        _ACTIVE = None
        for sig, old in saved.items():
            signal.signal(sig, old)


_ACTIVE: StopRequest | None = None

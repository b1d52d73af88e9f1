"""The run directory's errors: every one is a one-line message the CLI prints with exit status 2."""

from __future__ import annotations


class RunDirError(RuntimeError):
    """A run directory that cannot be used as asked (different config, corrupt checkpoint...)."""


class CheckpointDamaged(RunDirError):
    """A checkpoint whose files do not match the sizes and sha256 digests its state.json lists."""


class RunWriteError(RunDirError):
    """The run directory could not be written (a full disk, a read-only folder); the run resumes once it can be."""

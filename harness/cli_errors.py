"""What the ``harness`` command line treats as a user error (one line on stderr, exit status 2) and how it words one:
a missing weight file's hint names the way the command at hand takes a path."""

from __future__ import annotations

import importlib
import sys


class CliError(Exception):
    """A user error: printed as one line, exit status 2."""


USER_ERRORS = ("core.config:ConfigError", "core.registry:UnknownNameError", "runtime.runs.errors:RunDirError",
               "vlm.backbones.weights:MissingWeightsError", "vlm.backbones.checkpoint:WeightsFileError",
               "core.assets:AssetError")
"""The errors a user's input causes (one line, exit 2; `CliError` too), as ``module:Class``."""

RUN_COMMANDS = ("run", "probe", "sweep")
"""Commands that take an explicit weights path as a ``--set`` of the run config (``vlm.weights=PATH``)."""


def user_errors() -> tuple[type[BaseException], ...]:
    """`USER_ERRORS` whose module is loaded (an error of a module never imported was not raised; importing one now
    would cost a torch import), and `CliError`. Evaluated only when an exception reaches `main`."""
    found: list[type[BaseException]] = [CliError]
    for path in USER_ERRORS:
        module, _, name = path.partition(":")
        if module in sys.modules:
            found.append(getattr(importlib.import_module(module), name))
    return tuple(found)


def error_text(err: BaseException, command: str) -> str:
    """A user error's message for ``harness <command>``: a missing weight file's hint (on one line) names the way that
    command takes a path (``harness weights path --weights``, a run's ``--set vlm.weights=PATH``, or the variable)."""
    from harness.files_cli import one_line
    from vlm.backbones.weights import MissingWeightsError

    if not isinstance(err, MissingWeightsError):
        return str(err)
    if command == "weights":
        return one_line(err)
    return one_line(err.for_run() if command in RUN_COMMANDS else err.with_override(None))

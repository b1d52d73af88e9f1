"""The reduced agent settings of the oracle study and the oracle ladders (grids ``oracle``, ``oracle-ladder``,
``oracle-ladder-code``), and the report command their benchmarks end with: one home for the scripts that share
them (``benchmarks/oracle_study.py``, ``benchmarks/oracle_ladder.py``)."""

from __future__ import annotations

REDUCED = {
    # agent: the paper's TQC with smaller nets and batches and 4 (not 16) gradient steps per 16 transitions
    "env.n_envs": "4", "agent.net_arch": "64,64", "agent.batch_size": "128", "agent.gradient_steps": "4",
    "agent.learning_starts": "2000", "agent.buffer_size": "100000",
    "eval.every": "10000", "eval.episodes": "10", "checkpoint.every": "25000",
    # MVR: refit every 10^4 steps (the paper: 10^5, one refit in this budget), smaller f, fewer epochs
    "mvr.update_every": "10000", "mvr.hidden": "128", "mvr.embed_dim": "64", "mvr.pairs_per_epoch": "2560",
    "mvr.max_epochs": "10", "mvr.render_every": "3",
    "log.progress": "false", "log.tensorboard": "false",
}
"""``--set`` overrides of every run of the oracle study and the first ladder, so that they fit on 2 cores."""

CODE_REDUCED = {k: v for k, v in REDUCED.items() if k != "mvr.max_epochs"}
"""The code-calibration ladder's settings: the first ladder's, but f's fits not capped at 10 epochs, so MVR's
minimum of 10^4 updates (its code's) acts; the D-paper arm sets the cap itself, as the first ladder ran."""

REPORT_FORMATS = ("md", "csv", "png", "latex")


def report_argv(out: str, report_dir: str) -> list[str]:
    """``harness report`` of a study's runs into its report folder, in every format."""
    return ["report", out, "--out", report_dir, *(x for f in REPORT_FORMATS for x in ("--format", f))]

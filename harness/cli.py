"""The ``harness`` command line: list, run, show, config, report, analyze, inspect, sweep, probe, doctor, weights.

The parser is built from light modules only, and only the chosen command's module is imported (a run's torch, JAX
and MuJoCo after parsing), so ``harness --help`` and ``harness list`` answer at once; `LAZY_COMMANDS` stand in for
the commands whose arguments come from heavy packages until one of them is chosen.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from core.config import parse_set_args, writable_dir
from harness.cli_errors import CliError, error_text, user_errors
from harness.config_cli import add_config_cli, cmd_config
from harness.list_cli import add_list_cli, cmd_list
from runtime.agent_kinds import agent_names

EPILOG = """examples:
  harness list tasks --suite cw10
  harness run --method task-only --suite cw10 --task window-close --seed 0 --steps 20000
  harness run --method task-only --suite cw10 --budget smoke          # every CW10 task, one after another
  harness run --suite cw10 --task hammer --set agent.batch_size=512 --set eval.every=50000
  harness show runs/cw10/window-close/task-only/seed0
  harness analyze runs/cw10/window-close/mvr/seed0 --episodes 100   # reward-quality tables, |r_VLM| decay
  harness inspect runs/cw10/window-close/mvr/seed0 --k 8             # top/bottom-ranked frames, D_ref strips
  harness config                                                        # every --set key with its default
  harness config mvr.                                                   # those containing mvr. (or a glob)
  harness probe --task window-close --method mvr --backbone synthetic   # a reward's signal, before any RL
  harness doctor                    # devices, GL, weights, assets and versions a run here would use; what is missing
"""


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (``harness run: error: ...``) with exit status 2, like the
    CLI's own errors, instead of argparse's usage block; subcommand parsers inherit it."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _int_at_least(low: int, what: str) -> Callable[[str], int]:
    """An argparse ``type``: an integer >= ``low`` (argparse names the flag: ``argument --at-step: ...``)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = low - 1
        if value < low:
            raise argparse.ArgumentTypeError(f"must be an integer >= {low} ({what}), got {text!r}")
        return value

    return parse


LAZY_COMMANDS = {
    "sweep": "run a grid of runs (tasks x methods x variants x seeds...) locally or on Ray",
    "probe": "judge a reward method's signal on scripted episodes of known progress, before any RL",
}
"""Commands whose parser needs a heavy package (the sweep's, the probe's), with their one-line help: until one is
chosen, ``harness --help`` lists it from here and imports nothing of it."""


def _parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of every command; of `LAZY_COMMANDS`, only ``command`` gets its arguments (the others a stub)."""
    p = OneLineParser(
        prog="harness", description="mvr-harness: train and evaluate RL agents with VLM rewards.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    add_list_cli(sub)

    run = sub.add_parser("run", help="train and evaluate one run (or every task of a suite)",
                         formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    run.add_argument("--method", default=argparse.SUPPRESS,  # absent unless typed: a --set may give it instead
                     help="reward method (harness list methods) (default: task-only)")
    run.add_argument("--variant", default=None, help="named variant of the method (harness list variants)")
    run.add_argument("--suite", default=argparse.SUPPRESS, help="task suite (harness list suites) (default: cw10)")
    run.add_argument("--task", default=None, help="task of the suite; omitted: every task of the suite in turn")
    run.add_argument("--seed", type=int, default=argparse.SUPPRESS, help="run seed (default: 0)")
    run.add_argument("--steps", type=int, default=None, help="total environment steps (default: the budget's)")
    run.add_argument("--budget", choices=("paper", "smoke", "custom"), default=None,
                     help="paper: the task's paper budget; smoke: a few thousand steps")
    run.add_argument("--agent", choices=agent_names(), default=None,
                     help="agent (default tqc; harness list agents)")
    run.add_argument("--backend", choices=("sbx", "sb3"), default=None, help="agent implementation (default sbx)")
    run.add_argument("--backbone", default=None, help="VLM backbone for VLM methods (harness list backbones)")
    run.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                     help="override any config field by its dotted key (repeatable; harness config lists them)")
    run.add_argument("--config", default=None, help="TOML or JSON file of config overrides")
    run.add_argument("--out", default=None, help="root directory of run directories (default runs)")
    run.add_argument("--force", action="store_true", help="delete an existing run directory and start over")

    show = sub.add_parser("show", help="config, progress, last evaluation and status of a run directory")
    show.add_argument("run_dir", help="a run directory (or a folder of them)")

    add_config_cli(sub)

    rep = sub.add_parser("report", help="tables, aggregate metrics and plots from run directories",
                         formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    rep.add_argument("runs_dir", help="root folder of run directories")
    rep.add_argument("--format", dest="formats", action="append", default=None,
                     help="md, latex, csv, png or pdf (repeatable; default md)")
    rep.add_argument("--out", default=None, help="write the report files here (default: print Markdown only)")
    rep.add_argument("--with-references", default=None,
                     help="published reference rows beside ours: paper, tdmpc2, humanoidbench, simbav2, published, all")
    rep.add_argument("--check", action="store_true",
                     help="fail when a cell has fewer seeds than --min-seeds, mixes env versions or budgets, "
                          "or holds runs whose VLM reward never acted")
    rep.add_argument("--min-seeds", type=_int_at_least(1, "seeds per cell"), default=None,
                     help="seeds each reported cell must have")
    rep.add_argument("--at-step", type=_int_at_least(0, "an environment step"), default=None,
                     help="score runs at this step instead of their last eval")
    rep.add_argument("--normalise", default="max-return", choices=("max-return", "random-success"),
                     help="returns as scores for aggregates and profiles: return / max_return (default, the paper's) "
                          "or (R - R_random) / (R_success_bar - R_random) (HumanoidBench, SimBa)")
    rep.add_argument("--metric", default="auto", choices=("auto", "return", "success"),
                     help="what tables, curves and aggregates show: each task's own metric, episode returns "
                          "(eval.csv return_mean, on any suite) or success rates (tasks with a success flag)")
    rep.add_argument("--wandb", action="store_true",
                     help="also log the report's figures and tables to a W&B run (needs --out; adds png)")
    rep.add_argument("--wandb-project", default="mvr-harness", help="W&B project of --wandb")
    rep.add_argument("--wandb-mode", default="offline", choices=("offline", "online"),
                     help="offline: under OUT/wandb, for a later `wandb sync`")

    ana = sub.add_parser("analyze", help="reward-signal quality of trained runs: the paper's correlation tables and "
                                         "the |r_VLM| decay", formatter_class=argparse.ArgumentDefaultsHelpFormatter,
                         description="Roll out a trained run's policy (its evaluation protocol), film every episode "
                                     "from the method's views with the run's backbone and write the paper's "
                                     "reward-quality tables (Markdown + LaTeX) and the |r_VLM| decay curve.")
    ana.add_argument("run_dirs", nargs="+", metavar="RUN_DIR", help="run directories (several: one table row each)")
    ana.add_argument("--episodes", type=_int_at_least(1, "episodes to roll out"), default=100,
                     help="episodes per run")
    ana.add_argument("--checkpoint", default=None,
                     help="checkpoint folder (checkpoint, checkpoint.prev, or a path); default: the newest intact one")
    ana.add_argument("--out", default=None, help="output folder (default: RUN_DIR/analysis; several runs: required)")

    ins = sub.add_parser("inspect", help="top-/bottom-ranked frames by r_task and the shaped reward, and the "
                                         "method's reference set, as PNG and HTML",
                         formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ins.add_argument("run_dir", metavar="RUN_DIR", help="a run directory")
    ins.add_argument("--k", type=_int_at_least(1, "frames per row"), default=8, help="frames per ranking")
    ins.add_argument("--episodes", type=_int_at_least(1, "episodes"), default=20,
                     help="the latest N recordings, or N rollouts when the run has none")
    ins.add_argument("--checkpoint", default=None,
                     help="checkpoint folder (checkpoint, checkpoint.prev, or a path); default: the newest intact one")
    ins.add_argument("--view", default=None, help="camera view of the frames (default: the method's first view)")
    ins.add_argument("--min-gap", type=_int_at_least(0, "steps"), default=10,
                     help="chosen states of one episode are at least this many steps apart")
    ins.add_argument("--out", default=None, help="output folder (default: RUN_DIR/inspect)")

    if command == "sweep":
        from harness.sweep import SWEEP_EPILOG, add_sweep_arguments

        swp = sub.add_parser("sweep", help=LAZY_COMMANDS["sweep"],
                             description="Expand a grid to runs with stable ids, skip complete ones, run the rest.",
                             epilog=SWEEP_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
        add_sweep_arguments(swp)
    else:
        sub.add_parser("sweep", help=LAZY_COMMANDS["sweep"])

    _add_optional_commands(sub, command)
    return p


def _add_optional_commands(sub: Any, command: str | None) -> None:
    """The file commands (assets, weights), doctor and probe (a stub unless it is ``command``)."""
    from harness.doctor import add_doctor_cli
    from harness.files_cli import add_file_commands

    add_file_commands(sub)
    add_doctor_cli(sub)
    if command == "probe":
        from harness.probe.command import add_probe_cli

        add_probe_cli(sub)
    else:
        sub.add_parser("probe", help=LAZY_COMMANDS["probe"])


def command_of(argv: Sequence[str]) -> str | None:
    """The command an argv names: its first word that is not an option (the top-level parser takes only -h)."""
    return next((a for a in argv if not a.startswith("-")), None)


RUN_FLAG_KEYS = (("method", "method"), ("variant", "variant"), ("suite", "suite"), ("task", "task"), ("seed", "seed"),
                 ("steps", "steps"), ("budget", "budget"), ("agent", "agent.name"), ("backend", "agent.backend"),
                 ("backbone", "vlm.backbone"), ("out", "out"))
"""``harness run`` flags and the config key each sets (a ``--set`` of that key must not contradict the flag)."""


def _same_value(key: str, a: Any, b: Any) -> bool:
    """``a`` and ``b`` are one value of ``key`` once parsed to its type (``1000`` and ``1_000`` are)."""
    from core.config import ConfigError, parse_value
    from runtime.config import all_keys

    typ = next((t for k, t, _, _ in all_keys() if k == key), str)
    try:
        return bool(parse_value(key, typ, a) == parse_value(key, typ, b))
    except ConfigError:
        return False


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    o: dict[str, Any] = {}
    typed: dict[str, str] = {}  # key -> the flag that set it
    for name, key in RUN_FLAG_KEYS:
        value = getattr(args, name, None)
        if value is not None:
            o[key] = value
            typed[key] = f"--{name} {value}"
    sets = parse_set_args(args.sets)
    for key, raw in sets.items():
        if key in typed and not _same_value(key, raw, o[key]):
            raise CliError(f"--set {key}={raw} contradicts {typed[key]}; give {key} once")
    o.update(sets)
    return o


def cmd_run(args: argparse.Namespace) -> int:
    import tasks
    from runtime.config import resolve_config
    from runtime.stops import EXIT_STOPPED, stop_on_signals
    from runtime.training import train

    overrides = _overrides(args)
    suite = str(overrides.get("suite", "cw10"))
    task = overrides.get("task")
    task_names = [str(task)] if task else [t.name for t in tasks.suite_tasks(suite)]
    results = []
    stopped = False
    with stop_on_signals() as stop:  # one request for every task: a stop after a task's end starts no other
        for i, name in enumerate(task_names):
            spec = tasks.get_task(suite, name)
            cfg = resolve_config({**overrides, "task": name}, args.config, paper_budget=spec.paper_budget)
            results.append(train(cfg, force=args.force))
            if stop.signal is not None and i + 1 < len(task_names):
                print(f"[stop] {stop.signal}: {name} is complete; not started: {', '.join(task_names[i + 1:])} "
                      "(rerun the same command to go on)", file=sys.stderr)
                stopped = True
                break
    for r in results:
        final = ", ".join(f"{k}={v:.3f}" for k, v in r.final.items() if v is not None)
        print(f"[{r.status}] {r.path}  steps={r.steps}  {final}")
        if r.no_op:
            print(f"[no-op] {r.path}: {r.no_op}")
    print(f"results: {', '.join(str(r.path) for r in results)}  (harness show DIR for details)")
    return EXIT_STOPPED if stopped else 0  # a stop that came as the last run completed left nothing undone


def cmd_show(args: argparse.Namespace) -> int:
    from harness.show import show

    print(show(Path(args.run_dir)))
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from reports import build_report

    if args.out is not None:
        writable_dir("--out", args.out)
    formats = list(args.formats or ["md"])
    if args.wandb:
        if args.out is None:
            raise CliError("--wandb logs the report's files and needs --out DIR to write them")
        formats += [f for f in ("md", "csv", "png") if f not in formats]
    try:
        result = build_report(Path(args.runs_dir), Path(args.out) if args.out else None,
                              formats=tuple(formats), with_references=args.with_references,
                              check=args.check, min_seeds=args.min_seeds, at_step=args.at_step,
                              normalisation=args.normalise, metric=args.metric)
    except (ValueError, KeyError, FileNotFoundError, NotADirectoryError) as err:
        raise CliError(str(err).strip("'\"")) from None
    print(result.markdown)
    for path in result.paths:
        print(f"wrote {path}", file=sys.stderr)
    if args.wandb:
        from harness.report_wandb import ReportWandbError, log_report

        config = {"runs_dir": str(Path(args.runs_dir).resolve()), "metric": args.metric, "at_step": args.at_step,
                  "normalise": args.normalise, "min_seeds": args.min_seeds, "with_references": args.with_references}
        try:
            where = log_report(result.paths, result.markdown, Path(args.out), config=config,
                               project=args.wandb_project, mode=args.wandb_mode)
        except ReportWandbError as err:
            raise CliError(str(err)) from None
        print(f"W&B ({args.wandb_mode}): {where}", file=sys.stderr)
    return 0


def _progress(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def cmd_analyze(args: argparse.Namespace) -> int:
    from harness.analysis import analyze, markdown_report

    if args.out is not None:
        writable_dir("--out", args.out)
    runs, paths = analyze([Path(p) for p in args.run_dirs], episodes=args.episodes, checkpoint=args.checkpoint,
                          out=Path(args.out) if args.out else None, log=_progress)
    print(markdown_report(runs))
    for path in paths:
        _progress(f"wrote {path}")
    return 0


def cmd_inspect(args: argparse.Namespace) -> int:
    from harness.inspection import inspect_run

    if args.out is not None:
        writable_dir("--out", args.out)
    paths = inspect_run(Path(args.run_dir), k=args.k, episodes=args.episodes, out=Path(args.out) if args.out else None,
                        checkpoint=args.checkpoint, view=args.view, min_gap=args.min_gap, log=_progress)
    for path in paths:
        print(f"wrote {path}")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from harness import sweep

    try:
        return sweep.cmd_sweep(args)
    except sweep.SweepError as err:
        raise CliError(str(err)) from None


COMMANDS = {"list": cmd_list, "run": cmd_run, "show": cmd_show, "config": cmd_config, "report": cmd_report,
            "sweep": cmd_sweep, "analyze": cmd_analyze, "inspect": cmd_inspect}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = _parser(command_of(argv)).parse_args(argv)
    handler = COMMANDS.get(args.command) or args.handler  # every other command sets one (set_defaults)
    try:
        return int(handler(args) or 0)
    except user_errors() as err:  # evaluated only when an exception comes
        if os.environ.get("MVR_HARNESS_DEBUG"):
            raise
        print(f"harness {args.command}: error: {_one_line(error_text(err, args.command))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # outside a run's training (a run's stop is a RunStopped)
        print(f"\nharness {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as err:  # a bug or an unforeseen failure: still one line, the traceback on request
        from runtime.stops import RunStopped  # (imported by then: only a run raises it)

        if isinstance(err, RunStopped):  # a signal's stop: what was kept, and the stop's exit status
            print(f"\n[stopped] {err}", file=sys.stderr)
            return err.exit_code
        if os.environ.get("MVR_HARNESS_DEBUG"):
            raise
        print(f"harness {args.command}: error: {type(err).__name__}: {_one_line(str(err))} "
              "(set MVR_HARNESS_DEBUG=1 for the traceback)", file=sys.stderr)
        return 1


def _one_line(text: str) -> str:
    """A message's lines joined into one (an error is one line on stderr)."""
    return " ".join(line.strip() for line in text.splitlines() if line.strip())


if __name__ == "__main__":
    sys.exit(main())

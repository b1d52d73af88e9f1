"""The ``harness probe`` command line: flags, progress, the printed table and the files written."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from core.config import parse_set_args

EPILOG = """examples:
  harness probe --suite cw10 --task window-close --method mvr --backbone synthetic
  harness probe --suite cw10 --method vlm-rm --backbone clip:ViT-B-32/openai --out probe/vlm-rm
  harness probe --task window-close --method mvr --set synthetic.progress=null         # the null reference
  harness probe --checkpoint runs/cw10/window-close/mvr/seed0        # + the run's learned f and r_VLM

Probe sets (scripted experts, the expert stopped early and with action noise, random actions) are played once
per task and cached under $MVR_HARNESS_CACHE/probe (default ~/.cache/mvr-harness/probe)."""


def _names(text: str) -> list[str]:
    return [x.strip() for x in text.split(",") if x.strip()]


def add_probe_cli(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``probe`` to argparse subparsers; ``args.handler(args)`` runs it."""
    p = subparsers.add_parser(
        "probe", help="judge a reward method's signal on scripted episodes of known progress, before any RL",
        description="Score a fixed, graded set of episodes per task (scripted experts, their corruptions, random "
                    "actions) through the method's own reward path and measure the score against success, "
                    "progress and return, per task and per view.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--suite", default="cw10", help="task suite (default cw10)")
    p.add_argument("--task", dest="tasks", type=_names, default=None,
                   help="task(s) of the suite, comma-separated (default: every task)")
    p.add_argument("--method", default=None,
                   help="reward method (default: the first registered method that films; harness list methods)")
    p.add_argument("--variant", default=None, help="variant of the method")
    p.add_argument("--backbone", default=None, help="VLM backbone (default: the method's; harness list backbones)")
    p.add_argument("--views", type=_names, default=None,
                   help="camera views to film from, comma-separated (default: the method's views)")
    p.add_argument("--prompt", default=None, help="text prompt instead of the task's")
    p.add_argument("--checkpoint", default=None, metavar="RUN_DIR",
                   help="a trained run: its config, backbone and learned signals (f, r_VLM) instead of a fresh method")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override a run-config field (repeatable; harness config lists them)")
    p.add_argument("--out", default=None, help="write the tables (md, tex, csv), probe.json and one PNG per task here")
    p.add_argument("--cache", default=None, help="probe-set cache folder (default $MVR_HARNESS_CACHE/probe)")
    p.add_argument("--refresh", action="store_true", help="play the probe sets again instead of reading the cache")
    p.add_argument("--workers", type=int, default=None, help="processes that play missing probe sets (default: cores)")
    p.add_argument("--no-fit", dest="fit", action="store_false",
                   help="skip fitting the method's reward on the probe set for its amplitude (MVR at the code's "
                        "calibration fits 10^4 updates: minutes on a CPU)")
    p.add_argument("--save-reward", default=None, metavar="DIR",
                   help="save each task's reward fitted on the probe set to DIR/<suite>/<task>; a run keeps it from "
                        "step 0 with --set reward_from=DIR/<suite>/<task> (no refit, no relabel)")
    p.set_defaults(handler=run_probe_cli)
    return p


def run_probe_cli(args: argparse.Namespace) -> int:
    from harness.probe.report import plot_task, signal_table, write
    from harness.probe.run import probe

    sets = parse_set_args(args.sets)
    if args.variant is not None:
        sets["variant"] = args.variant
    result = probe(suite=args.suite, tasks=args.tasks, method=args.method, backbone=args.backbone, views=args.views,
                   prompt=args.prompt, sets=sets, checkpoint=Path(args.checkpoint) if args.checkpoint else None,
                   cache=Path(args.cache) if args.cache else None, refresh=args.refresh, workers=args.workers,
                   fit=args.fit, save_reward=Path(args.save_reward) if args.save_reward else None)
    print(signal_table(result.rows).to_markdown())
    print(result.summary)
    for t in result.tasks:
        if t.amplitude is not None:
            print(t.amplitude.line().removeprefix("[probe] "))
    if args.out:
        out = Path(args.out)
        meta = {"what": result.what, "seconds": result.seconds,
                "sets": {t.probe.task: {"recipe": t.probe.recipe.__dict__, "notes": t.probe.notes,
                                        "env_version": t.probe.env_version} for t in result.tasks}}
        files = write(out, result.rows, [t.probe for t in result.tasks], result.summary, meta,
                      amplitudes=[t.amplitude for t in result.tasks if t.amplitude is not None])
        for t in result.tasks:
            files.append(plot_task(t.probe, t.signals, out / f"{t.probe.task.replace('/', '_')}.png",
                                   f"{t.probe.task}: {result.what}"))
        print(f"wrote {len(files)} files to {out}/")
    else:
        print("(--out DIR writes the tables as Markdown, LaTeX and CSV, probe.json and one plot per task)")
    return 0

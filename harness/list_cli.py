"""``harness list KIND``: one registry, a line per entry; each imported only when listed, and none imports torch,
JAX or an agent library (tasks bring MuJoCo, methods name their torch classes by path)."""

from __future__ import annotations

import argparse
from typing import Any

from harness.cli_errors import CliError

LIST_KINDS = ("suites", "tasks", "methods", "variants", "agents", "backbones", "encoders")


def add_list_cli(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``list`` to argparse subparsers."""
    ls = subparsers.add_parser("list", help="list suites, tasks, methods, variants, agents, backbones or encoders")
    ls.add_argument("kind", nargs="?", default="tasks", choices=LIST_KINDS, help="what to list (default: tasks)")
    ls.add_argument("--suite", help="only the tasks of this suite")
    return ls


def cmd_list(args: argparse.Namespace) -> int:
    """Print one registry (imported now: tasks and methods without torch, agents without their libraries)."""
    rows: list[tuple[str, str]] = []
    if args.kind in ("suites", "tasks"):
        import tasks

        if args.kind == "suites":
            rows = [(e.name, e.description) for e in tasks.SUITES.entries()]
        else:
            specs = tasks.suite_tasks(args.suite) if args.suite else [e.obj for e in tasks.TASKS.entries()]
            rows = [(t.key, f"{t.metric:<7} {t.paper_budget:>10,} steps  \"{t.prompt}\"") for t in specs]
    elif args.kind in ("methods", "variants"):
        from methods import METHODS

        if args.kind == "methods":
            rows = [(e.name, e.description) for e in METHODS.entries()]
        else:
            rows = [(i.name, ", ".join(i.variants) or "(none)") for i in METHODS.infos()]
    elif args.kind == "agents":
        from runtime.agent_kinds import AGENTS

        rows = [(e.name, e.description) for e in AGENTS.entries()]
    elif args.kind == "backbones":
        try:
            from vlm.backbones import BACKBONES
        except ImportError:
            raise CliError("no backbones are installed in this version of the harness") from None
        rows = [(e.name, e.description) for e in BACKBONES.entries()]
    elif args.kind == "encoders":
        from vlm.encoders import CLIP_PATTERN, ENCODERS

        rows = [(e.name, e.description) for e in ENCODERS.entries()]
        rows.append((CLIP_PATTERN, "open_clip image tower of any CLIP backbone, normalised (obs.visual=clip:...)"))
    width = max((len(r[0]) for r in rows), default=0)
    for name, desc in rows:
        print(f"{name:<{width}}  {desc}")
    return 0

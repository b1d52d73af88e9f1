"""Add meta.json's ``task`` and ``method`` entries (schema 2) to run directories written before they existed.

``python -m harness.migrate RUNS_DIR [--dry-run]``. Reports read task facts (metric, max_return, success bar,
title, group) and the method's title and column order from meta.json only, and refuse a run without them;
this fills them in from today's task and method registries, and says so in ``meta.json``'s ``migrated``
record. The run's config, evaluations and checkpoints are not touched.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from core.registry import UnknownNameError
from runtime.runs import LABEL_SEP, META_SCHEMA, RunDirError, atomic_write_json, method_meta, read_json, task_meta


def run_dirs(root: Path) -> list[Path]:
    """Run directories under ``root`` (a ``config.json``, outermost only), sorted."""
    dirs = sorted(p.parent for p in root.rglob("config.json"))
    found = set(dirs)
    return [d for d in dirs if not any(a in found for a in d.parents)]


def _variant_and_label(cfg: dict[str, Any]) -> tuple[str | None, str | None]:
    """The method's variant and the sweep label; configs before the split joined them (``views-2+w=0.5``)."""
    variant, label = cfg.get("variant") or None, cfg.get("label") or None
    if label is None and variant and LABEL_SEP in variant:
        variant, _, label = variant.partition(LABEL_SEP)
        variant = None if variant == "default" else variant
    return variant, label


def backfill_meta(run: Path, *, dry_run: bool = False) -> bool:
    """Add the missing ``task``/``method`` entries to ``run/meta.json``; True when something was (or would be) added."""
    from tasks import get_task

    meta = read_json(run / "meta.json") if (run / "meta.json").is_file() else {}
    if isinstance(meta.get("task"), dict) and isinstance(meta.get("method"), dict):
        return False
    cfg = read_json(run / "config.json")
    spec = get_task(cfg["suite"], cfg["task"])
    entries: dict[str, Any] = {}
    if not isinstance(meta.get("task"), dict):
        entries["task"] = task_meta(spec)
        if meta.get("env_version"):  # the env the run ran on, not today's
            entries["task"]["env_version"] = meta["env_version"]
    if not isinstance(meta.get("method"), dict):
        entries["method"] = method_meta(str(cfg["method"]), *_variant_and_label(cfg))
    if not dry_run:
        meta = {**meta, "schema": META_SCHEMA, **entries,
                "migrated": {"added": sorted(entries), "at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                             "from": "the task and method registries at migration time"}}
        meta.setdefault("env_version", spec.env_version)
        atomic_write_json(run / "meta.json", meta)
    return True


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m harness.migrate", description=__doc__.splitlines()[0])
    ap.add_argument("runs_dir", type=Path)
    ap.add_argument("--dry-run", action="store_true", help="list the runs that would change, change nothing")
    args = ap.parse_args(argv)
    if not args.runs_dir.is_dir():
        print(f"harness.migrate: error: {args.runs_dir} is not a directory", file=sys.stderr)
        return 2
    changed, failed = 0, 0
    for run in run_dirs(args.runs_dir):
        try:
            if backfill_meta(run, dry_run=args.dry_run):
                changed += 1
                print(f"{'would add' if args.dry_run else 'added'} task/method facts: {run}")
        except (UnknownNameError, RunDirError, KeyError, ValueError, OSError) as err:
            failed += 1
            print(f"harness.migrate: {run}: {str(err).strip(chr(39))}", file=sys.stderr)
    print(f"{changed} run(s) {'to migrate' if args.dry_run else 'migrated'}, {failed} failed", file=sys.stderr)
    return 2 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

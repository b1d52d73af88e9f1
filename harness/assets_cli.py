"""``harness assets list|path NAME|fetch NAME [--url URL]``: the data files of `core.assets`."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from core.assets import ASSETS, ASSETS_ENV, CACHE_ENV, AssetError, fetch_asset, resolve_asset


def cmd_list() -> int:
    """Each known asset, its size and licence, and the file it resolves to now (or ``missing``)."""
    for name, spec in sorted(ASSETS.items()):
        try:
            where = str(resolve_asset(name))
        except AssetError as err:
            where = "missing" if "not found" in str(err) else f"refused: {err}"
        print(f"{name}  {spec.size:,} bytes  {spec.licence}\n  {spec.description}\n  -> {where}")
    print(f"(looked in ${ASSETS_ENV}/<name>, then the copy shipped in core/data/, then ${CACHE_ENV}/assets/<name>; "
          "default ~/.cache/mvr-harness)")
    return 0


def cmd_path(name: str, explicit: str | None = None) -> int:
    print(resolve_asset(name, explicit))
    return 0


def cmd_fetch(name: str, url: str | None = None, force: bool = False) -> int:
    """Download ``name`` into the cache (sha256 checked) unless a valid copy is already where it resolves."""
    if not force and not url:
        try:
            path = resolve_asset(name)
            print(f"{name}: already present at {path} (sha256 ok)")
            return 0
        except AssetError:
            pass
    path = fetch_asset(name, url=url, progress=sys.stderr.isatty())  # no progress bar in logs and pipes
    print(f"{name}: saved to {path} (sha256 ok)")
    return 0


def run_assets_cli(args: argparse.Namespace) -> int:
    if args.assets_command == "list":
        return cmd_list()
    if args.assets_command == "path":
        return cmd_path(args.name, args.path)
    return cmd_fetch(args.name, args.url, args.force)


def add_assets_cli(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``assets list|path NAME|fetch NAME`` to argparse subparsers; ``args.handler(args)`` runs it."""
    p = subparsers.add_parser("assets", help="list, locate or download data files the tasks need (meshes)")
    sub = p.add_subparsers(dest="assets_command", required=True, metavar="{list,path,fetch}")
    sub.add_parser("list", help="known assets and where they resolve")
    pp = sub.add_parser("path", help="print the file a name resolves to")
    pp.add_argument("name", help="e.g. humanoidbench/h1_ankle_link.stl")
    pp.add_argument("--path", default=None, help="an explicit path to check first")
    pf = sub.add_parser("fetch", help="download into the cache and check its sha256")
    pf.add_argument("name", help="e.g. humanoidbench/h1_ankle_link.stl")
    pf.add_argument("--url", default=None, help="download from this URL (a mirror, file://) instead of the table's")
    pf.add_argument("--force", action="store_true", help="download again even if a valid copy is found")
    p.set_defaults(handler=run_assets_cli)
    return p


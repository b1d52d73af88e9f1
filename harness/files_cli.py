"""``harness assets ...`` and ``harness weights ...``: ``list``, ``path NAME`` and ``fetch NAME`` of a
`core.fetch.FileTable` (the assets of `core.assets`, the weights of `vlm.backbones.weights`), one implementation."""

from __future__ import annotations

import argparse
import sys
from functools import partial
from typing import Any

from core.assets import ASSET_FILES
from core.fetch import CACHE_ENV, FetchError, FileSpec, FileTable, MissingFileError, cache_root
from core.registry import UnknownNameError
from vlm.backbones.weights import WEIGHT_FILES

TABLES = (ASSET_FILES, WEIGHT_FILES)
"""The tables with a ``harness <kind>`` command."""


def one_line(err: BaseException | str) -> str:
    """An error message on one line (a message listing items on lines of their own joins them with "; ")."""
    lines = [" ".join(ln.split()) for ln in str(err).splitlines() if ln.strip()]
    text = lines[0] if lines else type(err).__name__
    for ln in lines[1:]:
        item = ln.startswith("- ")
        text += (" " if text.endswith(":") else "; " if item else ". ") + ln.removeprefix("- ")
    return text


def _size(spec: FileSpec) -> str:
    if spec.size is not None:
        return f"{spec.size:,} bytes"
    return f"about {spec.approx_size / 1e6:,.0f} MB" if spec.approx_size else ""


def _checked(spec: FileSpec) -> str:
    """What a file of ``spec`` was checked against."""
    return "sha256 ok" if spec.sha256 else "size ok" if spec.size is not None else "no checksum known"


def lookup_order(table: FileTable) -> str:
    """The places `FileTable.locate` looks, in order, in words."""
    places = [f"an explicit path ({table.explicit_flag})"]
    if any(spec.env_var for spec in table.entries.values()):
        places.append("the file's own variable")
    if table.folder_env:
        places.append(f"${table.folder_env}/<name>")
    if table.shipped_copy:
        places.append(f"the {table.shipped_where}")
    places.append(f"${CACHE_ENV}/{table.kind}/ (default ~/.cache/mvr-harness)")
    return ", then ".join(places)


def cmd_list(table: FileTable) -> int:
    """Each entry of ``table``, the file it resolves to now (``missing``, or why it is refused) and its facts."""
    rows = []
    for spec in table.entries.values():
        try:
            status = str(table.locate(spec.name)[1])
        except MissingFileError:
            status = "missing"
        except FetchError as err:
            status = f"refused: {one_line(err)}"
        rows.append((spec, status))
    width = max((len(spec.name) for spec, _ in rows), default=0)
    print(f"cache: {cache_root() / table.kind}  (set ${CACHE_ENV} to move it)")
    for spec, status in rows:
        facts = [f"${spec.env_var}" if spec.env_var else "", spec.source, _size(spec), spec.licence, spec.description]
        print(f"{spec.name:<{width}}  {status}\n{'':<{width}}  {'  '.join(f for f in facts if f)}")
    print(f"(looked for in: {lookup_order(table)})")
    return 0


def cmd_path(table: FileTable, name: str, explicit: str | None = None) -> int:
    """Print the file ``name`` resolves to; exit 2 with a one-line error when it is missing or refused."""
    try:
        print(table.resolve(name, explicit))
        return 0
    except (FetchError, UnknownNameError, ValueError) as err:
        print(f"harness {table.kind} path: error: {one_line(err)}", file=sys.stderr)
        return 2


def cmd_fetch(table: FileTable, name: str, url: str | None = None, force: bool = False) -> int:
    """Download ``name`` into the cache (verified) unless a valid copy is already where it resolves; 2 on failure."""
    try:
        spec = table.spec(name)
        if not force and not url:
            try:
                print(f"{name}: already present at {table.resolve(name)} ({_checked(spec)})")
                return 0
            except FetchError:
                pass
        path = table.fetch(name, url=url, force=force, progress=sys.stderr.isatty())  # no bar in logs and pipes
        print(f"{name}: saved to {path} ({_checked(spec)})")
        return 0
    except (FetchError, UnknownNameError, ImportError, ValueError, OSError) as err:
        print(f"harness {table.kind} fetch: error: fetch {name} failed: {one_line(err)}", file=sys.stderr)
        return 2


def run_files_cli(table: FileTable, args: argparse.Namespace) -> int:
    """Dispatch a parsed ``harness <kind> list|path|fetch`` command."""
    if args.files_command == "list":
        return cmd_list(table)
    if args.files_command == "path":
        return cmd_path(table, args.name, args.explicit)
    return cmd_fetch(table, args.name, args.url, args.force)


def add_files_cli(subparsers: Any, table: FileTable) -> argparse.ArgumentParser:
    """Add ``<kind> list|path NAME|fetch NAME`` for ``table`` to argparse subparsers; ``args.handler(args)`` runs it."""
    example = f"e.g. {next(iter(table.entries))}"
    p = subparsers.add_parser(table.kind, help=f"list, locate or download {table.title}")
    sub = p.add_subparsers(dest="files_command", required=True, metavar="{list,path,fetch}")
    sub.add_parser("list", help=f"known {table.title} and where they resolve")
    pp = sub.add_parser("path", help="print the file a name resolves to")
    pp.add_argument("name", help=example)
    pp.add_argument(table.explicit_flag, dest="explicit", default=None,
                    help="an explicit path to check instead of the other places")
    pf = sub.add_parser("fetch", help="download into the cache and verify it")
    pf.add_argument("name", help=example)
    pf.add_argument("--url", default=None, help="download from this URL (a mirror, file://) instead of the table's")
    pf.add_argument("--force", action="store_true", help="download again even if a valid copy is found")
    p.set_defaults(handler=partial(run_files_cli, table))
    return p


def add_file_commands(subparsers: Any) -> None:
    """Add ``harness assets`` and ``harness weights``."""
    for table in TABLES:
        add_files_cli(subparsers, table)

"""``harness config [PATTERN]``: every config key (or those a pattern selects) with its default and meaning, in
columns wrapped to the terminal, or the resolved config as JSON (``--resolved``, ``--set``, ``--config``)."""

from __future__ import annotations

import argparse
import fnmatch
import json
import re
import shutil
import textwrap
from collections.abc import Sequence
from difflib import get_close_matches
from typing import Any

from core.config import ConfigError

GLOB_CHARS = "*?["
"""A pattern holding one of these is a glob over the whole key (``*learning_rate*``); else a substring (``agent.``)."""
DEFAULT_WIDTH = 100
"""Columns when the output is not a terminal (a pipe, a file) and ``$COLUMNS`` is not set."""
DEFAULT_COLUMN = 16
"""Width of the default column: longer defaults wrap inside it instead of running into the text."""
MIN_DOC_WIDTH = 24
"""Narrower than this beside the key and default columns, the text goes below them instead."""

EPILOG = """examples:
  harness config                    # every key
  harness config agent.             # the keys containing 'agent.' (the agent's section)
  harness config '*learning_rate*'  # a glob over the whole key
  harness config eval. --resolved   # the resolved values of those keys, as JSON
"""


def add_config_cli(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``config`` to argparse subparsers."""
    cfg = subparsers.add_parser("config", help="list every config key with its default and meaning, or resolve one",
                                epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    cfg.add_argument("pattern", nargs="?", default=None, metavar="PATTERN",
                     help="only the keys containing PATTERN, or matching it as a glob (agent., '*learning_rate*')")
    cfg.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE")
    cfg.add_argument("--config", default=None, help="TOML or JSON file of overrides")
    cfg.add_argument("--resolved", action="store_true",
                     help="print the resolved config as JSON (with PATTERN: the matching dotted keys only)")
    return cfg


def matches(pattern: str, key: str) -> bool:
    """``key`` is selected by ``pattern``: a glob over the whole key if it holds a glob character, else a substring
    (both case-insensitive)."""
    pattern, key = pattern.lower(), key.lower()
    if any(c in pattern for c in GLOB_CHARS):
        return fnmatch.fnmatchcase(key, pattern)
    return pattern in key


def suggestions(pattern: str, keys: Sequence[str], n: int = 3) -> list[str]:
    """Keys close to a pattern that matched none: by the whole key, by its last part and by its section."""
    needle = re.sub(r"[*?\[\]]", "", pattern).strip(".").lower()
    if not needle:
        return []
    found = get_close_matches(needle, keys, n=n, cutoff=0.75)
    leaves: dict[str, list[str]] = {}
    sections: dict[str, list[str]] = {}
    for key in keys:
        head, _, leaf = key.rpartition(".")
        leaves.setdefault(leaf, []).append(key)
        if head:
            sections.setdefault(head, []).append(key)
    for leaf in get_close_matches(needle.rpartition(".")[2], list(leaves), n=n, cutoff=0.7):
        found += leaves[leaf]
    head = needle.partition(".")[0]
    if head not in sections:  # a misspelt section: the section itself (first when the pattern names only it)
        near = [f"{section}." for section in get_close_matches(head, list(sections), n=1, cutoff=0.7)]
        found = [*near, *found] if pattern.endswith(".") else [*found, *near]
    return list(dict.fromkeys(found))[:n]


def no_match_error(pattern: str, keys: Sequence[str]) -> ConfigError:
    """The one-line error for a pattern that selects no key, with the nearest keys."""
    near = suggestions(pattern, keys)
    hint = f"; did you mean {', '.join(near)}?" if near else ""
    return ConfigError(f"no config key matches {pattern!r}{hint} (harness config lists all {len(keys)} keys; a "
                       "pattern is a substring, or a glob with * ? [ ])")


def shown_default(default: Any) -> str:
    """A default as ``harness config`` prints it: tuples comma-joined, the empty string as ``""``."""
    if isinstance(default, tuple):
        return ",".join(map(str, default))
    return '""' if default == "" else str(default)


def key_table(rows: Sequence[tuple[str, Any, Any, str]], width: int) -> list[str]:
    """The lines of the key table at ``width`` columns: key, default (wrapped in its column), text (wrapped with a
    hanging indent under itself; below the row, indented, when the terminal is too narrow for three columns)."""
    key_w = max((len(r[0]) for r in rows), default=0)
    doc_x = key_w + 2 + DEFAULT_COLUMN + 2
    beside = width - doc_x >= MIN_DOC_WIDTH
    lines: list[str] = []
    for key, _typ, default, doc in rows:
        text = " ".join(doc.split())
        defaults = textwrap.wrap(shown_default(default), DEFAULT_COLUMN, break_on_hyphens=False) or [""]
        if not beside:
            lines.append(f"{key}  {shown_default(default)}")
            lines += textwrap.wrap(text, max(width - 4, 20), initial_indent="    ", subsequent_indent="    ")
            continue
        docs = textwrap.wrap(text, width - doc_x) or [""]
        for i in range(max(len(defaults), len(docs))):
            left = key if i == 0 else ""
            d = defaults[i] if i < len(defaults) else ""
            t = docs[i] if i < len(docs) else ""
            lines.append(f"{left:<{key_w}}  {d:<{DEFAULT_COLUMN}}  {t}".rstrip())
    return lines


def cmd_config(args: argparse.Namespace) -> int:
    """List the keys (those ``PATTERN`` selects) in columns, or print the resolved config as JSON."""
    from core.config import flatten, parse_set_args, to_dict
    from runtime.config import all_keys, resolve_config

    rows = all_keys()
    if args.pattern is not None:
        keys = [r[0] for r in rows]
        rows = [r for r in rows if matches(args.pattern, r[0])]
        if not rows:
            raise no_match_error(args.pattern, keys)
    if args.resolved or args.sets or args.config:
        resolved = to_dict(resolve_config(parse_set_args(args.sets), args.config))
        if args.pattern is not None:
            flat = flatten(resolved)
            resolved = {r[0]: flat[r[0]] for r in rows if r[0] in flat}
            if not resolved:
                method = flat.get("method")
                raise ConfigError(f"the {len(rows)} key(s) matching {args.pattern!r} belong to no section of this "
                                  f"run (method {method!r}); --set method=NAME resolves another method's section")
        print(json.dumps(resolved, indent=2))
        return 0
    width = shutil.get_terminal_size((DEFAULT_WIDTH, 24)).columns
    print("\n".join(key_table(rows, width)))
    return 0

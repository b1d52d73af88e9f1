"""The rules of the house (docs/DESIGN.md §Layout), checked on the source: floors, cycles, names in the runtime.

Every module's imports are parsed, including imports inside functions and under ``TYPE_CHECKING``.
``from pkg import name`` is an edge to ``pkg/__init__.py`` and, where ``name`` is a submodule, to it too;
``from pkg.mod import name`` is an edge to ``pkg/mod.py`` only (its parent packages are not counted).
"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FLOORS = {"core": 0, "tasks": 1, "experiments": 1, "vlm": 1, "methods": 2, "runtime": 3, "harness": 4}
"""A folder may import only from folders on a lower floor (and itself): VLM models only from core, one training
run (runtime) not from the commands and sweeps above it (harness)."""
REPORTS_MAY_IMPORT = {"core", "reports"}
PACKAGES = (*FLOORS, "reports")


def _module_file(name: str) -> Path | None:
    """The file of a project module name (``methods.mvr`` -> methods/mvr/__init__.py), or None."""
    base = ROOT.joinpath(*name.split("."))
    if (base / "__init__.py").is_file():
        return base / "__init__.py"
    if base.with_suffix(".py").is_file():
        return base.with_suffix(".py")
    return None


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def _imports(path: Path) -> list[tuple[str, int]]:
    """(imported project module, line) for every import statement in a file, relative ones resolved."""
    tree = ast.parse(path.read_text(), str(path))
    here = _module_name(path)
    package = here if path.name == "__init__.py" else here.rpartition(".")[0]
    out: list[tuple[str, int]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.extend((a.name, node.lineno) for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                mod = ".".join([*base, node.module] if node.module else base)
            else:
                mod = node.module or ""
            out.append((mod, node.lineno))
            out.extend((f"{mod}.{a.name}", node.lineno) for a in node.names if _module_file(f"{mod}.{a.name}"))
    return [(m, line) for m, line in out if m.split(".")[0] in PACKAGES]


def _files() -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py"))


def _graph() -> dict[Path, set[Path]]:
    graph: dict[Path, set[Path]] = {}
    for path in _files():
        targets = {_module_file(m) for m, _ in _imports(path)}
        graph[path] = {t for t in targets if t is not None and t != path}
    return graph


def test_no_folder_imports_from_a_higher_floor():
    bad = []
    for path in _files():
        folder = path.relative_to(ROOT).parts[0]
        for mod, line in _imports(path):
            target = mod.split(".")[0]
            if folder == "reports":
                ok = target in REPORTS_MAY_IMPORT
            elif target == "reports":
                ok = folder == "harness"  # the CLI's `harness report` is the runtime reading run directories
            else:
                ok = FLOORS[target] < FLOORS[folder] or target == folder
            if not ok:
                bad.append(f"{path.relative_to(ROOT)}:{line} imports {mod}")
    assert bad == []


def test_no_import_cycle_between_files():
    graph = _graph()
    state: dict[Path, int] = {}
    cycles: list[str] = []

    def visit(node: Path, stack: list[Path]) -> None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                loop = stack[stack.index(nxt):] + [nxt]
                cycles.append(" -> ".join(str(p.relative_to(ROOT)) for p in loop))
            elif nxt not in state:
                visit(nxt, stack)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [])
    assert cycles == []


@pytest.mark.parametrize("folder,imported", [("methods", "runtime.config"), ("vlm", "tasks.base"),
                                             ("runtime", "harness.sweep"), ("reports", "runtime.runs")])
def test_the_scan_sees_imports_inside_functions_and_type_checking(tmp_path, monkeypatch, folder, imported):
    """The floor check fails on an upward import hidden under TYPE_CHECKING (checked in a temporary tree)."""
    probe = tmp_path / folder / "_scan_probe.py"
    probe.parent.mkdir()
    probe.write_text(f"from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from {imported} import X\n"
                     "def f():\n    import core.config\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert [m for m, _ in _imports(probe)] == [imported, "core.config"]
    with pytest.raises(AssertionError, match=f"_scan_probe.py:3 imports {imported}"):
        test_no_folder_imports_from_a_higher_floor()


METHOD_WORDS = re.compile(r"\b(mvr|vlm[-_]rm|roboclip|furl)\b(?![-_]harness)")
"""Method names and config sections, lower case as code spells them (the project's own name excepted)."""


CLI_HELP = ("harness/cli.py", "harness/probe/command.py")
"""The command-line parsers, whose help texts give examples with real method names."""


def test_the_runtime_names_no_method():
    """`runtime/` and `harness/` know methods only through their registrations (the CLI's help may give examples)."""
    hits = []
    for path in sorted(p for folder in ("runtime", "harness") for p in (ROOT / folder).rglob("*")):
        if path.suffix not in (".py", ".toml", ".json", ".md") or path.relative_to(ROOT).as_posix() in CLI_HELP:
            continue
        for n, line in enumerate(path.read_text().splitlines(), 1):
            if METHOD_WORDS.search(line):
                hits.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()}")
    assert hits == []


MAX_LINES = 400
"""No source file outside the tests is longer: a file holds one concept."""
SOURCE_FOLDERS = (*PACKAGES, "benchmarks", "scripts")


def _lines(path: Path) -> int:
    return len(path.read_text().splitlines())


def test_no_source_file_is_over_the_line_limit():
    long = {str(p.relative_to(ROOT)): _lines(p) for folder in SOURCE_FOLDERS for p in (ROOT / folder).rglob("*.py")
            if _lines(p) > MAX_LINES}
    assert long == {}


def test_one_training_run_is_a_minority_of_the_code():
    """The one-run package (runtime/) holds what a run needs, not the commands, sweeps, VLM models or reports."""
    total = {folder: sum(_lines(p) for p in (ROOT / folder).rglob("*.py")) for folder in SOURCE_FOLDERS}
    assert total["runtime"] / sum(total.values()) < 0.35, total


def test_every_test_file_sits_in_the_folder_of_what_it_tests():
    """tests/<package>/test_<module or concept>.py, so a module's tests are found by its package and name."""
    tests = ROOT / "tests"
    misplaced = [str(p.relative_to(ROOT)) for p in sorted(tests.rglob("test_*.py"))
                 if p != tests / "test_architecture.py"
                 and (p.parent.parent != tests or p.parent.name not in SOURCE_FOLDERS)]
    assert misplaced == []
    assert all((d / "__init__.py").is_file() for d in tests.iterdir() if d.is_dir() and d.name in SOURCE_FOLDERS)


def test_no_benchmark_imports_another_benchmark_script():
    """Code two benchmarks share lives in a library module (e.g. reports.ladder, experiments.study_settings), not
    in a script the other imports as a sibling (that works only from benchmarks/ and hides the dependency)."""
    scripts = {p.stem for p in (ROOT / "benchmarks").glob("*.py")}
    bad = []
    for path in sorted((ROOT / "benchmarks").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else []
            bad += [f"{path.name}:{node.lineno} imports {n}" for n in names if n.split(".")[0] in scripts]
    assert bad == []


SUITE_DEFAULTS = {"runtime/config/run.py", "harness/cli.py", "harness/probe/command.py", "harness/probe/run.py",
                  "harness/random_returns.py", "harness/sweep/values.py"}
"""Where the default suite is written: the run config's ``suite`` and the command line's (``--suite``, a sweep
without tasks)."""


def test_nothing_outside_the_suite_packages_names_a_suite():
    """A suite is one registration (`tasks.suite.Suite`): no string in core, vlm, methods, runtime or harness is a
    suite's name, except the command line's defaults (the paper's grids in experiments/ and the CW10 studies in
    reports/ and benchmarks/ name theirs by design)."""
    import tasks

    names = set(tasks.SUITES.names())
    hits = []
    for folder in ("core", "vlm", "methods", "runtime", "harness"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            tree = ast.parse(path.read_text(), rel)
            docstrings = {id(n.body[0].value) for n in ast.walk(tree)
                          if isinstance(n, ast.FunctionDef | ast.ClassDef | ast.Module | ast.AsyncFunctionDef)
                          and n.body and isinstance(n.body[0], ast.Expr)}
            for node in ast.walk(tree):
                if (isinstance(node, ast.Constant) and node.value in names and id(node) not in docstrings
                        and rel not in SUITE_DEFAULTS):
                    hits.append(f"{rel}:{node.lineno}: {node.value!r}")
    assert hits == []


def test_the_runtime_names_no_backbone():
    """A backbone is one registration with its own options section: `runtime/` neither branches on a backbone's
    name nor mentions the test instrument (the issue's ``grep -rn synthetic runtime/``)."""
    from vlm.backbones import BACKBONES

    names = set(BACKBONES.names())
    hits = []
    for path in sorted((ROOT / "runtime").rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        text = path.read_text()
        hits += [f"{rel}:{n}: {line.strip()}" for n, line in enumerate(text.splitlines(), 1) if "synthetic" in line]
        hits += [f"{rel}:{node.lineno}: {node.value!r}" for node in ast.walk(ast.parse(text, rel))
                 if isinstance(node, ast.Constant) and node.value in names]
    assert hits == []

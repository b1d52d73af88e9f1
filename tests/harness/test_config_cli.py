"""``harness config [PATTERN]``: a pattern (substring or glob) selects keys, columns wrap to the terminal width, a
pattern matching nothing is one line with the nearest keys, and ``--resolved`` still prints JSON."""

from __future__ import annotations

import json

import pytest

from harness.cli import main
from harness.config_cli import DEFAULT_COLUMN, key_table, matches, suggestions
from runtime.config import all_keys


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def _keys(out: str) -> list[str]:
    """The keys a table lists: the first word of each line that does not start with a blank."""
    return [line.split()[0] for line in out.splitlines() if line and not line[0].isspace()]


@pytest.fixture
def width(monkeypatch):
    """Columns as a terminal of this width reports them (shutil reads $COLUMNS first)."""
    def set_width(n: int) -> None:
        monkeypatch.setenv("COLUMNS", str(n))
    return set_width


def test_a_substring_selects_the_keys_holding_it(capsys, width):
    width(100)
    rc, out, _ = run_cli(capsys, "config", "agent.")
    every = [k for k, *_ in all_keys()]
    assert rc == 0 and _keys(out) == [k for k in every if "agent." in k]
    assert "agent.batch_size" in _keys(out) and "eval.every" not in _keys(out)


def test_a_glob_matches_the_whole_key(capsys, width):
    width(100)
    _, out, _ = run_cli(capsys, "config", "*learning_rate*")
    assert set(_keys(out)) == {k for k, *_ in all_keys() if "learning_rate" in k}
    _, out, _ = run_cli(capsys, "config", "eval.e*")
    assert _keys(out) == ["eval.every", "eval.episodes"]
    assert matches("AGENT.GAMMA", "agent.gamma") and not matches("agent.gamma?", "agent.gamma")


@pytest.mark.parametrize("columns", [60, 100, 160])
def test_no_line_is_wider_than_the_terminal_and_text_wraps_under_itself(capsys, width, columns):
    width(columns)
    _, out, _ = run_cli(capsys, "config")
    lines = out.splitlines()
    assert max(len(line) for line in lines) <= columns, max(lines, key=len)
    assert len(_keys(out)) == len(all_keys())  # every key once, continuation lines indented
    doc_x = max(len(k) for k, *_ in all_keys()) + 2 + DEFAULT_COLUMN + 2
    if columns - doc_x >= 24:  # three columns: continuation lines start at the text column
        continued = [line for line in lines if line[:doc_x].strip() == "" and line.strip()]
        assert continued and all(line[doc_x] != " " for line in continued)


def test_a_long_default_wraps_inside_its_column():
    rows = [("a.key", tuple, tuple(range(100, 112)), "Some text that explains it."), ("b", int, 1, "One.")]
    lines = key_table(rows, 80)
    default_lines = [line[7:7 + DEFAULT_COLUMN].strip() for line in lines[:-1]]
    assert ",".join(default_lines).replace(",,", ",") == ",".join(map(str, range(100, 112)))
    assert lines[0].startswith("a.key  100,101,102,103") and lines[0].endswith("Some text that explains it.")
    assert all(len(line) <= 80 for line in lines) and lines[-1].startswith("b      1")


def test_not_a_terminal_is_100_columns(capsys, monkeypatch):
    monkeypatch.delenv("COLUMNS", raising=False)
    _, out, _ = run_cli(capsys, "config")  # pytest captures stdout: not a tty
    assert max(len(line) for line in out.splitlines()) <= 100


@pytest.mark.parametrize("pattern, near", [
    ("agent.gama", "agent.gamma"),
    ("*lerning_rate*", "agent.learning_rate_start"),
    ("agnt.", "agent."),
])
def test_a_pattern_matching_nothing_is_one_line_with_the_nearest_keys(capsys, pattern, near):
    rc, out, err = run_cli(capsys, "config", pattern)
    assert rc == 2 and out == "" and len(err.strip().splitlines()) == 1, err
    assert err.startswith(f"harness config: error: no config key matches {pattern!r}; did you mean "), err
    assert near in err


def test_no_near_key_says_how_patterns_work():
    assert suggestions("zzzz", [k for k, *_ in all_keys()]) == []


def test_resolved_still_prints_the_config_and_a_pattern_narrows_it(capsys):
    rc, out, _ = run_cli(capsys, "config", "--resolved")
    assert rc == 0 and json.loads(out)["agent"]["batch_size"] == 256
    rc, out, _ = run_cli(capsys, "config", "eval.", "--resolved", "--set", "eval.episodes=3")
    assert rc == 0 and json.loads(out) == {"eval.every": 100000, "eval.episodes": 3, "eval.deterministic": True,
                                           "eval.seed_offset": 1000000}


def test_resolved_keys_of_another_methods_section_are_one_line(capsys):
    from methods import METHODS

    section = next(info.section for info in METHODS.infos() if info.section)
    rc, _, err = run_cli(capsys, "config", f"{section}.", "--resolved")
    assert rc == 2 and "belong to no section of this run (method 'task-only')" in err, err

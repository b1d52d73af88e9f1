"""The README documents what is registered: every method in its methods table, every variant in its variants
table, every suite (with its tasks), backbone and agent in theirs, every key a grid spec accepts in the sweep section
(whose example spec loads), so a registration or a spec key without docs fails here."""

from __future__ import annotations

import re
from pathlib import Path

from methods import METHODS

README = Path(__file__).resolve().parents[2] / "README.md"


def table(header: str) -> list[list[str]]:
    """The rows of the README's table under ``header`` (its first line, exactly), cells stripped of backticks."""
    lines = README.read_text().splitlines()
    assert header in lines, f"no table {header!r} in the README"
    rows = []
    for line in lines[lines.index(header) + 2:]:
        if not line.startswith("|"):
            break
        rows.append([c.strip().strip("`") for c in line.strip().strip("|").split("|")])
    return rows


def test_every_registered_method_is_in_the_methods_table_once():
    names = [row[0] for row in table("| method | what it does |")]
    assert sorted(names) == sorted(METHODS.names()) and len(names) == len(set(names))


def test_every_registered_variant_is_in_the_variants_table_once():
    pairs = [(row[0], row[1]) for row in table("| method | variant | what it changes |")]
    registered = [(info.name, v) for info in METHODS.infos() for v in info.variants]
    assert sorted(pairs) == sorted(registered) and len(pairs) == len(set(pairs))
    assert all(row[2] for row in table("| method | variant | what it changes |")), "a variant without its change"


def test_every_spec_key_is_documented_once():
    from harness.sweep.specfile import SPEC_KEYS

    keys = [row[0] for row in table("| key | where | value |")]
    assert sorted(keys) == sorted(SPEC_KEYS) and len(keys) == len(set(keys))


def test_the_readmes_example_spec_loads(tmp_path, monkeypatch):
    from harness.sweep import load_spec

    text = README.read_text()
    sweeps = text[text.index("## Sweeps"):]
    example = re.search(r"```toml\n(.*?)```", sweeps, re.S)
    assert example is not None, "no example spec in the README's Sweeps section"
    spec = tmp_path / "grid.toml"
    spec.write_text(example.group(1))
    config = re.search(r'^config = "([^"]+)"', example.group(1), re.M)
    if config:
        (tmp_path / config.group(1)).write_text("[eval]\nepisodes = 5\n")
    names, blocks, *_ = load_spec(spec)
    assert blocks or names


def test_every_registered_suite_and_its_tasks_are_in_the_suites_table():
    import tasks

    rows = table("| suite | tasks | metric |")
    assert sorted(r[0] for r in rows) == sorted(e.name for e in tasks.SUITES.entries())
    for suite, names, metric in rows:
        specs = tasks.suite_tasks(suite)
        assert [n.strip() for n in names.split(",")] == [t.name for t in specs], suite
        assert {t.metric for t in specs} == {metric}, suite


def test_every_registered_backbone_and_agent_is_in_its_table():
    from runtime.agent_kinds import AGENTS
    from vlm.backbones import BACKBONES

    assert sorted(r[0] for r in table("| backbone | what it is |")) == sorted(e.name for e in BACKBONES.entries())
    header = "| agent | what it builds (SBX 0.28) | settings that differ from the paper's TQC |"
    documented = [r[0] for r in table(header)]
    # ppo is no agent.name: only a method variant's AgentSpec builds it (RoboCLIP original), documented there
    assert sorted(documented) == sorted(e.name for e in AGENTS.entries() if e.name != "ppo")
    assert "PPO" in README.read_text().split("## Methods")[1]

"""Grid spec files: a bad key or value names the file (and the block), the key and the value as the file wrote it,
never a command-line flag, and an unknown name offers the nearest valid one."""

from __future__ import annotations

from pathlib import Path

import pytest

from harness.cli import main
from harness.sweep import SweepError, load_spec


def _spec(tmp_path: Path, text: str, name: str = "grid.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("text, fragments", [
    # a misspelt key: the nearest key, and the valid ones
    ('tasks = "push"\nmethod = "mvr"\n', ["unknown key(s) method (did you mean methods?); valid: grid, block"]),
    ('[[block]]\ntasks = "push"\nseed = 3\n', ["block 1: unknown key(s) seed (did you mean seeds?); valid: suites"]),
    # a value of the wrong type
    ('tasks = "push"\nseeds = 1.5\n', ['seeds must be seeds like "0-4" or a list of integers, got 1.5']),
    ('tasks = "push"\nsteps = "many"\n', ["steps = 'many': steps='many' is not valid; expected an integer"]),
    ('tasks = "push"\n[values]\n"agent.gamma" = [0.9, "x"]\n',
     ["values.agent.gamma = [0.9, 'x']: agent.gamma='x' is not valid; expected a number"]),
    ('tasks = "push"\n[set]\n"agent.batch_size" = "big"\n', ["set.agent.batch_size = 'big'"]),
    # a bad seed is the file's seeds, not --seeds
    ('tasks = "push"\nseeds = [0, -1]\n', ["seeds = [0, -1]: expected seeds like 0-4 or 0,2,5-6; '-1' is not valid"]),
    ('[[block]]\ntasks = "push"\nseeds = "a-b"\n', ["block 1: seeds = 'a-b': expected seeds like 0-4"]),
    # unknown names: the valid ones and the nearest
    ('tasks = "push"\nmethods = ["mvr", "vlmrm"]\n',
     ["methods = ['mvr', 'vlmrm']: unknown method 'vlmrm'; valid methods: mvr, task-only", "Did you mean 'vlm-rm'?"]),
    ('tasks = "psh"\n', ["tasks = 'psh': unknown task 'psh'; valid tasks: humanoid/stand", "Did you mean 'push'?"]),
    ('suites = "cw10"\ntasks = "windw-close"\n', ["unknown task 'windw-close' of suite(s) cw10",
                                                  "Did you mean 'window-close'?"]),
    ('tasks = "push"\nsuites = "cw11"\n', ["suites = 'cw11': unknown suite 'cw11'", "Did you mean 'cw10'?"]),
    ('tasks = "push"\nmethods = "mvr"\nvariants = "no-regg"\n',
     ["variants = 'no-regg': unknown variant 'no-regg'; valid variants of mvr:", "Did you mean 'no-reg'?"]),
    ('tasks = "push"\nagents = "tqq"\n', ["agents = 'tqq': unknown agent 'tqq'", "Did you mean 'tqc'?"]),
    ('tasks = "push"\nbackbones = "viclip-x"\n', ["backbones = 'viclip-x': unknown backbone 'viclip-x'"]),
    ('grid = "mian"\n', ["grid = 'mian': unknown grid 'mian'", "Did you mean 'main'?"]),
    ('tasks = "push"\n[set]\n"agent.gama" = 0.9\n', ["set.agent.gama = 0.9: unknown config key 'agent.gama'",
                                                     "agent.gamma"]),
    ('tasks = "push"\nconfig = "missing.toml"\n', ["config = 'missing.toml':", "missing.toml is not a file"]),
])
def test_a_bad_spec_names_the_file_the_key_and_the_value(tmp_path, text, fragments):
    path = _spec(tmp_path, text)
    with pytest.raises(SweepError) as err:
        load_spec(path)
    message = str(err.value)
    assert message.startswith(f"grid spec {path}"), message
    assert "--" not in message.replace("--list-grids", ""), message  # no flag named for a file's value
    for fragment in fragments:
        assert fragment in message, message


def test_the_command_prints_a_spec_error_on_one_line_and_runs_nothing(tmp_path, capsys):
    path = _spec(tmp_path, '[[block]]\ntasks = "push"\nmethods = "mvrr"\n')
    out = tmp_path / "runs"
    rc = main(["sweep", "--spec", str(path), "--dry-run", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1, err
    assert err.startswith(f"harness sweep: error: grid spec {path}, block 1: methods = 'mvrr': unknown method 'mvrr'")
    assert "Did you mean 'mvr'?" in err
    assert not out.exists()


def test_a_json_spec_is_checked_like_a_toml_one(tmp_path):
    path = _spec(tmp_path, '{"tasks": "push", "methods": ["task-onl"]}', "grid.json")
    with pytest.raises(SweepError, match=r"grid\.json: methods = \['task-onl'\]: unknown method 'task-onl'.*"
                                         r"Did you mean 'task-only'\?"):
        load_spec(path)


def test_the_command_line_still_names_its_flag(tmp_path):
    """The same bad seeds given by flag name the flag (the file's wording is for the file's values)."""
    from harness.sweep import parse_seeds

    with pytest.raises(SweepError, match=r"^--seeds 'a-b': expected seeds like 0-4"):
        parse_seeds("a-b")


def test_a_valid_spec_with_every_kind_of_value_loads(tmp_path):
    (tmp_path / "base.toml").write_text("[eval]\nepisodes = 5\n")
    path = _spec(tmp_path, """budget = "smoke"
config = "base.toml"
[set]
"agent.batch_size" = 128
[[block]]
suites = "cw10"
tasks = ["push", "cw10/window-close"]
methods = "mvr"
variants = ["default", "no-reg"]
backbones = "synthetic"
agents = "tqc"
seeds = "0-1"
values = { "mvr.weight" = [0.05, 0.5] }
""")
    names, blocks, sets, shared, config_file = load_spec(path)
    (block,) = blocks
    assert names == () and block.tasks == ("push", "cw10/window-close") and block.variants == (None, "no-reg")
    assert block.seeds == (0, 1) and dict(block.axes) == {"mvr.weight": (0.05, 0.5)}
    assert sets == [{"agent.name": "tqc", "vlm.backbone": "synthetic"}]
    assert shared == {"budget": "smoke", "agent.batch_size": 128} and config_file == str(tmp_path / "base.toml")

"""The CLI: listings, and bad input exits non-zero with a message naming the value and the valid choices."""

import pytest

from harness.cli import main


def run_cli(capsys, *argv):
    rc = main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


@pytest.mark.parametrize(
    "argv, fragments",
    [
        (["run", "--suite", "cw11"], ["unknown suite 'cw11'", "valid suites:", "cw10", "humanoid"]),
        (["run", "--task", "window-clos"], ["unknown cw10 task 'window-clos'", "window-close", "peg-unplug-side"]),
        (["run", "--task", "hammer", "--method", "mvrx"], ["unknown method 'mvrx'", "task-only"]),
        (["run", "--task", "hammer", "--variant", "nope"], ["unknown variant", "'nope'", "sparse"]),
        (["run", "--task", "hammer", "--set", "agent.batch_size=abc"], ["agent.batch_size='abc'", "an integer"]),
        (["run", "--task", "hammer", "--set", "agent.batchsize=3"], ["unknown config key 'agent.batchsize'"]),
        (["run", "--task", "hammer", "--set", "novalue"], ["--set expects key=value"]),
        (["run", "--task", "hammer", "--steps", "-5"], ["steps must be a positive", "-5"]),
        (["run", "--task", "hammer", "--steps", "0"], ["steps must be a positive", "got 0"]),
        (["show", "/nonexistent/run"], ["/nonexistent/run does not exist"]),
    ],
)
def test_bad_input_exits_2_with_a_clear_message(capsys, argv, fragments):
    rc, _, err = run_cli(capsys, *argv)
    assert rc == 2
    for f in fragments:
        assert f in err, err


def test_unknown_agent_is_rejected_by_argparse_with_choices(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["run", "--agent", "ppo"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'ppo'" in err and "tqc" in err and "sac" in err


def test_list_shows_suites_tasks_methods_agents(capsys):
    _, out, _ = run_cli(capsys, "list", "suites")
    assert "cw10" in out and "humanoid" in out
    _, out, _ = run_cli(capsys, "list", "tasks", "--suite", "cw10")
    lines = out.strip().splitlines()
    assert len(lines) == 10 and lines[0].startswith("cw10/hammer")
    assert "a robot gripper pushing and closing a window" in out
    _, out, _ = run_cli(capsys, "list", "methods")
    assert out.startswith("mvr ")  # registration order: the report columns' (the paper's: MVR first)
    _, out, _ = run_cli(capsys, "list", "agents")
    assert "tqc" in out and "sac" in out


def test_config_lists_every_key_with_docs(capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "200")  # the docs wrap at the terminal's width (80 in a pytest-xdist worker)
    _, out, _ = run_cli(capsys, "config")
    assert "agent.batch_size" in out and "256" in out and "Transitions per gradient step" in out
    _, out, _ = run_cli(capsys, "config", "--set", "agent.gamma=0.9")
    assert '"gamma": 0.9' in out


def test_help_documents_every_run_option(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    out = capsys.readouterr().out
    for opt in ("--method", "--suite", "--task", "--seed", "--steps", "--budget", "--agent", "--set", "--out",
                "--force", "--variant", "--backbone", "--config"):
        assert opt in out


@pytest.mark.parametrize("method, variant, label, agent_line", [
    ("roboclip", "original", None, "agent      ppo (sb3)"),
    ("roboclip", "original", "roboclip.ppo_n_steps=64", "agent      ppo (sb3)"),
    ("task-only", None, None, "agent      tqc (sbx)"),
])
def test_show_names_the_algorithm_the_run_trains(tmp_path, method, variant, label, agent_line):
    from harness.show import show_one
    from runtime.config import resolve_config
    from runtime.runs import RunDir
    from tasks import get_task

    cfg = resolve_config({"method": method, "variant": variant, "label": label, "task": "push", "steps": 1000,
                          "out": str(tmp_path)})
    run = RunDir(tmp_path / "run")
    run.create(cfg, get_task(cfg.suite, cfg.task))
    text = show_one(run.path)
    assert agent_line in text, text
    assert "incomplete (no checkpoint yet)" in text and "0 / 1," in text


def test_missing_weights_exit_2_and_leave_no_run_dir_behind(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("MVR_HARNESS_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("MVR_HARNESS_VICLIP_B", raising=False)
    out = tmp_path / "runs"
    rc, _, err = run_cli(capsys, "run", "--method", "mvr", "--backbone", "viclip-b", "--task", "push",
                         "--steps", "1000", "--out", str(out))
    assert rc == 2 and "harness weights fetch viclip-b" in err, err
    # the rerun with weights (a different vlm config) must not be refused by a stub directory
    assert not (out / "cw10" / "push" / "mvr").exists(), list(out.rglob("*"))

"""Checkpoints that prove themselves: digests verified on resume, the previous checkpoint as a fallback,
the config that made a checkpoint, and a fresh start that leaves no rows of a killed attempt (issue 17)."""

from __future__ import annotations

import csv
import json
import shutil

import pytest
from conftest import registered_toy, train_killed, train_killed_then_resumed

from harness.config import resolve_config
from harness.runs import CHECKPOINT_DIRS, RunDirError, json_digest, run_dir, verify_checkpoint
from harness.training import train

TINY = {"method": "toy", "suite": "humanoid", "task": "stand", "env.n_envs": 2, "steps": 912, "eval.every": 304,
        "checkpoint.every": 304, "agent.learning_starts": 200, "agent.batch_size": 32, "agent.net_arch": "32,32",
        "agent.gradient_steps": 1, "agent.buffer_size": 20000, "eval.episodes": 1, "log.progress": False,
        "log.tensorboard": False}


def _rows(path, name="eval.csv"):
    with open(path / name) as f:
        return [{k: v for k, v in row.items() if k not in ("wall_s", "relabel_s")} for row in csv.DictReader(f)]


@pytest.fixture
def whole(toy, tmp_path):
    """The uninterrupted run."""
    return train(resolve_config({**TINY, "out": str(tmp_path / "whole")}), log=lambda *_: None)


@pytest.fixture
def killed(toy, tmp_path, monkeypatch):
    """The same run killed after its second checkpoint: ``checkpoint/`` at 608, ``checkpoint.prev/`` at 304."""
    cfg = resolve_config({**TINY, "out": str(tmp_path / "killed")})
    train_killed(cfg, monkeypatch, after=2)
    path = run_dir(cfg)
    assert [json.loads((path / d / "state.json").read_text())["step"] for d in CHECKPOINT_DIRS] == [608, 304]
    return cfg, path


def _flip(path, n=4):
    data = bytearray(path.read_bytes())
    mid = len(data) // 2
    data[mid:mid + n] = bytes(b ^ 0xFF for b in data[mid:mid + n])
    path.write_bytes(bytes(data))


def test_every_checkpoint_file_is_listed_with_its_size_and_digest(killed):
    _, path = killed
    state = verify_checkpoint(path / "checkpoint")
    assert set(state["files"]) >= {"agent.bin", "buffer.npz", "envs.npz", "method.json", "method.npz"}
    assert all(len(f["sha256"]) == 64 and f["size"] > 0 for f in state["files"].values())
    assert len(state["config_digest"]) == 64 and len(state["digest"]) == 64


@pytest.mark.parametrize("name", ["agent.bin", "buffer.npz", "envs.npz", "method.npz", "method.json"])
def test_a_damaged_file_falls_back_to_the_previous_checkpoint_and_the_run_ends_as_if_uninterrupted(
        whole, killed, name):
    cfg, path = killed
    target = path / "checkpoint" / name
    if target.stat().st_size < 64:  # a tiny file: truncate it instead
        target.write_bytes(target.read_bytes()[:-1])
    else:
        _flip(target)
    notes = []
    resumed = train(cfg, log=notes.append)
    assert resumed.status == "resumed"
    assert any(f"checkpoint/{name}" in n and "resuming from checkpoint.prev/ (step 304)" in n for n in notes), notes
    assert _rows(resumed.path) == _rows(whole.path)
    assert _rows(resumed.path, "updates.csv") == _rows(whole.path, "updates.csv")


@pytest.mark.parametrize("damage", ["edit step", "delete state.json", "delete folder", "a file, not a folder"])
def test_a_damaged_or_missing_newest_checkpoint_is_noticed(whole, killed, damage):
    cfg, path = killed
    newest = path / "checkpoint"
    if damage == "edit step":
        state = json.loads((newest / "state.json").read_text())
        state["step"] = 912
        (newest / "state.json").write_text(json.dumps(state))
    elif damage == "delete state.json":
        (newest / "state.json").unlink()
    else:
        shutil.rmtree(newest)
        if damage == "a file, not a folder":
            newest.write_text("oops")
    notes = []
    resumed = train(cfg, log=notes.append)
    assert resumed.status == "resumed" and any("checkpoint.prev/ (step 304)" in n for n in notes), notes
    assert _rows(resumed.path) == _rows(whole.path)


def test_no_intact_checkpoint_is_a_one_line_error_naming_the_files(killed):
    cfg, path = killed
    _flip(path / "checkpoint" / "agent.bin")
    (path / "checkpoint.prev" / "envs.npz").unlink()
    with pytest.raises(RunDirError) as err:
        train(cfg, log=lambda *_: None)
    text = str(err.value)
    assert "\n" not in text and "no intact checkpoint" in text and "--force" in text
    assert "checkpoint/agent.bin fails its sha256 check" in text and "checkpoint.prev/envs.npz is missing" in text


def test_a_checkpoint_resumes_only_under_the_config_that_made_it(killed):
    cfg, path = killed
    (path / "config.json").unlink()
    other = resolve_config({**TINY, "out": cfg.out, "agent.gamma": "0.9"})
    with pytest.raises(RunDirError, match="written by a run of a different config"):
        train(other, log=lambda *_: None)
    assert not (path / "config.json").exists()  # refused before anything was rewritten
    assert train(cfg, log=lambda *_: None).status == "resumed"  # the run's own config still resumes


def test_a_complete_run_of_another_config_is_not_skipped_as_done(whole):
    (whole.path / "config.json").unlink()
    other = resolve_config({**TINY, "out": str(whole.path.parents[3]), "agent.gamma": "0.9"})
    assert run_dir(other) == whole.path
    with pytest.raises(RunDirError, match="complete run of a different config"):
        train(other, log=lambda *_: None)


def test_a_kill_before_the_first_checkpoint_leaves_no_duplicate_rows(whole, toy, tmp_path, monkeypatch):
    cfg = resolve_config({**TINY, "out": str(tmp_path / "early")})
    notes = []
    rerun = train_killed_then_resumed(cfg, monkeypatch, after=0, log=notes.append)
    assert rerun.status == "complete"
    assert any("no checkpoint: starting from step 0, discarding 1 eval rows, 1 update rows" in n for n in notes), notes
    assert _rows(rerun.path) == _rows(whole.path)
    assert _rows(rerun.path, "updates.csv") == _rows(whole.path, "updates.csv")


# --- a damaged run directory never costs finished work (issue 14) ----------------------------------------------


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """Made once for the table below: the whole run, and the run killed after its first and after its second
    checkpoint (``checkpoint/`` at 304; ``checkpoint/`` at 608 and ``checkpoint.prev/`` at 304)."""
    root = tmp_path_factory.mktemp("made")
    with registered_toy(), pytest.MonkeyPatch.context() as mp:
        whole = train(resolve_config({**TINY, "out": str(root / "whole")}), log=lambda *_: None).path
        for after in (1, 2):
            train_killed(resolve_config({**TINY, "out": str(root / f"killed{after}")}), mp, after=after)
    return root, whole


def _edit_line(path, index, edit):
    lines = path.read_text().splitlines(keepends=True)
    lines[index] = edit(lines[index])
    path.write_text("".join(lines))


def _append_copy_at(path, step):
    """A copy of the table's last row at ``step`` (a row a killed process wrote after its checkpoint)."""
    last = path.read_text().splitlines()[-1]
    path.write_text(path.read_text() + f"{step}," + last.split(",", 1)[1] + "\r\n")


def _as_before_issue_14(path):
    """Rewrite checkpoint/state.json as an older harness wrote it: no row counts, no scorer state."""
    ckpt = path / "checkpoint" / "state.json"
    state = {k: v for k, v in json.loads(ckpt.read_text()).items()
             if k not in ("eval_rows", "update_rows", "scorer", "digest")}
    ckpt.write_text(json.dumps({**state, "digest": json_digest(state)}))


RESUMES = {  # damage -> (killed after, the step it resumes from): the run ends as if uninterrupted
    "a checkpoint from before issue 14": (2, 608, _as_before_issue_14),
    "rows after the checkpoint's step": (2, 608, lambda p: [_append_copy_at(p / n, 700)
                                                          for n in ("eval.csv", "updates.csv")]),
    "checkpoint.prev is a file": (2, 608, lambda p: (shutil.rmtree(p / "checkpoint.prev"),
                                                   (p / "checkpoint.prev").write_text("oops"))),
    "the only checkpoint deleted within its first interval": (1, 0, lambda p: shutil.rmtree(p / "checkpoint")),
}
REFUSALS = {  # damage -> (killed after, what the one line says)
    "no checkpoint folder at all": (2, lambda p: [shutil.rmtree(p / d) for d in CHECKPOINT_DIRS],
                                    "has no checkpoint (checkpoint/ and checkpoint.prev/ are missing), but eval.csv "
                                    "holds results up to step 608"),
    "the only checkpoint, rows after it": (1, lambda p: (shutil.rmtree(p / "checkpoint"),
                                                         _append_copy_at(p / "eval.csv", 400)),
                                           "eval.csv holds results up to step 400, after the first checkpoint"),
    "the only state.json deleted": (1, lambda p: (p / "checkpoint" / "state.json").unlink(),
                                    "no intact checkpoint (checkpoint/state.json is missing)"),
    "checkpoint is a file, no previous one": (1, lambda p: (shutil.rmtree(p / "checkpoint"),
                                                            (p / "checkpoint").write_text("oops")),
                                              "no intact checkpoint (checkpoint is not a folder)"),
    "eval.csv deleted": (2, lambda p: (p / "eval.csv").unlink(), "eval.csv holds no rows (the file is missing), "
                                                                 "but checkpoint/ (step 608) was written after 2 "
                                                                 "rows"),
    "eval.csv's last row deleted": (2, lambda p: _edit_line(p / "eval.csv", -1, lambda _: ""),
                                    "eval.csv holds 1 row up to step 608, but checkpoint/ (step 608) was written "
                                    "after 2 rows"),
    "eval.csv truncated mid-line": (2, lambda p: (p / "eval.csv").write_text((p / "eval.csv").read_text()[:-20]),
                                    "eval.csv, line 3: "),
    "eval.csv garbage": (2, lambda p: (p / "eval.csv").write_text("hello world\n\x00\x01 garbage"),
                         "eval.csv, line 1: 'hello world' is not the table's header"),
    "eval.csv a value not a number": (2, lambda p: _edit_line(p / "eval.csv", 1, lambda s: s.replace(",", ",x", 1)),
                                      "eval.csv, line 2: return_mean = 'x"),
    "eval.csv binary": (2, lambda p: (p / "eval.csv").write_bytes(bytes(range(256)) * 4), "eval.csv is unreadable"),
    "updates.csv deleted": (2, lambda p: (p / "updates.csv").unlink(), "updates.csv holds no rows"),
}


def _copy_killed(made, after, tmp_path):
    root, _ = made
    shutil.copytree(root / f"killed{after}", tmp_path / "run")
    cfg = resolve_config({**TINY, "out": str(tmp_path / "run")})
    return cfg, run_dir(cfg)


@pytest.mark.parametrize("damage", list(RESUMES))
def test_a_damaged_run_directory_that_can_resume_ends_as_if_uninterrupted(made, toy, tmp_path, damage):
    after, step, harm = RESUMES[damage]
    cfg, path = _copy_killed(made, after, tmp_path)
    harm(path)
    notes = []
    rerun = train(cfg, log=notes.append)
    assert rerun.status == ("resumed" if step else "complete"), notes
    assert any(f"from step {step}" in n for n in notes) if step else any("discarding" in n for n in notes), notes
    assert _rows(rerun.path) == _rows(made[1])
    assert _rows(rerun.path, "updates.csv") == _rows(made[1], "updates.csv")


def _cli_args(values):
    args = ["run", "--method", values["method"], "--suite", values["suite"], "--task", values["task"],
            "--steps", str(values["steps"])]
    for k, v in values.items():
        if k not in ("method", "suite", "task", "steps", "out"):
            args += ["--set", f"{k}={str(v).lower() if isinstance(v, bool) else v}"]
    return [*args, "--out", values["out"]]


@pytest.mark.parametrize("damage", list(REFUSALS))
def test_a_damaged_run_directory_that_cannot_resume_is_refused_in_one_line(made, toy, tmp_path, capsys, damage):
    from harness.cli import main

    after, harm, said = REFUSALS[damage]
    cfg, path = _copy_killed(made, after, tmp_path)
    harm(path)
    before = {p: p.read_bytes() for p in path.rglob("*") if p.is_file()}
    assert main(_cli_args({**TINY, "out": cfg.out})) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert said in err and "--force" in err, err
    assert {p: p.read_bytes() for p in path.rglob("*") if p.is_file() and p.name != ".lock"} == {
        p: b for p, b in before.items() if p.name != ".lock"}  # nothing rewritten, nothing discarded

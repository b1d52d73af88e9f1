"""Checkpoints that prove themselves: digests verified on resume, the previous checkpoint as a fallback,
the config that made a checkpoint, and a fresh start that leaves no rows of a killed attempt (issue 17)."""

from __future__ import annotations

import csv
import json
import shutil

import pytest
from conftest import train_killed, train_killed_then_resumed

from harness.config import resolve_config
from harness.runs import CHECKPOINT_DIRS, RunDirError, run_dir, verify_checkpoint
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

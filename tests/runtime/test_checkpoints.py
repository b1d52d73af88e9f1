"""Checkpoints that prove themselves: digests verified on resume, the previous checkpoint as a fallback,
the config that made a checkpoint, and a fresh start that leaves no rows of a killed attempt (issue 17); no run lost
to a kill in the swap after a fallback, a full disk or a read-only folder, or a forged agent file (issue 22)."""

from __future__ import annotations

import csv
import errno
import hashlib
import io
import json
import os
import re
import shutil
import tempfile
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from runtime.config import resolve_config
from runtime.runs import (
    CHECKPOINT_DIRS,
    TRASH_PREFIX,
    CheckpointWriter,
    RunDir,
    RunDirError,
    json_digest,
    run_dir,
    scan_checkpoints,
    verify_checkpoint,
)
from runtime.training import train
from tests.conftest import registered_toy, train_killed, train_killed_then_resumed

TINY = {"method": "toy", "suite": "humanoid", "task": "stand", "env.n_envs": 2, "steps": 912, "eval.every": 304,
        "checkpoint.every": 304, "agent.learning_starts": 200, "agent.batch_size": 32, "agent.net_arch": "32,32",
        "agent.gradient_steps": 1, "agent.buffer_size": 20000, "eval.episodes": 1, "log.progress": False,
        "log.tensorboard": False}


def _rows(path, name="eval.csv"):
    with open(path / name) as f:
        return [{k: v for k, v in row.items() if k not in ("wall_s", "relabel_s")} for row in csv.DictReader(f)]


@pytest.fixture
def whole(made, toy, tmp_path):
    """The uninterrupted run: this test's own copy of the one `made` trained (``.path``: its run directory)."""
    root, path = made
    shutil.copytree(root / "whole", tmp_path / "whole")
    return SimpleNamespace(path=tmp_path / "whole" / path.relative_to(root / "whole"))


@pytest.fixture
def killed(made, toy, tmp_path):
    """The same run killed after its second checkpoint: ``checkpoint/`` at 608, ``checkpoint.prev/`` at 304 (this
    test's own copy of the one `made` trained)."""
    cfg, path = _copy_killed(made, 2, tmp_path)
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


@pytest.mark.slow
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
    assert any("no checkpoint to resume: starting from step 0, discarding 1 eval rows, 1 update rows" in n
               for n in notes), notes
    assert _rows(rerun.path) == _rows(whole.path)
    assert _rows(rerun.path, "updates.csv") == _rows(whole.path, "updates.csv")


# --- a damaged run directory never costs finished work (issue 14) ----------------------------------------------


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """Made once for the module (`whole` and `killed` hand each test a copy, the tables below copy too): the whole
    run, and the run killed after its first and after its second checkpoint (``checkpoint/`` at 304; ``checkpoint/``
    at 608 and ``checkpoint.prev/`` at 304)."""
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


# --- no run lost after a fallback; a full disk or a read-only folder resumes (issue 22) ---------------------------


class Sigkill(BaseException):
    """Stands in for a SIGKILL at a file event: the event does not happen, nor does any file event after it."""


class FileEvents:
    """The os.rename, os.replace and shutil.rmtree calls on a run directory's checkpoint folders, recorded in order as
    ``op src -> dst`` (relative, random name parts as ``*``); ``kill=(event, nth)`` raises Sigkill at that event.
    ``writes``: those calls on any of the run directory's files (config.json, eval.csv...), in order."""

    def __init__(self, run_path, kill=None):
        self.run_path, self.kill, self.seen, self.writes, self.dead = str(run_path), kill, [], [], False

    def _name(self, path):
        rel = os.path.relpath(os.fspath(path), self.run_path)
        if rel.startswith(".."):
            return None
        if not rel.split(os.sep)[0].startswith(("checkpoint", ".checkpoint-", ".deleting-")):
            return None
        rel = re.sub(r"\.checkpoint-\w+", ".checkpoint-*", rel)
        rel = re.sub(r"\.deleting-(checkpoint(?:\.prev)?)-\w+", r".deleting-\1-*", rel)
        return re.sub(r"\.state\.json\.\w+\.tmp", ".state.json.*.tmp", rel)

    def _event(self, op, *paths):
        names = [self._name(p) for p in paths]
        rels = [os.path.relpath(os.fspath(p), self.run_path) for p in paths]
        if not any(r.startswith("..") for r in rels):
            self.writes.append(f"{op} {' -> '.join(n or r for n, r in zip(names, rels, strict=True))}")
        if all(n is None for n in names):
            return
        event = f"{op} {' -> '.join(n or os.fspath(p) for n, p in zip(names, paths, strict=True))}"
        if self.dead:
            raise Sigkill(event)
        self.seen.append(event)
        if self.kill == (event, self.seen.count(event)):
            self.dead = True
            raise Sigkill(event)

    def install(self, mp):
        rename, replace, rmtree = os.rename, os.replace, shutil.rmtree

        def _rename(src, dst, *args, **kw):
            self._event("rename", src, dst)
            return rename(src, dst, *args, **kw)

        def _replace(src, dst, *args, **kw):
            self._event("replace", src, dst)
            return replace(src, dst, *args, **kw)

        def _rmtree(path, *args, **kw):
            self._event("rmtree", path)
            return rmtree(path, *args, **kw)

        mp.setattr(os, "rename", _rename)
        mp.setattr(os, "replace", _replace)
        mp.setattr(shutil, "rmtree", _rmtree)


STATE_WRITE = "replace .checkpoint-*/.state.json.*.tmp -> .checkpoint-*/state.json"
FALLBACK_EVENTS = [  # the checkpoint file events of a resume that falls back to checkpoint.prev/ (304), to the end
    "rename checkpoint -> checkpoint.damaged-1",  # the damaged newest checkpoint set aside, before anything else
    "rename checkpoint.prev -> checkpoint",  # the intact one made checkpoint/
    STATE_WRITE,  # step 608 complete (in its temp folder)
    "rename checkpoint -> checkpoint.prev",  # 304, verified, demoted
    "rename .checkpoint-* -> checkpoint",
    STATE_WRITE,  # step 912 complete
    "rename checkpoint.prev -> .deleting-checkpoint.prev-*",  # 304 out of the way once 608 verified
    "rename checkpoint -> checkpoint.prev",
    "rename .checkpoint-* -> checkpoint",
    "rmtree .deleting-checkpoint.prev-*",
]
TIMING = ("wall_s", "relabel_s", "wall_time_s")


def _results(path):
    """eval.csv and updates.csv rows and summary.json, without wall-clock timings."""
    summary = {k: v for k, v in json.loads((path / "summary.json").read_text()).items() if k not in TIMING}
    return _rows(path), _rows(path, "updates.csv"), summary


def _checkpoint_names(path):
    return {p.name for p in path.iterdir() if "checkpoint" in p.name or p.name.startswith(TRASH_PREFIX)}


def _fallback_copy(made, dest):
    """The run killed after its second checkpoint, copied to ``dest``, with ``checkpoint/agent.bin`` damaged: a rerun
    falls back to ``checkpoint.prev/`` (step 304). Returns (config, run path, the damaged file's bytes)."""
    shutil.copytree(made[0] / "killed2", dest)
    cfg = resolve_config({**TINY, "out": str(dest)})
    path = run_dir(cfg)
    _flip(path / "checkpoint" / "agent.bin")
    return cfg, path, (path / "checkpoint" / "agent.bin").read_bytes()


@pytest.fixture(scope="module")
def fallback_resume(made, tmp_path_factory):
    """The fallback resume run to its end, its file events recorded: (result, events, notes, path, damaged bytes)."""
    with registered_toy(), pytest.MonkeyPatch.context() as mp:
        cfg, path, damaged = _fallback_copy(made, tmp_path_factory.mktemp("fallback") / "run")
        events, notes = FileEvents(path), []
        events.install(mp)
        result = train(cfg, log=notes.append)
    return result, events, notes, path, damaged


def test_a_fallback_sets_the_damaged_copy_aside_before_anything_else_and_never_demotes_it(made, fallback_resume):
    result, events, notes, path, damaged = fallback_resume
    assert result.status == "resumed"
    assert any("checkpoint/agent.bin fails its sha256 check; resuming from checkpoint.prev/ (step 304)" in n
               for n in notes), notes
    assert any("the damaged checkpoint/ is set aside as checkpoint.damaged-1/ (kept for inspection" in n
               for n in notes), notes
    assert events.seen == FALLBACK_EVENTS
    assert events.writes[:2] == FALLBACK_EVENTS[:2]  # the first writes: config.json is rewritten after them
    assert "config.json" in events.writes[2]
    assert (path / "checkpoint.damaged-1" / "agent.bin").read_bytes() == damaged  # kept, never a checkpoint again
    assert _checkpoint_names(path) == {"checkpoint", "checkpoint.prev", "checkpoint.damaged-1"}
    assert [verify_checkpoint(path / d)["step"] for d in CHECKPOINT_DIRS] == [912, 608]
    assert _results(path) == _results(made[1])


@pytest.mark.parametrize("k", range(len(FALLBACK_EVENTS)), ids=[f"{k}:{e}" for k, e in enumerate(FALLBACK_EVENTS)])
def test_a_kill_at_any_file_event_after_a_fallback_keeps_a_verified_checkpoint_and_resumes_identically(
        made, toy, tmp_path, k):
    cfg, path, damaged = _fallback_copy(made, tmp_path / "run")
    event = FALLBACK_EVENTS[k]
    events = FileEvents(path, kill=(event, FALLBACK_EVENTS[:k + 1].count(event)))
    with pytest.MonkeyPatch.context() as mp:
        events.install(mp)
        with pytest.raises(Sigkill):
            train(cfg, log=lambda *_: None)
    assert events.seen == FALLBACK_EVENTS[:k + 1]  # killed at that event, nothing after it
    # CHECKPOINT_INVARIANT: the newest verified checkpoint is the latest completed one (none lost), damaged copy kept
    latest = 304 + 304 * sum(k > i for i, e in enumerate(FALLBACK_EVENTS) if e == STATE_WRITE)
    assert scan_checkpoints(RunDir(path)).intact[0][1]["step"] == latest
    assert any(p.read_bytes() == damaged for p in path.rglob("agent.bin"))
    notes = []
    rerun = train(cfg, log=notes.append)  # the rerun of the same command
    assert rerun.status == "resumed" and any(f"[resume] {path} from step {latest}" in n for n in notes), notes
    assert _results(path) == _results(made[1])
    assert _checkpoint_names(path) == {"checkpoint", "checkpoint.prev", "checkpoint.damaged-1"}
    assert [verify_checkpoint(path / d)["step"] for d in CHECKPOINT_DIRS] == [912, 608]


OLDER_HARNESS_LEFTOVERS = {  # what an older harness left when killed in the swap after a fallback (issue 22's trials)
    "killed on the delete of checkpoint.prev/": "checkpoint",
    "killed on the rename of checkpoint/ to checkpoint.prev/": "checkpoint.prev",
}


@pytest.mark.parametrize("trial", list(OLDER_HARNESS_LEFTOVERS))
def test_a_complete_temp_folder_beside_only_a_damaged_copy_is_the_checkpoint_a_rerun_resumes_from(
        made, toy, tmp_path, trial):
    cfg, path = _copy_killed(made, 2, tmp_path)
    shutil.copytree(path / "checkpoint", path / ".checkpoint-k1ll3d")  # the resumed run's complete checkpoint (608)
    _flip(path / "checkpoint" / "agent.bin")
    damaged = (path / "checkpoint" / "agent.bin").read_bytes()
    shutil.rmtree(path / "checkpoint.prev")  # the intact copy (304), deleted by the old swap
    (path / "checkpoint").rename(path / OLDER_HARNESS_LEFTOVERS[trial])
    notes = []
    rerun = train(cfg, log=notes.append)
    assert rerun.status == "resumed", notes
    assert any(".checkpoint-k1ll3d/ is a complete checkpoint whose swap into checkpoint/ was cut short; resuming "
               "from .checkpoint-k1ll3d/ (step 608)" in n for n in notes), notes
    assert any(f"the damaged {OLDER_HARNESS_LEFTOVERS[trial]}/ is set aside as checkpoint.damaged-1/" in n
               for n in notes), notes
    assert (path / "checkpoint.damaged-1" / "agent.bin").read_bytes() == damaged
    assert _results(path) == _results(made[1])


def test_damage_to_the_previous_checkpoint_alone_is_reported_when_noticed(made, toy, tmp_path):
    cfg, path = _copy_killed(made, 2, tmp_path)
    _flip(path / "checkpoint.prev" / "envs.npz")
    damaged = (path / "checkpoint.prev" / "envs.npz").read_bytes()
    notes = []
    rerun = train(cfg, log=notes.append)
    assert any("checkpoint.prev/envs.npz fails its sha256 check; resuming from checkpoint/ (step 608)" in n
               for n in notes), notes
    assert any("the damaged checkpoint.prev/ is set aside as checkpoint.damaged-1/" in n for n in notes), notes
    assert rerun.status == "resumed" and _results(path) == _results(made[1])
    assert (path / "checkpoint.damaged-1" / "envs.npz").read_bytes() == damaged


def test_a_checkpoint_damaged_during_a_run_is_set_aside_by_the_next_swap_not_kept_as_the_previous_one(
        made, toy, tmp_path, monkeypatch):
    real = CheckpointWriter.commit

    def commit_then_damage(self, state):
        real(self, state)
        if state["step"] == 608:
            _flip(self.run.path / "checkpoint" / "agent.bin")

    monkeypatch.setattr(CheckpointWriter, "commit", commit_then_damage)
    notes = []
    result = train(resolve_config({**TINY, "out": str(tmp_path / "run")}), log=notes.append)
    assert any("checkpoint/agent.bin fails its sha256 check; set aside as checkpoint.damaged-1/ (kept for "
               "inspection), checkpoint.prev/ kept" in n for n in notes), notes
    names = _checkpoint_names(result.path)
    steps = {d: json.loads((result.path / d / "state.json").read_text())["step"] for d in names}
    assert steps == {"checkpoint": 912, "checkpoint.prev": 304, "checkpoint.damaged-1": 608}
    assert verify_checkpoint(result.path / "checkpoint.prev")["step"] == 304
    assert _results(result.path) == _results(made[1])


def _arm_after_first_checkpoint(mp, path, failure):
    """Make writes in run ``path`` fail as ``failure`` says once its first checkpoint is committed; returns the
    dict that then holds that checkpoint's files (relative path -> bytes)."""
    first = {}
    commit = CheckpointWriter.commit

    def committed(self, state):
        commit(self, state)
        if not first:
            first.update({p.relative_to(path): p.read_bytes() for p in (path / "checkpoint").rglob("*") if p.is_file()})

    mp.setattr(CheckpointWriter, "commit", committed)
    inside = lambda folder: folder is not None and Path(folder).resolve().is_relative_to(path)  # noqa: E731
    full = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))  # a failed write(): no file named
    if failure == "disk full writing a checkpoint":  # buffer.npz half written, then the write fails
        savez = np.savez

        def savez_full(file, *args, **kw):
            savez(file, *args, **kw)
            if first and Path(file).name == "buffer.npz":
                Path(file).write_bytes(Path(file).read_bytes()[: Path(file).stat().st_size // 2])
                raise full

        mp.setattr(np, "savez", savez_full)
    elif failure == "disk full writing a table":  # the data of an atomic write does not reach the disk
        fsync = os.fsync

        def fsync_full(fd):
            if first and inside(os.readlink(f"/proc/self/fd/{fd}")):
                raise full
            fsync(fd)

        mp.setattr(os, "fsync", fsync_full)
    else:  # read-only: the checkpoint's temp folder cannot be made (issue 22's case), or no file at all
        mkdtemp, mkstemp = tempfile.mkdtemp, tempfile.mkstemp

        def refused(kind, real):
            def make(*args, dir=None, prefix=None, **kw):
                if first and inside(dir) and (failure == "read-only run folder" or kind == "dir"):
                    raise OSError(errno.EROFS, os.strerror(errno.EROFS), f"{dir}/{prefix}x7q2ab")
                return real(*args, dir=dir, prefix=prefix, **kw)
            return make

        mp.setattr(tempfile, "mkdtemp", refused("dir", mkdtemp))
        mp.setattr(tempfile, "mkstemp", refused("file", mkstemp))
    return first


WRITE_FAILURES = {  # failure -> the one line, {run} the run directory
    "disk full writing a checkpoint": r"cannot write the checkpoint of step 608 in {run}/ \(No space left on device; "
                                      r"it needs about \d+\.\d [kM]B, [\d.]+ [kMG]B free\): free some space, then "
                                      r"rerun the same command: it resumes from the last checkpoint \(step 304\)",
    "disk full writing a table": r"cannot write {run}/updates\.csv \(No space left on device; [\d.]+ [kMG]B free\): "
                                 r"free some space, then rerun the same command: it resumes from the last checkpoint "
                                 r"\(step 304\)",
    "read-only checkpoint folder": r"cannot write the checkpoint of step 608 in {run}/ \(Read-only file system\): make "
                                   r"{run} writable, then rerun the same command: it resumes from the last checkpoint "
                                   r"\(step 304\)",
    "read-only run folder": r"cannot write {run}/updates\.csv \(Read-only file system\): make {run} writable, then "
                            r"rerun the same command: it resumes from the last checkpoint \(step 304\)",
}


@pytest.mark.slow
@pytest.mark.parametrize("failure", list(WRITE_FAILURES))
def test_a_full_disk_or_a_read_only_folder_exits_2_in_one_line_and_the_rerun_resumes_identically(
        made, toy, tmp_path, capsys, failure):
    from harness.cli import main

    values = {**TINY, "out": str(tmp_path / "run")}
    path = run_dir(resolve_config(values))
    with pytest.MonkeyPatch.context() as mp:
        first = _arm_after_first_checkpoint(mp, path, failure)
        assert main(_cli_args(values)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and "Errno" not in err, err
    assert re.fullmatch(r"harness run: error: " + WRITE_FAILURES[failure].format(run=re.escape(str(path))) + "\n",
                        err), err
    # nothing of the last intact checkpoint was touched, and nothing half-written is left
    assert {p.relative_to(path): p.read_bytes() for p in (path / "checkpoint").rglob("*") if p.is_file()} == first
    assert _checkpoint_names(path) == {"checkpoint"} and not list(path.glob(".*.tmp"))
    assert main(_cli_args(values)) == 0  # space freed, the folder writable again: the same command
    out = capsys.readouterr().out
    assert f"[resume] {path} from step 304" in out, out
    assert _results(path) == _results(made[1])


class _Forged:
    """A pickled object whose loading runs code (it would create ``marker``)."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return open, (self.marker, "w")


SB3_RUN = {**TINY, "agent.backend": "sb3", "steps": 608}  # SB3 (torch) agents: agent.bin is a torch file


@pytest.fixture(scope="module")
def sb3_killed(tmp_path_factory):
    """A tiny SB3-agent run killed after its first checkpoint (step 304)."""
    root = tmp_path_factory.mktemp("sb3")
    with registered_toy(), pytest.MonkeyPatch.context() as mp:
        train_killed(resolve_config({**SB3_RUN, "out": str(root / "run")}), mp, after=1)
    return root / "run"


def _sb3_copy(sb3_killed, tmp_path):
    shutil.copytree(sb3_killed, tmp_path / "run")
    values = {**SB3_RUN, "out": str(tmp_path / "run")}
    return values, run_dir(resolve_config(values)) / "checkpoint"


def test_a_forged_torch_agent_file_is_not_a_safe_checkpoint_and_never_loaded(sb3_killed, toy, tmp_path, capsys):
    import torch

    from harness.cli import main

    values, ckpt = _sb3_copy(sb3_killed, tmp_path)
    marker = tmp_path / "code-ran"
    buf = io.BytesIO()
    torch.save({"policy": _Forged(str(marker))}, buf)
    (ckpt / "agent.bin").write_bytes(buf.getvalue())
    state = json.loads((ckpt / "state.json").read_text())
    state["files"]["agent.bin"] = {"size": len(buf.getvalue()), "sha256": hashlib.sha256(buf.getvalue()).hexdigest()}
    body = {k: v for k, v in state.items() if k != "digest"}
    (ckpt / "state.json").write_text(json.dumps({**body, "digest": json_digest(body)}))
    assert verify_checkpoint(ckpt)["step"] == 304  # the digests hold: only loading could tell
    before = {p: p.read_bytes() for p in ckpt.rglob("*")}
    assert main(_cli_args(values)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert f"error: not a safe checkpoint (it would run code to load): {ckpt / 'agent.bin'}; it was not loaded" in err
    assert "--force" in err and "weights_only" not in err, err
    assert not marker.exists()  # no code of the file ran
    assert {p: p.read_bytes() for p in ckpt.rglob("*")} == before


def test_the_torch_agent_file_a_run_wrote_loads_weights_only_and_resumes(sb3_killed, toy, tmp_path, capsys):
    from harness.cli import main

    values, ckpt = _sb3_copy(sb3_killed, tmp_path)
    assert main(_cli_args(values)) == 0
    assert f"[resume] {ckpt.parent} from step 304" in capsys.readouterr().out

"""Scalars every ``log.every`` steps (runtime/scalars.py) and W&B logging (runtime/wandb_log.py): the numbers against
the episodes and the replay buffer, a resume's steps, the offline W&B run's config and history, the missing-wandb
line and run identity."""

from __future__ import annotations

import struct
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from gymnasium.wrappers import TimeLimit
from stable_baselines3.common.logger import KVWriter, Logger
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from core.config import ConfigError
from runtime.config import resolve_config, to_dict
from runtime.runs import RunDir, config_digest, identity, run_dir
from runtime.scalars import WINDOW, ResumableTensorBoard, TrainingScalars, session_scalars
from runtime.wandb_log import WANDB_PIP, WandbWriter, require_wandb, wandb_name, wandb_run_id
from tasks import get_task

TINY = {"steps": 1200, "env.n_envs": 2, "agent.learning_starts": 200, "eval.every": 600, "eval.episodes": 1,
        "checkpoint.every": 600, "agent.batch_size": 32, "agent.net_arch": "32,32", "agent.buffer_size": 5000,
        "agent.gradient_steps": 1, "log.progress": False, "log.every": 200}
DUMPS = list(range(200, 1201, 200))


def _short(steps: int, lookup: Any = get_task, key: str = "cw10/window-close") -> Any:
    """The task with episodes truncated after ``steps`` steps (many episodes in a tiny run)."""
    task = lookup(*key.split("/"))
    return replace(task, make_env=lambda seed, render=False: TimeLimit(task.make_env(seed), steps))


def _tb(path: Path) -> EventAccumulator:
    acc = EventAccumulator(str(path / "tb"), size_guidance={"scalars": 0})
    acc.Reload()
    return acc


def _series(acc: EventAccumulator, tag: str) -> dict[int, float]:
    events = acc.Scalars(tag)
    steps = [e.step for e in events]
    assert steps == sorted(set(steps)), (tag, steps)  # each step once, in order
    return {e.step: e.value for e in events}


def _wandb_records(path: Path) -> list[Any]:
    """The records of a W&B offline ``.wandb`` file: a LevelDB log (7-byte header, 32 KiB blocks of records with a
    7-byte header each: crc32, length, type 1 full / 2 first / 3 middle / 4 last) of wandb_internal_pb2.Record."""
    from wandb.proto import wandb_internal_pb2 as pb

    data, block = path.read_bytes(), 32768
    assert data[:4] == b":W&B"
    pos, part, records = 7, b"", []
    while pos + 7 <= len(data):
        room = block - pos % block
        if room < 7:
            pos += room
            continue
        _, length, kind = struct.unpack("<IHB", data[pos: pos + 7])
        if kind == 0:  # the block's zero padding
            pos += room
            continue
        part += data[pos + 7: pos + 7 + length]
        pos += 7 + length
        if kind in (1, 4):
            record = pb.Record()
            record.ParseFromString(part)
            records.append(record)
            part = b""
    return records


def _wandb_run(path: Path) -> tuple[Any, dict[str, Any], dict[int, dict[str, float]]]:
    """(the run record, its config, history rows by step) of one offline run folder."""
    import json

    (file,) = path.glob("*.wandb")
    records = _wandb_records(file)
    (run,) = [r.run for r in records if r.WhichOneof("record_type") == "run"]
    config = {u.key: json.loads(u.value_json) for u in run.config.update}
    rows: dict[int, dict[str, float]] = {}
    for r in records:
        if r.WhichOneof("record_type") == "history":
            row = {"/".join(i.nested_key) or i.key: json.loads(i.value_json) for i in r.history.item}
            rows[int(row["_step"])] = row
    return run, config, rows


# ------------------------------------------------------------------------------------------ units, no training


class _Capture(KVWriter):
    def __init__(self) -> None:
        self.dumps: list[tuple[int, dict[str, Any]]] = []

    def write(self, key_values: dict[str, Any], key_excluded: dict[str, tuple[str, ...]], step: int = 0) -> None:
        self.dumps.append((step, dict(key_values)))


def _record(task: list[float], success: float = 0.0) -> dict[str, Any]:
    return {"task_rewards": np.asarray(task, np.float32), "successes": np.r_[np.zeros(len(task) - 1), success]}


def test_dumps_come_at_the_first_step_at_or_after_each_multiple_with_window_means_and_interval_moments() -> None:
    out = _Capture()
    scalars = TrainingScalars(Logger(None, [out]), every=10, n_envs=3, start_step=lambda: 0, wall=lambda: 7.0)
    rng = np.random.default_rng(0)
    shaped: list[float] = []
    task: list[float] = []
    vlm: list[np.ndarray] = []
    acc = np.zeros(3)
    for k in range(1, 41):  # 40 vector steps of 3 envs; env 1 ends an episode every 2 steps, envs 0 and 2 every 4
        rewards = rng.normal(size=3).astype(np.float32)
        r_vlm = rng.normal(size=3).astype(np.float32)
        acc += rewards
        vlm.append(r_vlm)
        infos: list[dict[str, Any]] = [{}, {}, {}]
        for rank, every in ((0, 4), (1, 2), (2, 4)):
            if k % every == 0:
                ret = [1.0] * (every - 1) + [float(rank)]
                infos[rank]["episode_record"] = _record(ret, success=float(rank == 1))
                shaped.append(float(acc[rank]))
                task.append(sum(ret))
                acc[rank] = 0.0
        scalars.on_step(3 * k, rewards, infos, r_vlm)
        if out.dumps and out.dumps[-1][0] == 3 * k:
            step, values = out.dumps[-1]
            n_since = len(vlm) if len(out.dumps) == 1 else (step - out.dumps[-2][0]) // 3
            window = np.concatenate(vlm[-n_since:])
            assert values["rollout/ep_rew_mean"] == pytest.approx(np.mean(shaped[-WINDOW:]), rel=1e-9)
            assert values["rollout/ep_task_rew_mean"] == pytest.approx(np.mean(task[-WINDOW:]), rel=1e-12)
            assert values["method/r_vlm_mean"] == pytest.approx(window.astype(np.float64).mean(), rel=1e-9)
            assert values["method/r_vlm_std"] == pytest.approx(window.astype(np.float64).std(), rel=1e-9)
            assert values["time/total_timesteps"] == step and values["time/time_elapsed"] == 7.0
    # steps 3, 6, ...: the first at or after 10, 20, ..., 120
    assert [s for s, _ in out.dumps] == [12, 21, 30, 42, 51, 60, 72, 81, 90, 102, 111, 120]
    assert len(shaped) == 40 and len(scalars.shaped) == 40  # fewer than WINDOW: all of them
    last = out.dumps[-1][1]
    lengths = [4] * 10 + [2] * 20 + [4] * 10
    assert last["rollout/ep_len_mean"] == pytest.approx(np.mean(lengths))
    assert last["rollout/success_rate"] == pytest.approx(20 / 40)  # env 1's episodes end successful


def test_the_window_keeps_the_last_hundred_episodes_and_a_resumed_session_skips_partial_shaped_returns() -> None:
    out = _Capture()
    scalars = TrainingScalars(Logger(None, [out]), every=1000, n_envs=1, start_step=lambda: 0, wall=lambda: 0.0)
    for k in range(1, 151):  # 150 one-step episodes of return k
        scalars.on_step(k, np.array([k], np.float32), [{"episode_record": _record([float(k)])}], None)
    scalars.dump(150)
    values = out.dumps[-1][1]
    assert values["rollout/ep_rew_mean"] == values["rollout/ep_task_rew_mean"] == np.mean(range(51, 151))
    assert "method/r_vlm_mean" not in values  # no per-step r_VLM: none logged
    # a session resumed at step 150 mid-episode: the episode's first 2 steps were the killed session's
    resumed = TrainingScalars(Logger(None, [out]), every=1000, n_envs=1, start_step=lambda: 150, wall=lambda: 0.0)
    resumed.on_step(151, np.array([5.0], np.float32), [{"episode_record": _record([1.0, 1.0, 5.0])}], None)
    resumed.on_step(152, np.array([2.0], np.float32), [{"episode_record": _record([2.0])}], None)
    resumed.dump(152)
    values = out.dumps[-1][1]
    assert values["rollout/ep_rew_mean"] == 2.0  # the partial episode's shaped return is left out
    assert values["rollout/ep_task_rew_mean"] == 4.5 and values["rollout/ep_len_mean"] == 2.0  # its record is whole
    # state_dict: a checkpoint that keeps the windows continues them exactly
    again = TrainingScalars(Logger(None, [out]), every=1000, n_envs=1, start_step=lambda: 150, wall=lambda: 0.0)
    again.load_state_dict(scalars.state_dict())
    again.on_step(151, np.array([5.0], np.float32), [{"episode_record": _record([5.0])}], None)
    again.dump(151)
    assert out.dumps[-1][1]["rollout/ep_rew_mean"] == np.mean([*range(52, 151), 5.0])


def test_a_resumed_tensorboard_writer_purges_the_killed_sessions_steps_after_the_checkpoint(tmp_path: Path) -> None:
    first = ResumableTensorBoard(str(tmp_path / "tb"), lambda: 0)
    for step in (1, 2, 3, 4):
        first.write({"x": float(step)}, {"x": None}, step)  # killed after step 4; its checkpoint: step 2
    assert (tmp_path / "tb").is_dir()
    resumed = ResumableTensorBoard(str(tmp_path / "tb"), lambda: 2)
    for step in (3, 4, 5):
        resumed.write({"x": 10.0 * step}, {"x": None}, step)
    resumed.close()
    assert _series(_tb(tmp_path), "x") == {1: 1.0, 2: 2.0, 3: 30.0, 4: 40.0, 5: 50.0}


class _FakeRun:
    def __init__(self, step: int) -> None:
        self.step, self.logged, self.finished = step, [], 0

    def log(self, data: dict[str, Any], step: int) -> None:
        self.logged.append((step, data))

    def finish(self) -> None:
        self.finished += 1


def test_the_wandb_writer_logs_numbers_at_the_step_skips_a_resumed_runs_past_steps_and_finishes_once() -> None:
    run = _FakeRun(step=41)  # a resumed online run whose history reached step 40
    writer = WandbWriter(run)
    values = {"a": np.float32(1.5), "b": 2, "c": "text", "d": True, "e": np.int64(3)}
    excluded: dict[str, tuple[str, ...] | None] = {k: None for k in values}
    writer.write(values, excluded, 40)
    writer.write(values, {**excluded, "b": ("wandb",)}, 41)
    assert run.logged == [(41, {"a": 1.5, "e": 3})]
    writer.close()
    writer.close()
    writer.write(values, excluded, 50)
    assert run.finished == 1 and len(run.logged) == 1


@pytest.mark.parametrize(("sets", "message"), [
    ({"log.every": 0}, "log.every must be a positive integer"),
    ({"log.wandb_project": "a/b"}, "log.wandb_project must be a non-empty name"),
    ({"log.wandb_mode": "cloud"}, "log.wandb_mode"),
])
def test_bad_log_settings_are_one_line_errors(sets: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        resolve_config(sets)


def test_the_new_log_fields_leave_run_ids_unchanged() -> None:
    new = ("every", "wandb", "wandb_project", "wandb_entity", "wandb_group", "wandb_mode")
    for method in ("task-only", "mvr"):
        now = to_dict(resolve_config({"method": method, "steps": 1000}))
        before = {**now, "log": {k: v for k, v in now["log"].items() if k not in new}}  # a config.json of before
        changed = to_dict(resolve_config({"method": method, "steps": 1000, "log.every": 16, "log.wandb": True,
                                          "log.wandb_project": "p", "log.wandb_mode": "online"}))
        assert config_digest(before) == config_digest(now) == config_digest(changed), method
        assert not any(k.startswith("log.") for k in identity(changed))


def test_log_wandb_without_wandb_installed_is_one_line_before_training(tmp_path: Path, monkeypatch: Any,
                                                                        capsys: Any) -> None:
    from harness.cli import main

    monkeypatch.setitem(sys.modules, "wandb", None)  # `import wandb` fails as when it is not installed
    args = ["run", "--steps", "16", "--out", str(tmp_path), "--set", "log.wandb=true", "--set", "log.progress=false"]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err == ("harness run: error: log.wandb=true needs the wandb package, which is not installed: "
                   f"{WANDB_PIP} (or set log.wandb=false)")
    assert WANDB_PIP == "pip install 'mvr-harness[wandb]'"
    assert not any(tmp_path.rglob("config.json"))  # nothing of the run is left
    disabled = resolve_config({"log.wandb": True, "log.wandb_mode": "disabled", "out": str(tmp_path)})
    require_wandb(disabled.log)  # disabled: wandb is not needed, nor imported
    scalars = session_scalars(disabled, get_task("cw10", "window-close"), tmp_path, lambda: 0, lambda: 0.0)
    assert [type(w).__name__ for w in scalars.logger.output_formats] == ["ResumableTensorBoard"]


# ------------------------------------------------------------------------------------------ tiny real runs


@pytest.mark.slow
def test_tensorboard_and_wandb_hold_the_interval_scalars_of_the_training_episodes(tmp_path: Path, toy: Any,
                                                                                  monkeypatch: Any) -> None:
    """Toy method (r_VLM = tanh(s_0), w = 0.5, r_task scaled by 0.5, no updates or bonus): the shaped and task
    returns of the 10-step training episodes, and r_VLM over each interval read back from the replay buffer."""
    pytest.importorskip("wandb")
    from runtime.session import TrainingSession

    cfg = resolve_config({**TINY, "method": "toy", "toy.update_every": 10**6, "toy.bonus": 0.0, "log.wandb": True,
                          "seed": 3, "out": str(tmp_path)})
    task = _short(10)
    run = RunDir(run_dir(cfg))
    run.create(cfg, task)
    session = TrainingSession(cfg, task, run)
    episodes: list[Any] = []
    on_episode = session.method.on_episode
    monkeypatch.setattr(session.method, "on_episode", lambda ep: episodes.append(ep) or on_episode(ep))
    session.learn()
    session.scalars.close()
    assert len(episodes) == 120

    def returns(upto: int) -> tuple[float, float]:
        done = [e for e in episodes if e.end_step <= upto][-WINDOW:]
        shaped = [np.sum((0.5 * e.task_rewards + 0.5 * np.tanh(e.observations[:, 0])).astype(np.float32),
                         dtype=np.float64) for e in done]
        return float(np.mean(shaped)), float(np.mean([np.sum(e.task_rewards, dtype=np.float64) for e in done]))

    buf = session.buffer
    r_vlm = np.tanh(buf.observations[: buf.pos, :, 0].astype(np.float64))  # row i: s_t of vector step i + 1
    row_steps = 2 * (np.arange(buf.pos) + 1)
    acc = _tb(run.path)
    rew, task_rew = _series(acc, "rollout/ep_rew_mean"), _series(acc, "rollout/ep_task_rew_mean")
    success, fps = _series(acc, "rollout/success_rate"), _series(acc, "time/fps")
    vlm_mean, vlm_std = _series(acc, "method/r_vlm_mean"), _series(acc, "method/r_vlm_std")
    assert list(rew) == list(task_rew) == list(success) == list(fps) == list(vlm_mean) == DUMPS
    for prev, step in zip([0, *DUMPS], DUMPS, strict=False):
        shaped, task_return = returns(step)
        assert rew[step] == pytest.approx(shaped, rel=1e-5) and task_rew[step] == pytest.approx(task_return, rel=1e-6)
        assert shaped != pytest.approx(task_return, rel=1e-3)  # the two returns are different quantities
        done = [e for e in episodes if e.end_step <= step][-WINDOW:]
        assert success[step] == pytest.approx(np.mean([e.successes[-1] for e in done]))
        interval = r_vlm[(row_steps > prev) & (row_steps <= step)]
        assert vlm_mean[step] == pytest.approx(interval.mean(), rel=1e-4)
        assert vlm_std[step] == pytest.approx(interval.std(), rel=1e-4)
        assert fps[step] > 0
    assert _series(acc, "rollout/ep_len_mean") == {s: 10.0 for s in DUMPS}
    assert _series(acc, "time/total_timesteps") == {s: float(s) for s in DUMPS}
    assert set(DUMPS[1:]) <= set(e.step for e in acc.Scalars("train/critic_loss"))  # agent's train/*, once trained
    assert {"train/actor_loss", "train/ent_coef"} <= set(acc.Tags()["scalars"])

    (folder,) = (run.path / "wandb").glob("offline-run-*")
    wb_run, config, rows = _wandb_run(folder)
    assert wb_run.run_id == wandb_run_id(cfg, run.path) and wb_run.run_id.startswith(config_digest(cfg)[:10])
    assert wb_run.display_name == wandb_name(cfg, task) == "cw10/window-close toy s3"
    assert wb_run.project == "mvr-harness"
    assert config["seed"] == 3 and config["method"] == "toy" and config["log"]["every"] == 200
    assert config["harness"]["run_id"] == config_digest(cfg)[:10]
    for step in DUMPS:
        assert rows[step]["rollout/ep_rew_mean"] == pytest.approx(returns(step)[0], rel=1e-5)
        assert rows[step]["method/r_vlm_std"] == pytest.approx(vlm_std[step], rel=1e-6)
    for row in run.read_eval():  # the eval rows, at their steps
        assert rows[int(row["step"])]["eval/return_mean"] == pytest.approx(row["return_mean"], rel=1e-5)
    assert [int(r["step"]) for r in run.read_eval()] == [608, 1200]


@pytest.mark.slow
def test_a_resumed_run_logs_each_step_once_and_continues_its_wandb_run(tmp_path: Path, monkeypatch: Any) -> None:
    """Killed between checkpoints (at step 800; checkpoint 400), mid-episode (7-step episodes), then resumed."""
    pytest.importorskip("wandb")
    import wandb

    import tasks
    from runtime.session import TrainingSession
    from runtime.training import train
    from tests.conftest import Killed

    real = tasks.get_task
    monkeypatch.setattr(tasks, "get_task", lambda suite, task: _short(7, real, f"{suite}/{task}"))
    cfg = resolve_config({**TINY, "checkpoint.every": 400, "log.wandb": True, "out": str(tmp_path)})
    checkpoint, finished = TrainingSession.checkpoint, TrainingSession.finish_episode

    def dies_at_800(self: Any, step: int) -> None:
        if step == 800:
            raise Killed
        checkpoint(self, step)

    monkeypatch.setattr(TrainingSession, "checkpoint", dies_at_800)
    with pytest.raises(Killed):
        train(cfg, log=lambda *_: None)
    monkeypatch.setattr(TrainingSession, "checkpoint", checkpoint)
    ends: list[tuple[int, int, float]] = []  # (end step, length, task return) of the resumed session's episodes

    def finish_episode(self: Any, rank: int, record: dict[str, Any]) -> float:
        task_rewards = record["task_rewards"]
        ends.append((self.steps, len(task_rewards), float(np.sum(task_rewards, dtype=np.float64))))
        return finished(self, rank, record)

    monkeypatch.setattr(TrainingSession, "finish_episode", finish_episode)
    result = train(cfg, log=lambda *_: None)
    wandb.finish()  # what the process's exit does
    assert result.status == "resumed"

    acc = _tb(result.path)
    rew, task_rew = _series(acc, "rollout/ep_rew_mean"), _series(acc, "rollout/ep_task_rew_mean")
    assert list(rew) == list(task_rew) == DUMPS  # each step once: the killed session's 600 and 800 were purged
    assert list(_series(acc, "eval/return_mean")) == [608, 1200]
    # the envs were 4 steps into an episode at the checkpoint (400 / 2 % 7): those end at 406, whole, as the
    # checkpoint kept their sums and the windows
    partial = [(s, n) for s, n, _ in ends if s - 2 * (n - 1) <= 400]
    assert partial == [(406, 7), (406, 7)]
    monkeypatch.setattr(TrainingSession, "finish_episode", finished)
    whole = train(resolve_config({**TINY, "checkpoint.every": 400, "out": str(tmp_path / "whole")}),
                  log=lambda *_: None)
    ref = _tb(whole.path)
    for key in ("rollout/ep_rew_mean", "rollout/ep_task_rew_mean", "rollout/ep_len_mean", "rollout/success_rate"):
        assert _series(acc, key) == _series(ref, key), key  # what the uninterrupted run logged

    folders = sorted((result.path / "wandb").glob("offline-run-*"))
    assert len(folders) == 2
    (killed_run, _, killed_rows), (resumed_run, _, resumed_rows) = (_wandb_run(f) for f in folders)
    assert killed_run.run_id == resumed_run.run_id == wandb_run_id(cfg, result.path)
    assert max(killed_rows) == 800 and min(resumed_rows) == 600 and max(resumed_rows) == 1200


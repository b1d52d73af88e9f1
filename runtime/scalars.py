"""Training scalars every ``log.every`` environment steps, through the agent's SB3 logger (TensorBoard, W&B).

The harness drives SB3's loop with ``log_interval=None`` and its envs carry no Monitor, so SB3 never dumps its own
``rollout/*`` and ``time/*`` scalars; `TrainingScalars` computes them from the callback's step (the first step at or
after each multiple of ``log.every``), and the dump also writes the ``train/*`` values the agent recorded in its
``train()`` (SBX/SB3: ``actor_loss``, ``critic_loss``, ``ent_coef``, ``ent_coef_loss``, ``learning_rate``; the last
value recorded). Per dump:

- ``rollout/ep_rew_mean``: mean return of the last `WINDOW` finished training episodes in the reward the agent
  stored (eq. 8, shaped, with any end-of-episode bonus; as received online, before later relabels);
- ``rollout/ep_task_rew_mean``: the same episodes' return in r_task, the task term of eq. 8 (the success flag for
  variants that train on the sparse reward); ``rollout/ep_len_mean``; ``rollout/success_rate`` (the final-step
  success flag, as eval.csv's ``success_rate``);
- ``time/fps`` (steps per second since this session's first step), ``time/total_timesteps``, ``time/time_elapsed``
  (the run's wall seconds over all its sessions, as eval.csv's ``wall_s``);
- ``method/r_vlm_mean``, ``method/r_vlm_std``: mean and (population) std of r^VLM(s_t) over the interval's steps,
  as the agent received it (unweighted: the stored term is ``w * r_vlm``), for methods with a per-step r^VLM.

A resume continues the steps: the TensorBoard writer of a resumed session purges what the killed one wrote after the
checkpoint (`ResumableTensorBoard`); the checkpoint holds the episode windows, the open episodes' sums and the
interval's r^VLM moments (`state_dict`), so a resumed run logs the values an uninterrupted one does (fps and its
clock start afresh). Resumed from a checkpoint written before it held them, an episode that began before the resume
counts in the task, length and success means only, its shaped return being partial.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from stable_baselines3.common.logger import KVWriter, Logger, filter_excluded_keys

from runtime.wandb_log import start_wandb, wandb_wanted

if TYPE_CHECKING:
    from runtime.config import RunConfig
    from tasks.base import TaskSpec

WINDOW = 100
"""Finished training episodes the ``rollout/ep_*`` means cover (SB3's ``ep_info_buffer`` length)."""


class ResumableTensorBoard(KVWriter):
    """A TensorBoard writer for the agent's SB3 logger, opened at its first write so that a resumed session purges
    the killed one's steps.

    ``start_step`` gives the step the session started from (0, or the checkpoint's); after a resume the writer opens
    with ``purge_step = start + 1``: TensorBoard hides the earlier session's events after the checkpoint, which the
    resumed session writes again (the checkpoint's own step was logged before the checkpoint and is kept). Written
    on SB3's public `KVWriter` interface: numbers become scalars, text becomes text, anything else is left out."""

    def __init__(self, folder: str, start_step: Callable[[], int]) -> None:
        self.folder, self.start_step = folder, start_step
        self.writer: Any = None

    def write(self, key_values: dict[str, Any], key_excluded: dict[str, tuple[str, ...]], step: int = 0) -> None:
        if self.writer is None:
            from torch.utils.tensorboard import SummaryWriter

            start = int(self.start_step())
            self.writer = SummaryWriter(log_dir=self.folder, purge_step=start + 1 if start > 0 else None)
        for key, value in filter_excluded_keys(key_values, key_excluded, "tensorboard").items():
            if isinstance(value, str):
                self.writer.add_text(key, value, step)
            elif isinstance(value, int | float | np.number) and not isinstance(value, bool | np.bool_):
                self.writer.add_scalar(key, float(value), step)
        self.writer.flush()

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None


class _Moments:
    """Count, mean and M2 of a stream of batches (Chan et al.'s pairwise update): a stable mean and std."""

    def __init__(self, n: int = 0, mean: float = 0.0, m2: float = 0.0) -> None:
        self.n, self.mean, self.m2 = n, mean, m2

    def add(self, values: np.ndarray) -> None:
        x = np.asarray(values, np.float64).ravel()
        if not x.size:
            return
        n_b, mean_b = x.size, float(x.mean())
        m2_b = float(((x - mean_b) ** 2).sum())
        n = self.n + n_b
        delta = mean_b - self.mean
        self.mean += delta * n_b / n
        self.m2 += m2_b + delta * delta * self.n * n_b / n
        self.n = n

    @property
    def std(self) -> float:
        return float(np.sqrt(self.m2 / self.n)) if self.n else 0.0


class TrainingScalars:
    """The interval scalars of one session: episode windows, r^VLM moments, the dump schedule and the fps clock.

    ``logger``: the agent's logger (its ``train/*`` values are dumped with these); ``start_step``: the step the
    session started from (read at the first step: a resume sets it after the session is built); ``wall``: the
    run's wall seconds so far."""

    def __init__(self, logger: Logger, every: int, n_envs: int, start_step: Callable[[], int],
                 wall: Callable[[], float]) -> None:
        self.logger, self.every, self.n_envs = logger, int(every), int(n_envs)
        self.start_step, self.wall = start_step, wall
        self.shaped: deque[float] = deque(maxlen=WINDOW)
        """Shaped returns of the last finished episodes that began in this session (complete returns only)."""
        self.episodes: deque[tuple[float, int, float]] = deque(maxlen=WINDOW)
        """(task return, length, final success) of the last finished episodes."""
        self.returns = np.zeros(self.n_envs, np.float64)
        self.lengths = np.zeros(self.n_envs, np.int64)
        self.r_vlm = _Moments()
        self.last_dump: int | None = None
        self._clock: tuple[float, int] | None = None

    def on_step(self, step: int, rewards: np.ndarray, infos: list[dict[str, Any]],
                r_vlm: np.ndarray | None) -> None:
        """One vector-env step: ``rewards`` as the agent stores them (shaped), ``r_vlm`` of s_t (None: none)."""
        if self.last_dump is None:
            self.last_dump = int(self.start_step())
            self._clock = (time.perf_counter(), step)
        self.returns += np.asarray(rewards, np.float64)
        self.lengths += 1
        for rank, info in enumerate(infos):
            record = info.get("episode_record")
            if record is not None:
                self._finish(rank, record)
        if r_vlm is not None:
            self.r_vlm.add(r_vlm)
        if step // self.every > self.last_dump // self.every:
            self.dump(step)

    def _finish(self, rank: int, record: dict[str, Any]) -> None:
        task = np.asarray(record["task_rewards"], np.float64)
        success = np.asarray(record["successes"])
        if self.lengths[rank] == len(task):  # begun in this session: its shaped return is whole
            self.shaped.append(float(self.returns[rank]))
        self.episodes.append((float(task.sum()), len(task), float(success[-1]) if len(success) else 0.0))
        self.returns[rank], self.lengths[rank] = 0.0, 0

    def values(self, step: int) -> dict[str, float]:
        """The scalars of a dump at ``step`` (the episode means once an episode finished, r^VLM's once it came)."""
        out: dict[str, float] = {}
        if self.shaped:
            out["rollout/ep_rew_mean"] = float(np.mean(self.shaped))
        if self.episodes:
            task, length, success = (np.asarray(c, np.float64) for c in zip(*self.episodes, strict=True))
            out["rollout/ep_task_rew_mean"] = float(task.mean())
            out["rollout/ep_len_mean"] = float(length.mean())
            out["rollout/success_rate"] = float(success.mean())
        if self._clock is not None:
            t0, s0 = self._clock
            elapsed = time.perf_counter() - t0
            if step > s0 and elapsed > 0:
                out["time/fps"] = float(int((step - s0) / elapsed))
        out["time/total_timesteps"] = float(step)
        out["time/time_elapsed"] = round(float(self.wall()), 1)
        if self.r_vlm.n:
            out["method/r_vlm_mean"] = self.r_vlm.mean
            out["method/r_vlm_std"] = self.r_vlm.std
        return out

    def dump(self, step: int) -> None:
        """Record this interval's scalars and dump them with what the agent recorded since the last dump."""
        for key, value in self.values(step).items():
            self.logger.record(key, value)
        self.logger.dump(step)
        self.r_vlm = _Moments()
        self.last_dump = step

    def close(self) -> None:
        """Close the logger's writers (TensorBoard's file; W&B's run, `runtime.wandb_log.WandbWriter`)."""
        self.logger.close()

    # --- for a checkpoint that keeps the windows (JSON values) ---
    def state_dict(self) -> dict[str, Any]:
        """The episode windows, the open episodes' sums and the interval's r^VLM moments (no clock)."""
        return {"shaped": list(self.shaped), "episodes": [list(e) for e in self.episodes],
                "returns": self.returns.tolist(), "lengths": self.lengths.tolist(),
                "r_vlm": [self.r_vlm.n, self.r_vlm.mean, self.r_vlm.m2]}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue from `state_dict` (the env replay of a resume gives the open episodes back their steps)."""
        self.shaped = deque((float(v) for v in state["shaped"]), maxlen=WINDOW)
        self.episodes = deque(((float(r), int(n), float(s)) for r, n, s in state["episodes"]), maxlen=WINDOW)
        self.returns = np.asarray(state["returns"], np.float64)
        self.lengths = np.asarray(state["lengths"], np.int64)
        n, mean, m2 = state["r_vlm"]
        self.r_vlm = _Moments(int(n), float(mean), float(m2))


def session_scalars(cfg: RunConfig, task: TaskSpec, run_path: Path, start_step: Callable[[], int],
                    wall: Callable[[], float]) -> TrainingScalars:
    """The scalars of a session and the logger they dump through: TensorBoard under ``<run>/tb`` (``log.tensorboard``)
    and W&B under ``<run>/wandb`` (``log.wandb``; started here, so a W&B failure comes before training)."""
    writers: list[KVWriter] = []
    if cfg.log.tensorboard:
        writers.append(ResumableTensorBoard(str(run_path / "tb"), start_step))
    if wandb_wanted(cfg.log):
        writers.append(start_wandb(cfg, task, run_path))
    logger = Logger(folder=str(run_path / "tb") if cfg.log.tensorboard else None, output_formats=writers)
    return TrainingScalars(logger, cfg.log.every, cfg.env.n_envs, start_step, wall)

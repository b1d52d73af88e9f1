"""One run in progress: build env, method and agent; the callback that drives the method; evaluation; checkpoints.

The agent (SBX/SB3) owns the loop. `HarnessCallback` shapes each step's reward with `runtime.shaping`
(eq. 8: r = r_task + w * r_VLM(s_t)), hands finished episodes to the method, refits and relabels between
rollouts, evaluates and checkpoints at rollout boundaries (where a resume continues exactly). Agent-library
internals are read and written only through `runtime.agents`. `runtime.training.train` starts or resumes one.
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from core.run_format import SUMMARY_NO_OP
from methods import Episode
from runtime import agents as agent_lib
from runtime.activity import Activity, no_op_reason
from runtime.config import RunConfig
from runtime.evaluation import evaluate, success_bar
from runtime.run_parts import build_run_parts
from runtime.runs import (
    RunDir,
    atomic_write_json,
    config_digest,
)
from runtime.scalars import TrainingScalars, session_scalars
from runtime.session_checkpoint import load_reward, restore_checkpoint, write_checkpoint
from runtime.shaping import Shaping
from runtime.stops import RunStopped, StopRequest
from runtime.wandb_log import require_wandb
from tasks.base import TaskSpec


class HarnessCallback(BaseCallback):
    """Drives the reward method, evaluation, checkpoints and progress from inside the agent's loop."""

    def __init__(self, session: TrainingSession) -> None:
        super().__init__(verbose=0)
        self.s = session

    def _on_rollout_start(self) -> None:
        self.s.at_rollout_boundary()
        self.s.stop_if_asked()

    def _on_rollout_end(self) -> None:
        self.s.policy_keys = agent_lib.policy_key_snapshot(self.model)

    def _on_step(self) -> bool:
        s = self.s
        infos, rewards = self.locals["infos"], self.locals["rewards"]
        # r_VLM of s_t (the state each action was taken from), before this step's episodes reach the method
        r_vlm = s.shaping.r_vlm(agent_lib.last_obs(self.model)) if s.shaping.uses_r_vlm else None
        bonus: np.ndarray | None = None
        for rank, info in enumerate(infos):
            record = info.get("episode_record")
            if record is not None:
                b = s.finish_episode(rank, record)
                if b:  # an end-of-episode reward (RoboCLIP) on the final transition, kept through relabels
                    bonus = np.zeros(len(infos), np.float32) if bonus is None else bonus
                    bonus[rank] = b
        s.activity.on_step(None if r_vlm is None else s.shaping.shape.weight * r_vlm, bonus)
        if r_vlm is not None or bonus is not None or s.shaping.scales_task_reward:
            r_task = np.array(rewards, np.float32)
            rewards[:] = s.shaping.online(r_task, r_vlm, bonus)  # the array the agent stores: shaped in place
            if s.buffer is not None:
                s.buffer.stage_parts(r_task, bonus)
        s.scalars.on_step(s.steps, rewards, infos, r_vlm)  # rewards as stored (shaped); dumps every log.every
        s.progress_tick()
        return True

    def _on_training_end(self) -> None:
        self.s.finish()


class TrainingSession:
    """All state of one run in progress: env, eval env, agent, method, counters and the run directory."""

    def __init__(self, cfg: RunConfig, task: TaskSpec, run: RunDir, log: Any = print) -> None:
        require_wandb(cfg.log)  # log.wandb without wandb installed: one line before anything is built
        self.cfg, self.task, self.run = cfg, task, run
        self.log = log
        """Where notices go (`train`'s ``log``): a damaged checkpoint a swap sets aside."""
        parts = build_run_parts(cfg, task, run_dir=run.path)  # a filming method's missing weights fail here
        self.method = parts.method
        # visual observations: the agent sees concat(state, embedding), reward models the state part only
        self.visual = parts.visual
        self.state_dim = task.obs_dim if self.visual is not None else None
        self.shaping = Shaping(self.method, self.state_dim)
        self.vec, self.env = parts.vec, parts.env
        self.eval_env, self.eval_initial = parts.eval_env, parts.eval_initial
        self.scorer = parts.scorer
        self.agent = parts.agent
        # on-policy agents (PPO) keep no replay buffer: nothing to relabel or checkpoint between rollouts
        self.buffer: agent_lib.ShapedReplayBuffer | None = getattr(self.agent, "replay_buffer", None)
        self.frozen = bool(cfg.reward_from)
        """The method's reward was loaded from ``reward_from`` and is kept: never updated, filmed or relabeled."""
        if self.frozen:
            load_reward(self.method, Path(cfg.reward_from))
        if self.method.shape.sample_time:
            if self.buffer is None:
                raise ValueError(f"method {cfg.method!r} rewards sampled batches and needs an off-policy agent "
                                 "(any agent.name; not a method variant's PPO)")
            self.buffer.batch_reward = self.shaping.batch_reward(self.method.batch_reward)
        relay = self.method.relay_spec()
        if relay is not None and self.state_dim is not None:
            relay = replace(relay, batch_reward=self.shaping.batch_reward(relay.batch_reward))
        self.relay = (agent_lib.RelayAgent(self.agent, cfg.agent, relay, cfg.steps or 0, cfg.env.n_envs)
                      if relay is not None else None)
        self.policy_keys: dict[str, np.ndarray] | None = agent_lib.policy_key_snapshot(self.agent)
        self.episodes_seen = 0
        self.activity = Activity()
        """What the method did: `no_op` says when it never acted."""
        self.stop: StopRequest | None = None
        """Set by `train`: a signal asking the run to stop at the next rollout boundary."""
        self.last_eval_step = 0
        self.last_ckpt_step = 0
        self.started_at_step = 0
        self.wall_start = time.time()
        self.wall_before = 0.0  # wall time spent in earlier (killed) sessions of this run
        self._bar: Any = None
        self._setup_logger()

    # --- setup ---
    def _setup_logger(self) -> None:
        self.scalars: TrainingScalars = session_scalars(self.cfg, self.task, self.run.path,
                                                        lambda: self.started_at_step, self.wall_elapsed)
        """The ``log.every`` scalars and the agent's logger they dump through (TensorBoard, W&B)."""
        self.agent.set_logger(self.scalars.logger)

    @property
    def steps(self) -> int:
        return int(self.agent.num_timesteps)

    # --- the loop's hooks ---
    def finish_episode(self, rank: int, record: dict[str, Any]) -> float:
        """Hand a finished episode to the method (and its scored segments); return its end-of-episode bonus."""
        ep = Episode(index=self.episodes_seen, env_rank=rank, end_step=self.steps, **record)
        self.episodes_seen += 1
        self.method.on_episode(ep)
        views = self.method.wants_render(ep) if not self.frozen else []
        if views and self.scorer is not None:
            segments = self.scorer.score_episode(ep, views)
            self.activity.filmed += 1
            self.activity.segments += len(segments)
            if segments:
                self.method.on_segments(ep, segments)
        return float(self.method.episode_bonus(ep)) if self.method.shape.episode_bonus else 0.0

    def at_rollout_boundary(self) -> None:
        step = self.steps
        if step == self.started_at_step and step > 0:
            return  # the boundary a resume starts from was handled before the checkpoint
        report = self.method.update(step) if not self.frozen else None
        if self.relay is not None and step > self.cfg.agent.learning_starts:  # when the agents train
            self.relay.train()
        if report is not None:
            self.activity.on_update(step, report.reward_changed, report.metrics)
            if report.reward_changed and self.buffer is not None:
                t0 = time.perf_counter()
                n = self.buffer.relabel(self.shaping.relabel_reward)
                report.metrics["relabeled"] = float(n)
                report.metrics["relabel_s"] = time.perf_counter() - t0
            self.run.append_updates({"step": float(step), **report.metrics})
            self._log_scalars("method", report.metrics, step)
        if step >= self.last_eval_step + self.cfg.eval.every:
            self.run_eval(step)
        if step >= self.last_ckpt_step + self.cfg.checkpoint.every:
            self.checkpoint(step)

    def stop_if_asked(self) -> None:
        """At a rollout boundary (after its update, evaluation and checkpoint): when a signal asked the run to
        stop, write the checkpoint of this step and raise RunStopped, which says what was kept."""
        if self.stop is None or self.stop.signal is None:
            return
        step = self.steps
        if self.last_ckpt_step < step or step == 0:
            self.checkpoint(step)
        raise RunStopped(self.run.path, self.stop.signal, step, step)

    def no_op(self) -> str | None:
        """Why the method never acted in this run (one line), or None."""
        return no_op_reason(self.method, self.activity, steps=self.steps, episodes=self.episodes_seen,
                            n_envs=self.cfg.env.n_envs, episode_steps=self.task.episode_steps)

    def run_eval(self, step: int) -> dict[str, float]:
        row = evaluate(self.agent, self.eval_env, self.cfg.eval.episodes, self.eval_initial,
                       self.cfg.eval.deterministic, self.method, success_bar=success_bar(self.task),
                       progress=self.task.progress)
        row = {"step": float(step), **row, "wall_s": round(self.wall_elapsed(), 1)}
        self.run.append_eval(row)
        self.last_eval_step = step
        self._log_scalars("eval", {k: v for k, v in row.items() if k not in ("step",)}, step)
        if self._bar is not None:
            self._bar.set_postfix(ret=f"{row['return_mean']:.1f}", succ=f"{row['success_rate']:.2f}", refresh=False)
        return row

    def _log_scalars(self, prefix: str, metrics: dict[str, float], step: int) -> None:
        for k, v in metrics.items():
            self.agent.logger.record(f"{prefix}/{k}", v)
        self.agent.logger.dump(step)

    def wall_elapsed(self) -> float:
        return self.wall_before + time.time() - self.wall_start

    def progress_tick(self) -> None:
        if self._bar is not None:
            self._bar.update(self.cfg.env.n_envs)

    def finish(self) -> None:
        step = self.steps
        # the final step is a boundary too: a method update due now runs (and is checkpointed), as an extended
        # run resuming from this checkpoint skips its first boundary
        self.at_rollout_boundary()
        if self.last_eval_step < step:
            self.run_eval(step)
        if self.last_ckpt_step < step:
            self.checkpoint(step)
        rows = self.run.read_eval()
        final = rows[-1] if rows else {}
        atomic_write_json(self.run.summary_path, {
            "complete": True,
            "steps": step,
            "config_digest": config_digest(self.cfg),
            "final": {k: final.get(k) for k in ("return_mean", "return_std", "success_rate")},
            "evaluations": len(rows),
            "episodes": self.episodes_seen,
            "wall_time_s": round(self.wall_elapsed(), 2),
            "method_diagnostics": self.method.diagnostics(),
            SUMMARY_NO_OP: self.no_op(),
        })

    # --- checkpoints ---
    def checkpoint(self, step: int) -> None:
        """Write the checkpoint of ``step``; a full disk or a read-only folder is a one-line RunWriteError."""
        write_checkpoint(self, step)

    def restore(self, ckpt: Path, state: dict[str, Any]) -> None:
        """Load a checkpoint written by `checkpoint` (verified by `select_checkpoint`) into this fresh session."""
        restore_checkpoint(self, ckpt, state)

    # --- run it ---
    def learn(self) -> None:
        total = int(self.cfg.steps or 0)
        remaining = total - self.steps
        if self.cfg.log.progress:
            from tqdm import tqdm

            # a log file (CI, nohup, a cluster job) gets a line every 30 s instead of a redraw every second
            interval = 1.0 if sys.stderr.isatty() else 30.0
            self._bar = tqdm(total=total, initial=self.steps, unit="step", dynamic_ncols=True, file=sys.stderr,
                             desc=f"{self.task.key} {self.cfg.method} s{self.cfg.seed}", mininterval=interval,
                             maxinterval=max(10.0, interval))
        try:
            if remaining > 0:
                self.agent.learn(total_timesteps=remaining, callback=HarnessCallback(self),
                                 reset_num_timesteps=self.steps == 0, log_interval=None)
            else:
                self.finish()
        finally:
            if self._bar is not None:
                self._bar.close()
            self.env.close()
            self.eval_env.close()
            if self.scorer is not None:
                self.scorer.close()
            self.scalars.close()  # TensorBoard's file; the W&B run finished with the run (stopped or complete)


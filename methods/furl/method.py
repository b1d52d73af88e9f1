"""FuRL (Fu et al. 2024, fuyw/FuRL) on the harness, as the MVR paper ran it (appendix "Comparison with FuRL").

Faithful to FuRL: two projection heads over frozen VLM embeddings; r_vlm = cosine of the projections;
the alignment loss before the first success (rank frames by their goal distance) and after it (positive
> lagged positive, positive > negative); the critic reward (success - 1) + rho * r_vlm recomputed for
every sampled batch (the buffer's ``batch_reward`` hook); relay RL with a task-reward SAC agent in
alternating segments of {50, 100, 150, 200} steps until 2500 positives, both agents on one buffer.

On MVR's schedule (the MVR paper: "a VLM interaction and representation update schedule comparable to
MVR's, i.e. fitting a reward model based on a similar rendering frequency"): one of every
``render_every`` episodes is filmed from one view, a frame every ``frame_stride`` steps, instead of
every frame; a state model g(s) is fitted (MSE, early stopping, every ``update_every`` steps) to the
frozen embeddings of the filmed frames, and r_vlm(s') = cos(head_img(g(s')), head_txt(text)). The heads
train on the filmed frames' true embeddings, one step per agent gradient step (FuRL: one per env step).

Deviations, all forced by what exists here: the backbone is CLIP RN50 (``clip:RN50/openai``, 1024-d
like LIV, which is CLIP RN50 fine-tuned; LIV has no loader here); the goal embedding of the
before-success loss is the prompt's text embedding (FuRL uses the last frame of a scripted oracle
episode); positives are counted for the relay threshold over all episodes' states (filmed or not)
because only some frames are filmed; the lagged positive is ``round(gap / frame_stride)`` filmed frames
earlier (FuRL: exactly ``gap`` steps; its code takes the index modulo the valid count, a slip not
reproduced); the main agent is the configured one (TQC by default, FuRL used SAC: ``--agent sac``); the
relay agent is SB3/SBX SAC (target entropy -|A|, FuRL's -|A|/2), and learns at the main agent's cadence;
``task_reward=auto`` uses success - 1 only where the task has a success flag (MetaWorld) and r_task
elsewhere, as the MVR paper's humanoid runs "combine task rewards with VLM-based rewards".
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from methods.base import (
    Episode,
    Filming,
    RelaySpec,
    RewardMethod,
    RewardShape,
    RunView,
    Segment,
    TextEncoder,
    UpdateReport,
)
from methods.cadence import RefitCadence
from methods.common import (
    NumpyMLP,
    RegressionData,
    StateModel,
    fit_regression,
    load_torch_state,
    one_torch_thread,
    single_view,
    torch_state,
)
from methods.furl.buffers import EmbeddingBuffers, positive_mask
from methods.furl.heads import NumpyHeads, ProjectionHeads, loss_after_success, loss_before_success
from methods.furl.relay import RelaySchedule
from tasks.base import TaskSpec

DEFAULT_BACKBONE = "clip:RN50/openai"


class Furl(RewardMethod):
    """Fuzzy VLM rewards from online-aligned projection heads, recomputed per sampled batch; relay RL."""

    cadence: RefitCadence
    """Refits every ``update_every`` steps (`methods.cadence`)."""

    name = "furl"
    shape = RewardShape(sample_time=True)  # the stored reward is r_task; FuRL's is computed per sampled batch

    @classmethod
    def declared_filming(cls, cfg: RunView, task: TaskSpec) -> Filming:
        """Single frames (segments of length 1: FuRL embeds images), one every ``frame_stride`` steps, one view."""
        f = cfg.method_config
        return Filming(cfg.vlm.backbone or DEFAULT_BACKBONE, (single_view(task, f.view),), 1, f.frame_stride)

    def __init__(self, cfg: RunView, task: TaskSpec) -> None:
        super().__init__(cfg, task)
        f = self.config
        (self.view,) = self.camera_views()
        self.sparse = f.task_reward == "sparse" or (f.task_reward == "auto" and task.metric == "success")
        self.rng = np.random.default_rng([cfg.seed, 0x46524C])
        self.frames = RegressionData(f.dataset_size)
        self.embeddings = EmbeddingBuffers(f.embed_buffer_size, lag=max(1, round(f.gap / f.frame_stride)))
        self.schedule = RelaySchedule(cfg.env.n_envs, f.relay_segments, self.rng) if f.relay else None
        self.fit_settings = f
        self.text: np.ndarray | None = None
        self.heads: ProjectionHeads | None = None
        self.embedder: StateModel | None = None
        self._heads_np: NumpyHeads | None = None
        self._g: NumpyMLP | None = None
        self.cadence = RefitCadence(f.update_every)
        self.counts = {"positives": 0, "relay_steps": 0, "proj_updates": 0, "embedder_fits": 0, "episodes": 0}
        self.relay_stopped_at = -1
        self.last_loss = float("nan")
        self._batch = [0.0, 0.0]  # running sum and count of sampled r_vlm

    # --- wiring ---
    def setup(self, encode_text: TextEncoder | None) -> None:
        if encode_text is not None:
            self.set_text_embedding(encode_text([self.task.prompt])[0])

    def relay_spec(self) -> RelaySpec | None:
        """Relay RL: a task-reward SAC agent (FuRL's settings) acting in the schedule's segments until the threshold."""
        if self.schedule is None:
            return None
        f, n_envs = self.config, self.cfg.env.n_envs
        overrides = {"name": "sac", "use_sde": False, "learning_rate_start": f.relay_lr,
                     "learning_rate_end": f.relay_lr, "net_arch": tuple(f.relay_net_arch),
                     "buffer_size": 2 * n_envs, "learning_starts": 0}
        return RelaySpec(overrides, self.task_reward_batch, self._relay_acting, lambda: self.relay_active,
                         noise=float(f.relay_noise), seed=self.cfg.seed + 7919)

    def set_text_embedding(self, text: np.ndarray) -> None:
        """The prompt's frozen embedding [D]; builds the heads and the state model for that width."""
        self.text = np.asarray(text, np.float32).reshape(-1)
        f, dim = self.config, len(self.text)
        with torch.random.fork_rng():  # deterministic weights without moving the global torch generator
            torch.manual_seed(self.cfg.seed)
            self.heads = ProjectionHeads(dim, f.proj_hidden, f.proj_dim)
            self.embedder = StateModel(self.task.obs_dim, f.hidden, dim, normalize=True)
        self.head_opt = torch.optim.Adam(self.heads.parameters(), lr=f.proj_lr)
        self.embedder_opt = torch.optim.AdamW(self.embedder.parameters(), lr=f.lr, weight_decay=f.weight_decay)
        self._heads_np = NumpyHeads(self.heads, self.text)

    # --- rewards ---
    def reward(self, states: np.ndarray) -> np.ndarray:
        """r_vlm(s) = cos(head_img(g(s)), head_txt(text)); zeros before g's first fit."""
        if self._g is None or self._heads_np is None:
            return np.zeros(len(states), np.float32)
        return self._heads_np.reward(self._g(states))

    def task_part(self, r_task: np.ndarray, success: np.ndarray) -> np.ndarray:
        """success - 1 (FuRL's sparse reward) or r_task, per ``furl.task_reward``."""
        return (np.asarray(success, np.float32) - 1.0) if self.sparse else np.asarray(r_task, np.float32)

    def batch_reward(self, obs: np.ndarray, next_obs: np.ndarray, r_task: np.ndarray,
                     success: np.ndarray) -> np.ndarray:
        """The critic reward of a sampled batch: task part + rho * r_vlm(s'), with the heads as they are now."""
        v = self.reward(next_obs)
        self._batch[0] += float(v.sum())
        self._batch[1] += len(v)
        return self.task_part(r_task, success) + self.config.rho * v

    def task_reward_batch(self, obs: np.ndarray, next_obs: np.ndarray, r_task: np.ndarray,
                          success: np.ndarray) -> np.ndarray:
        """The relay agent's reward: the task part only."""
        return self.task_part(r_task, success)

    # --- relay ---
    def _relay_acting(self, warmup: bool) -> np.ndarray:
        """The envs the relay agent acts for at this vector step (none during warmup: all actions are random)."""
        assert self.schedule is not None
        mask = np.zeros(len(self.schedule.ep_step), bool) if warmup else self.schedule.relay_envs()
        self.schedule.advance()
        self.counts["relay_steps"] += int(mask.sum())
        return mask

    @property
    def relay_active(self) -> bool:
        return self.schedule is not None and self.schedule.active

    # --- data ---
    def wants_render(self, episode: Episode) -> list[str] | None:
        return None if episode.index % self.config.render_every else [self.view]

    def on_episode(self, episode: Episode) -> None:
        self.counts["episodes"] += 1
        self.counts["positives"] += int(positive_mask(episode.successes).sum())
        if self.schedule is not None:
            self.schedule.episode_end(episode.env_rank)
            if self.schedule.active and self.counts["positives"] >= self.config.relay_threshold:
                self.schedule.active = False
                self.relay_stopped_at = episode.end_step

    def on_segments(self, episode: Episode, segments: list[Segment]) -> None:
        if not segments:
            return
        emb = np.stack([s.embedding for s in segments]).astype(np.float32)
        steps = np.array([s.start for s in segments])
        index = segments[0].episode_index
        self.frames.add(np.stack([s.states[0] for s in segments]), emb, np.full(len(segments), index))
        ep = episode
        # the frame of state t shows the outcome of step t - 1 (FuRL embeds the frame after each step)
        pos = positive_mask(ep.successes)[np.maximum(steps - 1, 0)]
        if ep.successes.any():
            self.embeddings.add_positive(emb[pos], index)  # frames after the success run are dropped, as FuRL
        else:
            self.embeddings.add_negative(emb)

    # --- learning ---
    def projection_step(self) -> float:
        """One Adam step of the heads on the loss of the current phase; returns the loss."""
        assert self.heads is not None and self.text is not None
        f = self.config
        text = torch.from_numpy(self.text)[None]
        if self.embeddings.ready():
            pos, lag, neg = (torch.from_numpy(x) for x in self.embeddings.sample(f.proj_batch_size, self.rng))
            loss = loss_after_success(self.heads.cosine(pos, text), self.heads.cosine(lag, text),
                                      self.heads.cosine(neg, text), f.margin)
        else:
            assert self.frames.targets is not None
            idx = self.frames.indices()[self.rng.integers(0, len(self.frames), size=f.proj_batch_size)]
            emb = torch.from_numpy(self.frames.targets[idx])
            dist = torch.linalg.vector_norm(emb - text, dim=-1)  # the goal embedding is the prompt's
            loss = loss_before_success(self.heads.cosine(emb, text), dist, f.margin, f.l2_margin)
        self.head_opt.zero_grad()
        loss.backward()
        self.head_opt.step()
        self.counts["proj_updates"] += 1
        return float(loss.detach())

    def update(self, step: int) -> UpdateReport | None:
        f = self.config
        if step > self.cfg.agent.learning_starts:  # when the agents train (SB3: num_timesteps > learning_starts)
            if self.heads is not None and len(self.frames) >= 2:
                with one_torch_thread():
                    for _ in range(f.proj_steps or self.cfg.agent.gradient_steps):
                        self.last_loss = self.projection_step()
                self._heads_np = NumpyHeads(self.heads, self.text)  # type: ignore[arg-type]
        if not self.cadence.due(step):
            return None
        metrics = self.diagnostics()
        if self._batch[1]:
            metrics["batch_r_vlm_mean"] = self._batch[0] / self._batch[1]
        self._batch = [0.0, 0.0]
        if self.embedder is not None and len(self.frames) >= f.min_frames:
            metrics.update(fit_regression(self.embedder, self.embedder_opt, self.frames, self.fit_settings, self.rng))
            self._g = NumpyMLP(self.embedder.net, normalize=True)
            self.counts["embedder_fits"] += 1
            metrics["embedder_fits"] = float(self.counts["embedder_fits"])
        # no relabel: the reward of every sampled batch is computed when it is sampled
        return UpdateReport(step, reward_changed=False, metrics=metrics)

    def diagnostics(self) -> dict[str, float]:
        return {**{k: float(v) for k, v in self.counts.items()}, "relay_active": float(self.relay_active),
                "relay_stopped_at": float(self.relay_stopped_at), "frames": float(len(self.frames)),
                "positive_embeddings": float(self.embeddings.pos_size),
                "negative_embeddings": float(self.embeddings.neg_size),
                "after_first_success": float(self.embeddings.ready()), "proj_loss": self.last_loss}

    # --- checkpoint ---
    def state_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "frames": self.frames.state_dict(), "embeddings": self.embeddings.state_dict(),
            "rng": self.rng.bit_generator.state,
            "next_update": self.cadence.state_dict(), "counts": dict(self.counts),
            "relay_stopped_at": self.relay_stopped_at,
            "last_loss": self.last_loss, "batch": list(self._batch), "fitted": self._g is not None,
        }
        if self.text is not None and self.heads is not None and self.embedder is not None:
            out.update(text=self.text, heads=torch_state(self.heads, self.head_opt),
                       embedder=torch_state(self.embedder, self.embedder_opt))
        if self.schedule is not None:
            out["schedule"] = self.schedule.state_dict()
        return out

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.frames.load_state_dict(state["frames"])
        self.embeddings.load_state_dict(state["embeddings"])
        self.rng.bit_generator.state = state["rng"]
        self.cadence.load_state_dict(state["next_update"])
        self.counts = {k: int(v) for k, v in state["counts"].items()}
        self.relay_stopped_at = int(state["relay_stopped_at"])
        self.last_loss = float(state["last_loss"])
        self._batch = [float(x) for x in state["batch"]]
        if "text" in state:
            if self.text is None:
                self.set_text_embedding(state["text"])
            assert self.heads is not None and self.embedder is not None
            load_torch_state(self.heads, self.head_opt, state["heads"])
            load_torch_state(self.embedder, self.embedder_opt, state["embedder"])
            self._heads_np = NumpyHeads(self.heads, self.text)  # type: ignore[arg-type]
            self._g = NumpyMLP(self.embedder.net, normalize=True) if state["fitted"] else None
        if self.schedule is not None:
            self.schedule.load_state_dict(state["schedule"])

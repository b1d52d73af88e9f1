"""The MVR reward method: schedule, variants, reward evaluation, diagnostics and checkpoint state."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import torch

from core.config import ConfigError
from core.devices import select_device
from core.stats import pearson, spearman
from methods.base import (
    Episode,
    Filming,
    ReferenceSequence,
    RewardMethod,
    RewardShape,
    RunView,
    Segment,
    StateSignal,
    UpdateReport,
)
from methods.cadence import RefitCadence
from methods.common import load_torch_state, torch_state
from methods.mvr.data import ReferenceSet, SegmentDataset
from methods.mvr.relevance import NumpyRelevance, RelevanceModel
from methods.mvr.reward import TabulatedReward, reward_floor
from methods.mvr.trainer import FitSettings, fit
from methods.mvr.variants import AZIMUTHS, VariantSpec, variant_spec
from tasks.base import TaskSpec

SEQ_EPISODE = 1_000_000
RECENT_EPISODES, RECENT_STRIDE = 20, 10
"""The agent's recent states each refit is measured on: every 10th state of the last 20 training episodes."""
"""A segment's sequence id is ``episode_index * SEQ_EPISODE + start`` (D and D_ref keep it)."""
DEFAULT_BACKBONE = "viclip-l"


def mvr_views(spec: VariantSpec, configured: tuple[str, ...], task: TaskSpec) -> list[str]:
    """The views a variant films: ``mvr.views`` (else the rig's MVR views), as the variant changes them."""
    rig = task.camera_rig
    views = list(configured) or rig.mvr_views()
    if spec.n_views is not None:
        views = [f"az{a:03d}" for a in AZIMUTHS[: spec.n_views]]
    if spec.fixed_view is not None:
        views = [spec.fixed_view]
    if spec.hand_camera:
        if "hand" not in rig.extra:
            raise ValueError(f"variant 'hand-camera' needs a hand camera; {task.key}'s rig has none")
        views = views + [rig.extra["hand"]]
    for v in views:
        rig.get(v)  # fails naming the rig's views
    return views


class MVR(RewardMethod):
    """State relevance learned from multi-view video comparisons; reward = log-likelihood against D_ref."""

    cadence: RefitCadence
    """Refits every ``update_every`` steps (`methods.cadence`)."""

    name = "mvr"

    @classmethod
    def declared_filming(cls, cfg: RunView, task: TaskSpec) -> Filming:
        """Segments of ``mvr.segment_length`` steps from the variant's views, by the variant's backbone."""
        m, spec = cfg.method_config, variant_spec(cfg.variant)
        return Filming(cfg.vlm.backbone or spec.backbone or DEFAULT_BACKBONE, tuple(mvr_views(spec, m.views, task)),
                       m.segment_length, m.segment_stride, m.frame_align)

    @classmethod
    def declared_shape(cls, cfg: RunView, task: TaskSpec) -> RewardShape:
        """Eq. (8): r_task (scaled, or the success flag, per variant) + w * r_VLM(s_t) at every step."""
        spec = variant_spec(cfg.variant)
        return RewardShape(weight=cfg.method_config.weight, per_step=True, task_reward_scale=spec.task_reward_scale,
                           sparse_task_reward=spec.sparse_task_reward)

    def __init__(self, cfg: RunView, task: TaskSpec) -> None:
        super().__init__(cfg, task)
        m = self.config
        self.spec = variant_spec(cfg.variant)
        self.views = self.camera_views()
        self.rng = np.random.default_rng([cfg.seed, 0x4D5652])
        torch.manual_seed(cfg.seed)
        try:
            self.device = select_device(m.device)
        except RuntimeError as err:
            raise ConfigError(f"mvr.device={m.device!r}: {err}") from None
        self.model = RelevanceModel(task.obs_dim, m.hidden, m.embed_dim, attention=self.spec.attention).to(self.device)
        self.optimizer = torch.optim.AdamW(self.model.parameters(), lr=m.lr, weight_decay=m.weight_decay)
        self.settings = FitSettings.from_config(m, use_reg=self.spec.use_reg, objective=self.spec.objective,
                                                device=str(self.device))
        self.dataset = SegmentDataset(m.dataset_size)
        self.reference = ReferenceSet(m.reference_k)
        self.f: NumpyRelevance | None = None
        self.table: TabulatedReward | None = None
        self.cadence = RefitCadence(m.update_every)
        self.updates = 0
        self.fit_updates = 0
        """Gradient steps of f over all fits so far (early stopping starts at ``mvr.min_updates``)."""
        self._fresh: dict[str, list[float]] = {"abs_r": [], "f": [], "ret": [], "succ": []}
        self._scored: dict[str, list[float]] = {"psi": [], "ret": [], "succ": []}
        self._recent: list[np.ndarray] = []
        """Every `RECENT_STRIDE`-th state of the last `RECENT_EPISODES` training episodes (how far a refit moves)."""

    # --- reward ---
    def relevance(self, states: np.ndarray) -> np.ndarray:
        """f(s) of a batch of states (zeros before the first fit)."""
        if self.f is None:
            return np.zeros(len(states), np.float32)
        return self.f(states)

    def reward(self, states: np.ndarray) -> np.ndarray:
        if self.f is None:
            return np.zeros(len(states), np.float32)
        f = self.f(states)
        if not self.spec.reference:
            return f.astype(np.float32)
        assert self.table is not None
        return self.table(f)

    # --- analysis hooks ---
    def state_signals(self, states: np.ndarray) -> list[StateSignal]:
        """The learned relevance f(s) (eq. 2; zeros before the first fit)."""
        return [StateSignal("f", "Learned relevance", self.relevance(np.asarray(states, np.float32)))]

    def reference_sequences(self) -> list[ReferenceSequence]:
        """D_ref's members, best first (observations only: D keeps no physics states)."""
        ref = self.reference
        if ref.states is None:
            return []
        return [ReferenceSequence(ref.states[i], float(ref.scores[i]), int(ref.seq[i] // SEQ_EPISODE),
                                  int(ref.seq[i] % SEQ_EPISODE)) for i in range(len(ref))]

    # --- data ---
    def wants_render(self, episode: Episode) -> list[str] | None:
        if episode.index % self.config.render_every:
            return None
        if self.spec.all_views:
            return list(self.views)
        return [self.views[int(self.rng.integers(len(self.views)))]]

    def on_episode(self, episode: Episode) -> None:
        self._recent = [*self._recent, np.asarray(episode.observations[::RECENT_STRIDE], np.float32)]
        self._recent = self._recent[-RECENT_EPISODES:]
        if self.f is None:
            return
        r = self.reward(episode.observations)
        self._fresh["abs_r"].append(float(np.abs(r).mean()))
        self._fresh["f"].append(float(self.relevance(episode.observations).mean()))
        self._fresh["ret"].append(episode.task_return)
        self._fresh["succ"].append(float(episode.successes[-1]) if len(episode.successes) else 0.0)

    def on_segments(self, episode: Episode, segments: list[Segment]) -> None:
        if not segments:
            return
        states = np.stack([s.states for s in segments])
        seq = np.array([s.episode_index * SEQ_EPISODE + s.start for s in segments], np.int64)
        view_ids = np.array([self.views.index(s.view) if s.view in self.views else -1 for s in segments])
        self.dataset.add(states, view_ids, np.stack([s.embedding for s in segments]),
                         np.array([s.score for s in segments], np.float32), seq)
        self.reference.update(states, np.array([s.score for s in segments]), seq)
        self.note_scored_episode(episode, segments)

    # --- learning ---
    def update(self, step: int) -> UpdateReport | None:
        if not self.cadence.due(step):
            return None
        metrics: dict[str, float] = {"dataset_size": float(len(self.dataset)),
                                     "reference_size": float(len(self.reference))}
        metrics.update(self._diagnostics_since_last())
        if len(self.dataset) < self.config.min_segments:
            metrics["skipped_too_few_segments"] = 1.0
            return UpdateReport(step, reward_changed=False, metrics=metrics)
        recent = np.concatenate(self._recent) if self._recent else None
        before = (self.f(recent), self.reward(recent)) if self.f is not None and recent is not None else None
        t0 = time.perf_counter()
        result = fit(self.model, self.optimizer, self.dataset, self.settings, self.rng, self.fit_updates)
        metrics["fit_s"] = time.perf_counter() - t0
        self.fit_updates += int(result["gradient_steps"])
        metrics.update({k: float(v) for k, v in result.items()})
        metrics["fit_updates_total"] = float(self.fit_updates)
        self.refresh()
        self.updates += 1
        metrics["updates"] = float(self.updates)
        if self.table is not None:
            metrics["reference_f_mean"] = float(self.table.f_ref.mean())
        if recent is not None:
            metrics.update(self._moved(recent, before))
        return UpdateReport(step, reward_changed=True, metrics=metrics)

    def _moved(self, recent: np.ndarray, before: tuple[np.ndarray, np.ndarray] | None) -> dict[str, float]:
        """How far this refit moved the reward on the agent's recent states: Spearman of the new f (and r_VLM) with
        the previous ones, and the level and spread of w * r_VLM there."""
        assert self.f is not None
        w_r = self.config.weight * np.asarray(self.reward(recent), np.float64)
        out = {"recent_w_r_vlm_mean": float(w_r.mean()), "recent_w_r_vlm_sd": float(w_r.std()),
               "recent_states": float(len(recent))}
        if before is not None:
            out["f_rank_corr_prev"] = spearman(before[0], self.f(recent))
            out["r_vlm_rank_corr_prev"] = spearman(before[1], w_r)
        return out

    def refresh(self) -> None:
        """Export f to numpy and recompute the reference set's f values and the r_VLM table."""
        self.f = NumpyRelevance(self.model)
        if len(self.reference):
            m = self.config
            self.table = TabulatedReward(self.f(self.reference.flat_states()), m.table_points, m.temperature,
                                         reward_floor(m.weight, m.reward_clip))

    def _diagnostics_since_last(self) -> dict[str, float]:
        out: dict[str, float] = {}
        fr, sc = self._fresh, self._scored
        if fr["abs_r"]:
            out["fresh_abs_r_vlm"] = float(np.mean(fr["abs_r"]))
            out["corr_f_return"] = pearson(fr["f"], fr["ret"])
            out["corr_f_success"] = pearson(fr["f"], fr["succ"])
        if sc["psi"]:
            out["corr_psi_return"] = pearson(sc["psi"], sc["ret"])
            out["corr_psi_success"] = pearson(sc["psi"], sc["succ"])
        self._fresh = {k: [] for k in fr}
        self._scored = {k: [] for k in sc}
        return out

    def note_scored_episode(self, episode: Episode, segments: list[Segment]) -> None:
        """Record an episode's mean psi beside its return (for the psi-return correlation)."""
        if segments:
            self._scored["psi"].append(float(np.mean([s.score for s in segments])))
            self._scored["ret"].append(episode.task_return)
            self._scored["succ"].append(float(episode.successes[-1]) if len(episode.successes) else 0.0)

    def diagnostics(self) -> dict[str, float]:
        return {"updates": float(self.updates), "dataset_size": float(len(self.dataset)),
                "reference_size": float(len(self.reference))}

    # --- checkpoint ---
    def state_dict(self) -> dict[str, Any]:
        return {
            **torch_state(self.model, self.optimizer),
            "dataset": self.dataset.state_dict(),
            "reference": self.reference.state_dict(),
            "rng": self.rng.bit_generator.state,
            "next_update": self.cadence.state_dict(),
            "updates": self.updates,
            "fit_updates": self.fit_updates,
            "fitted": self.f is not None,
            "fresh": self._fresh,
            "scored": self._scored,
            "recent": list(self._recent),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        load_torch_state(self.model, self.optimizer, state)
        self.dataset.load_state_dict(state["dataset"])
        self.reference.load_state_dict(state["reference"])
        self.rng.bit_generator.state = state["rng"]
        self.cadence.load_state_dict(state["next_update"])
        self.updates = int(state["updates"])
        self.fit_updates = int(state.get("fit_updates", 0))  # checkpoints from before min_updates existed: 0
        self._fresh = {k: list(v) for k, v in state["fresh"].items()}
        self._scored = {k: list(v) for k, v in state["scored"].items()}
        self._recent = [np.asarray(a, np.float32) for a in state.get("recent", [])]  # (older checkpoints: none)
        if state["fitted"]:
            self.refresh()

"""VLM-RM in the MVR paper's comparison (appendix "VLM Baselines"): r = r_task + w * f_VLM-RM(s).

VLM-RM rewards every frame with a CLIP goal-baseline score; querying CLIP at every step does not scale,
so the MVR paper films at MVR's rate and fits a state reward model to the CLIP scores with MSE (no
ranking loss, "to ensure maximum consistency with the original"), refitted on MVR's schedule, with the
buffer relabeled after each refit. Here: one of every ``render_every`` episodes is filmed from one
view, a frame every ``frame_stride`` steps (MVR's frame budget), each scored by `GoalBaselineReward`;
f is a two-hidden-layer MLP on the state of the frame. Default backbone: CLIP ViT-H-14 laion2b_s32b_b79k.

Deviations from VLM-RM itself (all the MVR paper's): TQC instead of SAC, the task reward added, a state
model instead of a CLIP query per step. alpha is not given in the MVR paper: 0.5, the VLM-RM repository's.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from core.stats import pearson
from methods.base import Episode, Filming, RewardMethod, RewardShape, RunView, Segment, TextEncoder, UpdateReport
from methods.cadence import RefitCadence
from methods.common import (
    NumpyMLP,
    RegressionData,
    StateModel,
    fit_regression,
    load_torch_state,
    single_view,
    split_prompts,
    torch_state,
)
from methods.vlm_rm.reward import GoalBaselineReward
from tasks.base import TaskSpec


def suite_baseline_prompt(suite: str) -> str:
    """The baseline prompt b its suite registers (`tasks.suite.Suite.baseline_prompt`: VLM-RM's ``a humanoid robot``;
    the analogue ``a robot gripper`` for MetaWorld); ``a robot`` for a suite no longer registered."""
    import tasks

    return tasks.SUITES.get(suite).baseline_prompt if suite in tasks.SUITES else "a robot"

DEFAULT_BACKBONE = "clip:ViT-H-14/laion2b_s32b_b79k"


class VlmRm(RewardMethod):
    """CLIP goal-baseline rewards of filmed frames, regressed on states (MSE) and added to r_task."""

    cadence: RefitCadence
    """Refits every ``update_every`` steps (`methods.cadence`)."""

    name = "vlm-rm"

    @classmethod
    def declared_filming(cls, cfg: RunView, task: TaskSpec) -> Filming:
        """Single frames (segments of length 1: CLIP is an image model), one every ``frame_stride`` steps, one view."""
        c = cfg.method_config
        return Filming(cfg.vlm.backbone or DEFAULT_BACKBONE, (single_view(task, c.view),), 1, c.frame_stride)

    @classmethod
    def declared_shape(cls, cfg: RunView, task: TaskSpec) -> RewardShape:
        """r_task + w * f(s) at every step (``vlm-only``: w * f(s) alone)."""
        return RewardShape(weight=cfg.method_config.weight, per_step=True,
                           task_reward_scale=0.0 if cfg.variant == "vlm-only" else 1.0)

    def __init__(self, cfg: RunView, task: TaskSpec) -> None:
        super().__init__(cfg, task)
        c = self.config
        (self.view,) = self.camera_views()
        self.target_prompts = split_prompts(c.target_prompts) or [task.prompt]
        self.baseline_prompts = split_prompts(c.baseline_prompts) or [suite_baseline_prompt(task.suite)]
        self.rng = np.random.default_rng([cfg.seed, 0x564C4D])
        torch.manual_seed(cfg.seed)
        self.model = StateModel(task.obs_dim, c.hidden, 1)
        self.optimizer = torch.optim.AdamW(self.model.parameters(), lr=c.lr, weight_decay=c.weight_decay)
        self.fit_settings = c
        self.data = RegressionData(c.dataset_size)
        self.clip_reward: GoalBaselineReward | None = None
        self.f: NumpyMLP | None = None
        self.cadence = RefitCadence(c.update_every)
        self.updates = 0
        self._scored: dict[str, list[float]] = {"r": [], "ret": [], "succ": []}

    def setup(self, encode_text: TextEncoder | None) -> None:
        if encode_text is not None:
            self.set_prompt_embeddings(encode_text(self.target_prompts), encode_text(self.baseline_prompts))

    def set_prompt_embeddings(self, target: np.ndarray, baseline: np.ndarray) -> None:
        """Build R from the target and baseline prompt embeddings [N, D] (the harness does this from the scorer)."""
        self.clip_reward = GoalBaselineReward(target, baseline, self.config.alpha)

    # --- reward ---
    def reward(self, states: np.ndarray) -> np.ndarray:
        if self.f is None:
            return np.zeros(len(states), np.float32)
        return self.f(states)[:, 0]

    # --- data ---
    def wants_render(self, episode: Episode) -> list[str] | None:
        return None if episode.index % self.config.render_every else [self.view]

    def on_segments(self, episode: Episode, segments: list[Segment]) -> None:
        if not segments:
            return
        r = self.score_segments(segments)
        states = np.stack([s.states[0] for s in segments])  # one-frame segments: the filmed state
        self.data.add(states, r, np.array([s.episode_index for s in segments]))
        self._scored["r"].append(float(r.mean()))
        self._scored["ret"].append(episode.task_return)
        self._scored["succ"].append(float(episode.successes[-1]) if len(episode.successes) else 0.0)

    def score_segments(self, segments: list[Segment]) -> np.ndarray:
        """The goal-baseline CLIP reward of each filmed frame (what f is regressed on)."""
        if self.clip_reward is None:
            raise RuntimeError("VLM-RM has no prompt embeddings: call setup() or set_prompt_embeddings() first")
        return np.asarray(self.clip_reward(np.stack([s.embedding for s in segments])), np.float32)

    # --- learning ---
    def update(self, step: int) -> UpdateReport | None:
        if not self.cadence.due(step):
            return None
        c = self.config
        metrics: dict[str, float] = {"dataset_size": float(len(self.data))}
        sc = self._scored
        if sc["r"]:
            metrics["clip_reward_mean"] = float(np.mean(sc["r"]))
            metrics["corr_clip_return"] = pearson(sc["r"], sc["ret"])
            metrics["corr_clip_success"] = pearson(sc["r"], sc["succ"])
        self._scored = {k: [] for k in sc}
        if len(self.data) < c.min_frames:
            metrics["skipped_too_few_frames"] = 1.0
            return UpdateReport(step, reward_changed=False, metrics=metrics)
        metrics.update(fit_regression(self.model, self.optimizer, self.data, self.fit_settings, self.rng,
                                      standardize=c.standardize_targets, fresh=self.f is None))
        self.f = NumpyMLP(self.model.net)
        self.updates += 1
        metrics["updates"] = float(self.updates)
        return UpdateReport(step, reward_changed=True, metrics=metrics)

    def diagnostics(self) -> dict[str, float]:
        return {"updates": float(self.updates), "dataset_size": float(len(self.data))}

    # --- checkpoint ---
    def state_dict(self) -> dict[str, Any]:
        return {"torch": torch_state(self.model, self.optimizer), "data": self.data.state_dict(),
                "rng": self.rng.bit_generator.state, "next_update": self.cadence.state_dict(), "updates": self.updates,
                "fitted": self.f is not None, "scored": self._scored}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        load_torch_state(self.model, self.optimizer, state["torch"])
        self.data.load_state_dict(state["data"])
        self.rng.bit_generator.state = state["rng"]
        self.cadence.load_state_dict(state["next_update"])
        self.updates = int(state["updates"])
        self._scored = {k: list(v) for k, v in state["scored"].items()}
        self.f = NumpyMLP(self.model.net) if state["fitted"] else None

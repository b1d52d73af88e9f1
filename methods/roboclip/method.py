"""RoboCLIP (Sontakke et al. 2023): a sparse reward, the similarity of the episode's video to the task prompt.

Each episode's reward is 0 at every step and, at its final transition, ``weight * psi(video, prompt)``,
added there (once) on top of ``task_reward_scale * r_task`` and kept through relabels (the buffer's
``bonus`` column). Two variants:

- ``adapted`` (the default, the MVR paper's RoboCLIP): ViCLIP-L instead of S3D, the harness's agent (TQC)
  instead of PPO, the task reward added. Every episode is filmed by default (``render_every = 1``):
  one 8-frame clip per episode costs about MVR's budget (MVR: 7 segments x 8 frames in 1 of 9 episodes,
  about 6.2 frames and 0.8 clips per episode) and keeps each reward the episode's own similarity, not
  a model's guess. ``render_every = k > 1`` films 1 of k episodes; the others get the prediction of a
  state model fitted (MSE) to the filmed episodes' similarities, refitted every ``update_every`` steps.
- ``original`` (the RoboCLIP repository, as far as the facts allow): S3D HowTo100M, 32 frames, the raw
  dot product of the video and text embeddings, raw 0-255 pixels on MetaWorld (the repository's
  ``metaworld_envs.py``; [0, 1] elsewhere, as its kitchen wrapper; ``roboclip.pixels``), SB3 PPO with
  the repository's settings (n_steps 128,
  one minibatch of n_steps x n_envs, 1 epoch, entropy coefficient 0.5, otherwise SB3 defaults).
  Deviations: frames are rendered at ``render.width x height`` from the run's single view and 32 are
  taken uniformly across the whole episode (the repository centre-crops 250 x 250 from a 480 x 640
  render and keeps every 4th of 128 frames); episodes keep the task's length (the repository cuts them
  at 128 steps) and observations carry no time feature (the repository appends t / 128); the task
  reward is added as the MVR paper's table says (``roboclip.task_reward_scale = 0`` gives the
  repository's purely sparse reward); evaluation uses the harness's protocol.

Episodes shorter than the backbone's clip (e.g. an early humanoid fall, for S3D's 32 frames) cannot be
filmed and get no end-of-episode reward (counted in ``short_episodes``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from core.stats import pearson
from methods.base import Episode, Filming, RewardMethod, RewardShape, RunView, Segment, UpdateReport
from methods.cadence import RefitCadence
from methods.common import (
    NumpyMLP,
    RegressionData,
    StateModel,
    fit_regression,
    load_torch_state,
    single_view,
    torch_state,
)
from tasks.base import TaskSpec

ADAPTED_BACKBONE = "viclip-l"
ORIGINAL_BACKBONE = "s3d-howto100m"


def roboclip_backbone_options(original: bool, backbone: str, pixels: str, task: TaskSpec) -> dict[str, Any]:
    """S3D options: the repository's raw dot product (original) and input range (``roboclip.pixels``)."""
    if backbone != ORIGINAL_BACKBONE:
        if pixels != "auto":
            raise ValueError(f"roboclip.pixels={pixels!r} applies to the {ORIGINAL_BACKBONE} backbone only, "
                             f"not {backbone!r}; leave it 'auto'")
        return {}
    options: dict[str, Any] = {"normalize": False} if original else {}
    if pixels == "auto":  # RoboCLIP's metaworld_envs.py has the /255 commented out; its kitchen wrapper keeps it
        pixels = "raw" if original and getattr(task, "domain", "") == "metaworld" else "unit"
    options["pixels"] = pixels
    return options


class RoboClip(RewardMethod):
    """End-of-episode video-text similarity added to the final transition's reward."""

    cadence: RefitCadence
    """Refits every ``update_every`` steps (`methods.cadence`)."""

    name = "roboclip"

    @classmethod
    def declared_filming(cls, cfg: RunView, task: TaskSpec) -> Filming:
        """One clip spanning the whole episode (length and stride 0) from one view, by the variant's backbone."""
        r = cfg.method_config
        original = (cfg.variant or "adapted") == "original"
        backbone = cfg.vlm.backbone or (ORIGINAL_BACKBONE if original else ADAPTED_BACKBONE)
        return Filming(backbone, (single_view(task, r.view),), 0, 0, r.frame_align,
                       roboclip_backbone_options(original, backbone, r.pixels, task))

    @classmethod
    def declared_shape(cls, cfg: RunView, task: TaskSpec) -> RewardShape:
        """Scaled r_task at every step plus `episode_bonus` on the final transition; no per-step r_VLM."""
        return RewardShape(task_reward_scale=cfg.method_config.task_reward_scale, episode_bonus=True)

    def __init__(self, cfg: RunView, task: TaskSpec) -> None:
        super().__init__(cfg, task)
        r = self.config
        self.original = (cfg.variant or "adapted") == "original"
        (self.view,) = self.camera_views()
        self.bonus_weight = r.weight
        self.rng = np.random.default_rng([cfg.seed, 0x52434C])
        torch.manual_seed(cfg.seed)
        self.model = StateModel(task.obs_dim, r.hidden, 1)
        self.optimizer = torch.optim.AdamW(self.model.parameters(), lr=r.lr, weight_decay=r.weight_decay)
        self.fit_settings = r
        self.data = RegressionData(r.dataset_size)
        self.f: NumpyMLP | None = None
        self.cadence = RefitCadence(r.update_every)
        self.updates = 0
        self._similarity: dict[int, float] = {}
        self.counts = {"episodes": 0, "filmed": 0, "predicted": 0, "short_episodes": 0}
        self._recent: dict[str, list[float]] = {"bonus": [], "sim": [], "ret": [], "succ": []}

    def wants_render(self, episode: Episode) -> list[str] | None:
        return None if episode.index % self.config.render_every else [self.view]

    def on_segments(self, episode: Episode, segments: list[Segment]) -> None:
        if not segments:
            return
        seg = segments[0]  # the whole episode is one clip
        self._similarity[seg.episode_index] = seg.score
        if self.config.render_every > 1:
            states = seg.states[:: self.config.model_stride]
            self.data.add(states, np.full(len(states), seg.score, np.float32),
                          np.full(len(states), seg.episode_index))

    def episode_bonus(self, episode: Episode) -> float:
        """weight * similarity of the filmed episode (or the state model's mean prediction), else 0."""
        self.counts["episodes"] += 1
        filmed = self.wants_render_index(episode.index)
        if episode.index in self._similarity:
            sim = self._similarity.pop(episode.index)
            self.counts["filmed"] += 1
        elif filmed:  # filmed but too short for one clip
            self.counts["short_episodes"] += 1
            return 0.0
        elif self.f is not None:
            sim = float(self.f(episode.observations)[:, 0].mean())
            self.counts["predicted"] += 1
        else:
            return 0.0
        bonus = self.bonus_weight * sim
        self._recent["bonus"].append(bonus)
        self._recent["sim"].append(sim)
        self._recent["ret"].append(episode.task_return)
        self._recent["succ"].append(float(episode.successes[-1]) if len(episode.successes) else 0.0)
        return float(bonus)

    def wants_render_index(self, index: int) -> bool:
        """Whether episode ``index`` is filmed (every ``render_every``-th)."""
        return index % self.config.render_every == 0

    def update(self, step: int) -> UpdateReport | None:
        if not self.cadence.due(step):
            return None
        r = self.config
        metrics: dict[str, float] = {k: float(v) for k, v in self.counts.items()}
        rec = self._recent
        if rec["sim"]:
            metrics.update(bonus_mean=float(np.mean(rec["bonus"])), similarity_mean=float(np.mean(rec["sim"])),
                           corr_similarity_return=pearson(rec["sim"], rec["ret"]),
                           corr_similarity_success=pearson(rec["sim"], rec["succ"]))
        self._recent = {k: [] for k in rec}
        if r.render_every > 1:
            metrics["dataset_size"] = float(len(self.data))
            if len(np.unique(self.data.groups[self.data.indices()])) >= r.min_episodes:
                metrics.update(fit_regression(self.model, self.optimizer, self.data, self.fit_settings, self.rng))
                self.f = NumpyMLP(self.model.net)
                self.updates += 1
                metrics["updates"] = float(self.updates)
        # stored bonuses stay as given: the sparse reward of an episode is fixed when it is stored
        return UpdateReport(step, reward_changed=False, metrics=metrics)

    def diagnostics(self) -> dict[str, float]:
        return {**{k: float(v) for k, v in self.counts.items()}, "updates": float(self.updates)}

    def state_dict(self) -> dict[str, Any]:
        return {"torch": torch_state(self.model, self.optimizer), "data": self.data.state_dict(),
                "rng": self.rng.bit_generator.state, "next_update": self.cadence.state_dict(), "updates": self.updates,
                "fitted": self.f is not None, "counts": dict(self.counts), "recent": self._recent,
                "pending": {str(k): v for k, v in self._similarity.items()}}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        load_torch_state(self.model, self.optimizer, state["torch"])
        self.data.load_state_dict(state["data"])
        self.rng.bit_generator.state = state["rng"]
        self.cadence.load_state_dict(state["next_update"])
        self.updates = int(state["updates"])
        self.counts = {k: int(v) for k, v in state["counts"].items()}
        self._recent = {k: list(v) for k, v in state["recent"].items()}
        self._similarity = {int(k): float(v) for k, v in state["pending"].items()}
        self.f = NumpyMLP(self.model.net) if state["fitted"] else None

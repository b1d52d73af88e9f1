"""From a finished episode to scored segments: cut, render only the needed frames, encode, score, record.

This is the shared machinery of every VLM reward method (DESIGN.md steps 4-5): a method says which
episode to film from which views; `VideoScorer` returns `Segment`s (states in time order, view,
normalised video embedding, video-text similarity).
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from core.rendering import SceneRenderer
from methods.base import Episode, Filming, Segment
from runtime.config import RunConfig
from runtime.segments import render_segments, segment_starts, segment_states
from tasks.base import TaskSpec
from vlm.backbones import backbone_options, make_backbone


class VideoScorer:
    """Renders episodes from recorded physics states, each in its own scene, and scores their segments with a backbone.

    ``model`` is copied by the renderer (its base scene: that model's as given); every episode is drawn in the
    scene it carries."""

    def __init__(self, cfg: RunConfig, task: TaskSpec, backbone: str, model: Any, *, length: int = 64,
                 stride: int = 64, run_dir: Path | None = None, record: bool = False,
                 options: dict[str, Any] | None = None, align: str = "start") -> None:
        """``length`` 0: one clip per whole episode; ``stride`` 0: the clip length; ``align``: a FRAME_ALIGNS entry;
        the backbone's keyword options: its registered section's (`backbone_options`), then ``options``."""
        self.cfg, self.task, self.model = cfg, task, model
        self.length, self.stride, self.align = length, stride, align
        options = {**backbone_options(backbone, cfg), **(options or {})}  # its own section's, then the method's
        self.backbone = make_backbone(backbone, device=cfg.vlm.device, batch_size=cfg.vlm.batch_size,
                                      weights=cfg.vlm.weights, task=task, **options)
        self.text = None if self.scores_states else self.backbone.prompt_embedding(task.prompt)
        self._renderer: SceneRenderer | None = None
        self.run_dir, self.record = run_dir, record
        self.frames_rendered = 0
        self.clips_encoded = 0

    @classmethod
    def filming(cls, cfg: RunConfig, task: TaskSpec, filming: Filming, model: Any, *, run_dir: Path | None = None,
                record: bool = False) -> VideoScorer:
        """The scorer of a method's declared `Filming` (its backbone, options, segment length, stride, alignment)."""
        return cls(cfg, task, filming.backbone, model, length=filming.segment_length, stride=filming.segment_stride,
                   run_dir=run_dir, record=record, options=dict(filming.options), align=filming.frame_align)

    @property
    def scores_states(self) -> bool:
        """Whether the backbone scores segments' states (`VideoTextBackbone.scores_states`), so nothing is rendered
        nor any prompt encoded."""
        return self.backbone.scores_states

    @property
    def renderer(self) -> SceneRenderer:
        if self._renderer is None:
            r = self.cfg.render
            self._renderer = SceneRenderer(self.model, self.task.camera_rig, r.width, r.height, r.visual)
        return self._renderer

    def score_episode(self, ep: Episode, views: list[str]) -> list[Segment]:
        """Segments of ``ep`` from each of ``views`` (several views: the all-view ablation, cost x views)."""
        length = self.length or len(ep.observations)
        stride = self.stride or length
        if length < 1 or (not self.scores_states and length < self.backbone.frames_per_clip):
            return []  # too short for one clip of the backbone's frames
        states = segment_states(ep.observations, length, stride)
        starts = segment_starts(len(ep.observations), length, stride)
        if not starts:
            return []
        out: list[Segment] = []
        frames = None
        if self.scores_states:
            scored = {v: self.backbone.encode_states(states, v) for v in views}
        else:
            if ep.physics is None:
                raise RuntimeError("this episode carries no physics states: the method must declare its filming")
            n_frames = max(1, int(self.backbone.frames_per_clip))
            frames = render_segments(self.renderer, ep.physics, views, scene=ep.scene, length=length,
                                     stride=stride, n_frames=n_frames, align=self.align)  # type: ignore[arg-type]
            scored = {}
            for v in views:
                emb = self.backbone.encode_video(frames[v].frames)
                scored[v] = (emb, self.backbone.similarity(emb, self.text))  # type: ignore[arg-type]  # (None: states)
                self.frames_rendered += int(frames[v].frames.shape[0] * frames[v].frames.shape[1])
                self.clips_encoded += len(emb)
        for v in views:
            emb, score = scored[v]
            for k, start in enumerate(starts):
                out.append(Segment(states=states[k], view=v, embedding=np.asarray(emb[k], np.float32),
                                   score=float(score[k]), episode_index=ep.index, start=int(start)))
        if self.record and self.run_dir is not None and frames is not None:
            self._record(ep, frames, out, length)
        return out

    def _record(self, ep: Episode, frames: dict[str, Any], segments: list[Segment], length: int) -> None:
        from runtime.recording import SegmentScore, record_episode, recording_path

        assert self.run_dir is not None
        name = self.backbone.display_name
        scores = [SegmentScore(s.start, length, s.view, s.score, name) for s in segments]
        r, suite = self.cfg.render, self.cfg.suite_config
        record_episode(recording_path(self.run_dir, ep.index), frames=frames, obs=ep.observations,
                       task_rewards=ep.task_rewards, physics_states=ep.physics, scene=ep.scene,
                       segment_scores=scores,
                       metadata={"task": self.task.key, "prompt": self.task.prompt, "backbone": name,
                                 "end_step": str(ep.end_step), "env": json.dumps(asdict(self.cfg.env)),
                                 "suite": json.dumps(asdict(suite) if suite is not None else {}),
                                 "render": json.dumps({"width": r.width, "height": r.height, "visual": r.visual})})

    def state_dict(self) -> dict[str, Any]:
        """What shapes the scorer's future beyond the method: its backbone's state (a seeded generator's; stateless
        VLMs: empty) and its counters."""
        return {"backbone": self.backbone.state_dict(), "frames_rendered": self.frames_rendered,
                "clips_encoded": self.clips_encoded}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state["backbone"]:
            self.backbone.load_state_dict(state["backbone"])
        self.frames_rendered, self.clips_encoded = int(state["frames_rendered"]), int(state["clips_encoded"])

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()

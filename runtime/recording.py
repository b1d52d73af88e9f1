"""MCAP recordings of rendered episodes, to scrub through what the VLM saw in Foxglove.

One file per episode (``<run_dir>/recordings/episode_000042.mcap``), JSON-encoded messages:
- ``/camera/<view>``: ``foxglove.CompressedImage`` (the Foxglove schema; PNG by default, lossless and
  written with the standard library; JPEG when Pillow is installed and ``image_format="jpeg"``), one
  message per rendered frame, stamped at its step;
- ``/state``: ``mvr_harness.State`` (step, observation vector, task reward, and the physics state used
  for re-rendering when given);
- ``/segment_score``: ``mvr_harness.SegmentScore`` (start, length, view, score, backbone), stamped at
  the segment's start, so Foxglove can plot scores beside the frames;
- ``/scene``: ``mvr_harness.Scene``, one message at step 0: what the episode's reset wrote into the model
  (`core.rendering.capture_scene`), without which its physics states draw other objects' placements;
- an MCAP metadata record ``episode`` (prompt, backbone, task, the run's ``env`` and ``render`` settings as
  JSON, whatever the caller adds).
Message times are ``step * dt`` seconds. `read_recording` reads a file back into arrays, `rerender` draws a
recording's frames again from its states and scene alone, and `list_recordings` lists a run's files (for
``harness show``).
"""

from __future__ import annotations

import base64
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from core.rendering import Scene, scene_from_json, scene_to_json
from runtime.images import decode_image, encode_image

RECORDINGS_DIR = "recordings"
STATE_TOPIC, SCORE_TOPIC, SCENE_TOPIC, CAMERA_PREFIX = "/state", "/segment_score", "/scene", "/camera/"

_TIME = {"type": "object", "title": "time", "properties": {
    "sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}}
COMPRESSED_IMAGE_SCHEMA: dict[str, Any] = {
    "title": "foxglove.CompressedImage", "description": "A compressed image", "type": "object",
    "properties": {
        "timestamp": {**_TIME, "description": "Timestamp of image"},
        "frame_id": {"type": "string", "description": "Frame of reference for the image"},
        "data": {"type": "string", "contentEncoding": "base64", "description": "Compressed image data"},
        "format": {"type": "string", "description": "Image format: jpeg, png, webp or avif"},
    },
}
STATE_SCHEMA: dict[str, Any] = {
    "title": "mvr_harness.State", "description": "One environment step of a recorded episode", "type": "object",
    "properties": {
        "timestamp": _TIME, "step": {"type": "integer"},
        "obs": {"type": "array", "items": {"type": "number"}, "description": "observation vector"},
        "task_reward": {"type": "number"},
        "physics": {"type": "array", "items": {"type": "number"}, "description": "physics state (re-rendering)"},
    },
}
SCENE_SCHEMA: dict[str, Any] = {
    "title": "mvr_harness.Scene", "description": "Model fields the episode's reset wrote (object and goal placements)",
    "type": "object",
    "properties": {"timestamp": _TIME, "fields": {"type": "object", "description": "model field -> nested arrays"}},
}
SCORE_SCHEMA: dict[str, Any] = {
    "title": "mvr_harness.SegmentScore", "description": "A backbone's video-text score of one segment",
    "type": "object",
    "properties": {
        "timestamp": _TIME, "start": {"type": "integer"}, "length": {"type": "integer"}, "view": {"type": "string"},
        "score": {"type": "number"}, "backbone": {"type": "string"},
    },
}


# ------------------------------------------------------------------------------------------- writer


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def recording_path(run_dir: str | Path, episode: int, suffix: str = "") -> Path:
    """``<run_dir>/recordings/episode_<6 digits><suffix>.mcap``."""
    return Path(run_dir) / RECORDINGS_DIR / f"episode_{int(episode):06d}{suffix}.mcap"


class EpisodeRecorder:
    """Write one episode's frames (per view), states, task rewards and segment scores to an MCAP file."""

    def __init__(self, path: str | Path, *, dt: float = 0.05, image_format: str = "png", jpeg_quality: int = 90,
                 metadata: Mapping[str, Any] | None = None) -> None:
        from mcap.writer import CompressionType, Writer

        if dt <= 0:
            raise ValueError(f"dt must be > 0 seconds per step, got {dt}")
        encode_image(np.zeros((1, 1, 3), np.uint8), image_format)  # fail now, not mid-episode
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.dt_ns, self.image_format, self.jpeg_quality = int(round(dt * 1e9)), image_format, jpeg_quality
        self._file = open(self.path, "wb")  # noqa: SIM115 (closed in close())
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="mvr-harness")
        self._schemas = {
            name: self._writer.register_schema(name, "jsonschema", json.dumps(schema).encode())
            for name, schema in (("foxglove.CompressedImage", COMPRESSED_IMAGE_SCHEMA),
                                 ("mvr_harness.State", STATE_SCHEMA), ("mvr_harness.SegmentScore", SCORE_SCHEMA),
                                 ("mvr_harness.Scene", SCENE_SCHEMA))
        }
        self._channels: dict[str, int] = {}
        self._seq: dict[str, int] = {}
        meta = {"dt": repr(dt), "image_format": image_format, **{k: str(v) for k, v in (metadata or {}).items()}}
        self._writer.add_metadata("episode", meta)
        self._closed = False

    def _channel(self, topic: str, schema: str) -> int:
        if topic not in self._channels:
            self._channels[topic] = self._writer.register_channel(topic, "json", self._schemas[schema])
            self._seq[topic] = 0
        return self._channels[topic]

    def _write(self, topic: str, schema: str, step: int, msg: dict[str, Any]) -> None:
        t = int(step) * self.dt_ns
        msg = {"timestamp": _stamp(t), **msg}
        self._writer.add_message(self._channel(topic, schema), log_time=t, publish_time=t,
                                 data=json.dumps(msg).encode(), sequence=self._seq[topic])
        self._seq[topic] += 1

    def add_frame(self, view: str, step: int, image: np.ndarray) -> None:
        """One rendered frame of ``view`` at ``step`` (topic ``/camera/<view>``)."""
        data = encode_image(image, self.image_format, self.jpeg_quality)
        self._write(CAMERA_PREFIX + view, "foxglove.CompressedImage", step,
                    {"frame_id": view, "data": base64.b64encode(data).decode("ascii"), "format": self.image_format})

    def add_frames(self, view: str, steps: Sequence[int] | np.ndarray, frames: np.ndarray) -> None:
        """Frames uint8[N, H, W, 3] of ``view`` at ``steps`` [N] (duplicate steps are written once)."""
        seen: set[int] = set()
        for s, img in zip(np.asarray(steps).reshape(-1), np.asarray(frames).reshape(-1, *frames.shape[-3:]),
                          strict=True):
            if int(s) not in seen:
                seen.add(int(s))
                self.add_frame(view, int(s), img)

    def add_states(self, obs: np.ndarray, task_rewards: np.ndarray | None = None,
                   physics: np.ndarray | None = None, steps: Sequence[int] | None = None) -> None:
        """Per-step observations [T, D], task rewards [T] and (optionally) physics states [T, P]."""
        obs = np.asarray(obs, dtype=np.float64)
        steps = range(len(obs)) if steps is None else steps
        for i, step in enumerate(steps):
            msg: dict[str, Any] = {"step": int(step), "obs": obs[i].tolist()}
            if task_rewards is not None:
                msg["task_reward"] = float(task_rewards[i])
            if physics is not None:
                msg["physics"] = np.asarray(physics[i], dtype=np.float64).tolist()
            self._write(STATE_TOPIC, "mvr_harness.State", int(step), msg)

    def add_scene(self, scene: Mapping[str, np.ndarray]) -> None:
        """The episode's scene (`core.rendering.capture_scene` after its reset), at step 0."""
        self._write(SCENE_TOPIC, "mvr_harness.Scene", 0, {"fields": scene_to_json(scene)})

    def add_segment_score(self, start: int, length: int, view: str, score: float, backbone: str = "") -> None:
        """A backbone's score of the segment ``[start, start + length)`` seen from ``view``.

        ``backbone``: pass ``backbone.display_name``, so a test instrument's score reads as what it is.
        """
        self._write(SCORE_TOPIC, "mvr_harness.SegmentScore", int(start),
                    {"start": int(start), "length": int(length), "view": view, "score": float(score),
                     "backbone": backbone})

    def close(self) -> None:
        if not self._closed:
            self._writer.finish()
            self._file.close()
            self._closed = True

    def __enter__(self) -> EpisodeRecorder:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def record_episode(path: str | Path, *, frames: Mapping[str, Any], obs: np.ndarray,
                   task_rewards: np.ndarray | None = None, physics_states: np.ndarray | None = None,
                   scene: Mapping[str, np.ndarray] | None = None, segment_scores: Sequence[SegmentScore] = (),
                   metadata: Mapping[str, Any] | None = None, dt: float = 0.05, image_format: str = "png") -> Path:
    """Write a whole episode at once. ``frames``: view -> `SegmentFrames` (from runtime.segments) or (steps, frames)."""
    with EpisodeRecorder(path, dt=dt, image_format=image_format, metadata=metadata) as rec:
        for view, item in frames.items():
            steps, imgs = (item.indices, item.frames) if hasattr(item, "indices") else item
            rec.add_frames(view, steps, np.asarray(imgs))
        rec.add_states(obs, task_rewards, physics_states)
        if scene is not None:
            rec.add_scene(scene)
        for s in segment_scores:
            rec.add_segment_score(s.start, s.length, s.view, s.score, s.backbone)
    return Path(path)


# ------------------------------------------------------------------------------------------- reader


@dataclass(frozen=True)
class SegmentScore:
    """One segment's score as recorded."""

    start: int
    length: int
    view: str
    score: float
    backbone: str = ""


@dataclass
class Recording:
    """An episode read back: frames per view (sorted by step), states, rewards, scores and metadata."""

    path: Path
    metadata: dict[str, str] = field(default_factory=dict)
    frames: dict[str, np.ndarray] = field(default_factory=dict)
    """view -> uint8[N, H, W, 3] (empty [0] arrays when read with ``decode_images=False``)."""
    frame_steps: dict[str, np.ndarray] = field(default_factory=dict)
    steps: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    obs: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    task_rewards: np.ndarray | None = None
    physics_states: np.ndarray | None = None
    scene: Scene | None = None
    """The episode's scene (None: recorded before scenes were; frames re-rendered from it may be wrong)."""
    segment_scores: list[SegmentScore] = field(default_factory=list)
    topics: list[str] = field(default_factory=list)

    @property
    def views(self) -> list[str]:
        return sorted(self.frame_steps)


def read_recording(path: str | Path, *, decode_images: bool = True) -> Recording:
    """Read an episode file written by `EpisodeRecorder` back into arrays."""
    from mcap.reader import make_reader

    path = Path(path)
    rec = Recording(path)
    images: dict[str, list[tuple[int, np.ndarray | None]]] = {}
    states: list[dict[str, Any]] = []
    with open(path, "rb") as f:
        reader = make_reader(f)
        for m in reader.iter_metadata():
            if m.name == "episode":
                rec.metadata = dict(m.metadata)
        dt_ns = int(round(float(rec.metadata.get("dt", "0.05")) * 1e9))
        topics: set[str] = set()
        for _schema, channel, message in reader.iter_messages(log_time_order=True):
            topics.add(channel.topic)
            msg = json.loads(message.data)
            if channel.topic.startswith(CAMERA_PREFIX):
                step = message.log_time // dt_ns
                img = decode_image(base64.b64decode(msg["data"]), msg["format"]) if decode_images else None
                images.setdefault(channel.topic.removeprefix(CAMERA_PREFIX), []).append((int(step), img))
            elif channel.topic == STATE_TOPIC:
                states.append(msg)
            elif channel.topic == SCENE_TOPIC:
                rec.scene = scene_from_json(msg["fields"])
            elif channel.topic == SCORE_TOPIC:
                rec.segment_scores.append(SegmentScore(msg["start"], msg["length"], msg["view"], msg["score"],
                                                       msg.get("backbone", "")))
    rec.topics = sorted(topics)
    for view, items in images.items():
        items.sort(key=lambda x: x[0])
        rec.frame_steps[view] = np.array([s for s, _ in items], dtype=np.int64)
        rec.frames[view] = np.stack([i for _, i in items if i is not None]) if decode_images else np.zeros(0, np.uint8)
    if states:
        states.sort(key=lambda m: m["step"])
        rec.steps = np.array([m["step"] for m in states], dtype=np.int64)
        rec.obs = np.array([m["obs"] for m in states], dtype=np.float64)
        if all("task_reward" in m for m in states):
            rec.task_rewards = np.array([m["task_reward"] for m in states], dtype=np.float64)
        if all("physics" in m for m in states):
            rec.physics_states = np.array([m["physics"] for m in states], dtype=np.float64)
    return rec


def list_recordings(run_dir: str | Path) -> list[Path]:
    """Every ``.mcap`` file under a run directory (or a folder of runs), sorted by path."""
    root = Path(run_dir)
    return sorted(p for p in root.rglob("*.mcap") if p.is_file()) if root.is_dir() else []


def suite_options(config: type | None, metadata: dict[str, str]) -> Any:
    """The suite section a recording was made with: its ``suite`` entry, or (recordings before suites had sections)
    the suite's fields found in its ``env`` entry; None where the suite has no section."""
    if config is None:
        return None
    stored = json.loads(metadata.get("suite") or metadata.get("env") or "{}")
    names = {f.name for f in fields(config)}
    return config(**{k: v for k, v in stored.items() if k in names})


def rerender(rec: Recording, views: Sequence[str] | None = None, model: Any = None) -> dict[str, np.ndarray]:
    """Draw a recording's frames again from its physics states and scene alone: view -> uint8[N, H, W, 3] at
    ``rec.frame_steps[view]`` (every recorded view by default), with the task, env and render settings its
    metadata names. Equal to the recorded frames (lossless formats) and to what the live env showed.
    ``model``: the task's MjModel when the caller has one (any scene: it is copied); else one is built."""
    import tasks as task_registry
    from core.rendering import SceneRenderer
    from runtime.config import RenderConfig

    if rec.physics_states is None:
        raise ValueError(f"{rec.path} holds no physics states: it cannot be re-rendered")
    if rec.scene is None:
        raise ValueError(f"{rec.path} holds no scene (it was recorded before episodes carried theirs): its states "
                         "would be drawn with other objects' placements")
    suite, _, name = rec.metadata.get("task", "").partition("/")
    render = RenderConfig(**json.loads(rec.metadata["render"])) if "render" in rec.metadata else RenderConfig()
    task = task_registry.get_task(suite, name)
    task = task.configured(suite_options(task_registry.get_suite(suite).config, rec.metadata))
    env = task.make_env(0) if model is None else None
    try:
        model = task.handles(env)[0] if env is not None else model
        out: dict[str, np.ndarray] = {}
        with SceneRenderer(model, task.camera_rig, render.width, render.height, render.visual) as renderer:
            renderer.set_scene(rec.scene)
            for view in list(views) if views is not None else rec.views:
                steps = rec.frame_steps.get(view, np.zeros(0, np.int64))
                out[view] = renderer.render_states(rec.physics_states[steps], view, rec.scene)
        return out
    finally:
        if env is not None:
            env.close()

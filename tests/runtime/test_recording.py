"""MCAP recordings: every frame, state, reward and score written comes back; Foxglove schemas; listing."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest

from runtime.images import decode_png, encode_png
from runtime.recording import (
    COMPRESSED_IMAGE_SCHEMA,
    EpisodeRecorder,
    SegmentScore,
    list_recordings,
    read_recording,
    record_episode,
    recording_path,
)
from runtime.segments import SegmentFrames


def _episode(seed: int = 0, steps: int = 130):  # noqa: ANN202
    rng = np.random.default_rng(seed)
    obs = rng.normal(size=(steps, 5))
    rewards = rng.uniform(0, 10, size=steps)
    physics = rng.normal(size=(steps, 7))
    idx = np.array([[4, 12, 20, 28, 36, 44, 52, 60], [68, 76, 84, 92, 100, 108, 116, 124]])
    views = {v: SegmentFrames(v, np.array([0, 64]), idx, rng.integers(0, 256, (2, 8, 20, 24, 3), dtype=np.uint8))
             for v in ("az000", "az090")}
    return obs, rewards, physics, views


def test_png_codec_is_lossless() -> None:
    img = np.random.default_rng(3).integers(0, 256, (17, 23, 3), dtype=np.uint8)
    data = encode_png(img)
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    np.testing.assert_array_equal(decode_png(data), img)
    pil = pytest.importorskip("PIL.Image")
    np.testing.assert_array_equal(np.asarray(pil.open(io.BytesIO(data))), img)  # a standard PNG
    buf = io.BytesIO()
    pil.fromarray(img).save(buf, format="PNG", optimize=True)  # other row filters decode too
    np.testing.assert_array_equal(decode_png(buf.getvalue()), img)


def test_recording_round_trip_holds_every_frame_state_and_score(tmp_path) -> None:
    obs, rewards, physics, views = _episode()
    scores = [SegmentScore(0, 64, "az000", 0.21, "viclip-l"), SegmentScore(64, 64, "az090", 0.27, "viclip-l")]
    path = record_episode(recording_path(tmp_path / "run", 7), frames=views, obs=obs, task_rewards=rewards,
                          physics_states=physics, segment_scores=scores, dt=0.0125,
                          metadata={"prompt": "close the window", "backbone": "viclip-l"})
    assert path == tmp_path / "run" / "recordings" / "episode_000007.mcap"
    rec = read_recording(path)
    assert rec.views == ["az000", "az090"]
    for v, sf in views.items():
        assert rec.frame_steps[v].tolist() == sf.indices.reshape(-1).tolist()
        np.testing.assert_array_equal(rec.frames[v], sf.frames.reshape(-1, 20, 24, 3))  # lossless PNG
    assert rec.steps.tolist() == list(range(130))
    np.testing.assert_array_equal(rec.obs, obs)  # JSON floats round-trip float64 exactly
    np.testing.assert_array_equal(rec.task_rewards, rewards)
    np.testing.assert_array_equal(rec.physics_states, physics)
    assert rec.segment_scores == scores
    assert rec.metadata["prompt"] == "close the window" and rec.metadata["dt"] == "0.0125"
    assert rec.topics == ["/camera/az000", "/camera/az090", "/segment_score", "/state"]


def test_channels_use_foxglove_schemas_and_step_timestamps(tmp_path) -> None:
    from mcap.reader import make_reader

    obs, rewards, _, views = _episode(steps=64)
    path = tmp_path / "e.mcap"
    with EpisodeRecorder(path, dt=0.5) as rec:
        rec.add_frames("az000", views["az000"].indices[0], views["az000"].frames[0])
        rec.add_states(obs, rewards)
    with open(path, "rb") as f:
        msgs = list(make_reader(f).iter_messages())
    cams = [(s, c, m) for s, c, m in msgs if c.topic == "/camera/az000"]
    schema, channel, message = cams[1]
    assert schema.name == "foxglove.CompressedImage" and schema.encoding == "jsonschema"
    assert json.loads(schema.data) == COMPRESSED_IMAGE_SCHEMA and channel.message_encoding == "json"
    body = json.loads(message.data)
    assert set(body) == {"timestamp", "frame_id", "data", "format"} and body["format"] == "png"
    assert body["timestamp"] == {"sec": 6, "nsec": 0} and message.log_time == 6_000_000_000  # step 12 x 0.5 s
    assert {s.name for s, c, _ in msgs if c.topic == "/state"} == {"mvr_harness.State"}


def test_duplicate_frames_written_once_and_jpeg_option(tmp_path) -> None:
    frames = np.random.default_rng(1).integers(0, 256, (3, 8, 8, 3), dtype=np.uint8)
    with EpisodeRecorder(tmp_path / "d.mcap") as rec:
        rec.add_frames("v", [16, 16, 24], frames)  # overlapping segments share step 16
    rec2 = read_recording(tmp_path / "d.mcap")
    assert rec2.frame_steps["v"].tolist() == [16, 24]
    np.testing.assert_array_equal(rec2.frames["v"][0], frames[0])
    pytest.importorskip("PIL")
    smooth = np.tile(np.linspace(0, 255, 32, dtype=np.uint8)[None, :, None], (32, 1, 3))
    with EpisodeRecorder(tmp_path / "j.mcap", image_format="jpeg") as rec:
        rec.add_frame("v", 0, smooth)
    back = read_recording(tmp_path / "j.mcap").frames["v"][0]
    assert back.shape == (32, 32, 3) and np.abs(back.astype(int) - smooth).max() <= 8  # lossy but close


def test_list_recordings(tmp_path) -> None:
    assert list_recordings(tmp_path / "missing") == []
    obs, rewards, _, views = _episode(steps=64)
    for ep in (3, 1):
        record_episode(recording_path(tmp_path, ep), frames={"az000": views["az000"]}, obs=obs)
    (tmp_path / "notes.txt").write_text("x")
    assert [p.name for p in list_recordings(tmp_path)] == ["episode_000001.mcap", "episode_000003.mcap"]
    assert read_recording(list_recordings(tmp_path)[0], decode_images=False).frame_steps["az000"].size == 16

"""How long ``harness probe`` takes: a CW10 probe of MVR with the synthetic backbone, cold and cached, and what
rendering the probe's frames costs here; a GPU estimate for ViCLIP-L from the measured clips/s.

    .venv/bin/python benchmarks/probe_speed.py                  # cold (empty cache) and warm, every CW10 task
    .venv/bin/python benchmarks/probe_speed.py --render-task window-close

Cold: the probe sets are played (two processes) and cached; warm: read from the cache. The render row times
MVR's frame path on one task's probe set (the 8 frames of each 64-step segment from the four azimuth views,
replayed in each episode's scene), with a stand-in encoder that returns zeros, so only rendering is timed.
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from harness.probe.run import compiled_model, probe  # noqa: E402
from harness.probe.scoring import episode_record  # noqa: E402
from runtime.config import resolve_config  # noqa: E402
from runtime.segments import segment_starts  # noqa: E402
from runtime.video import VideoScorer  # noqa: E402

VICLIP_L_CPU_CLIPS_S = 0.051
"""Measured here (RESULTS, "ViCLIP encoding"): ViCLIP-L, batch 1, fp32 on these two cores."""
VICLIP_L_TFLOP_PER_CLIP = 1.6
"""One 8-frame 224x224 clip through ViCLIP-L (RESULTS, same section)."""
GPU_TFLOPS = (150.0, 400.0)
"""Assumed sustained fp16 throughput of one H100 on a ViT-L forward at batch 32 (15-40 % of its 989 dense peak)."""


class ZeroEncoder:
    """Stands in for a video backbone: takes the rendered clips, returns zero embeddings (only rendering is timed)."""

    scores_states = False
    display_name = "zero encoder (timing stand-in)"
    frames_per_clip = 8

    def encode_video(self, frames: np.ndarray) -> np.ndarray:
        return np.zeros((len(frames), 4), np.float32)

    def similarity(self, emb: np.ndarray, text: object) -> np.ndarray:
        return np.zeros(len(emb), np.float32)


def clips_of(result: object) -> int:
    """The clips MVR's reward path encodes on every probe set (episodes x views x 64-step segments)."""
    n = 0
    for t in result.tasks:  # type: ignore[attr-defined]
        views = len({s.view for s in t.signals if s.view != "all views"})
        n += views * sum(len(segment_starts(e.length, 64, 64)) for e in t.probe.episodes)
    return n


def render_rate(task_name: str, cache: Path) -> tuple[int, float]:
    """(frames, seconds) of rendering MVR's frames of one task's (cached) probe set."""
    import tasks
    from harness.probe.sets import probe_set

    cfg = resolve_config({"method": "mvr", "task": task_name, "vlm.backbone": "synthetic"})
    task = tasks.get_task("cw10", task_name)
    s = probe_set(task, root=cache, log=lambda _: None)
    scorer = VideoScorer(cfg, task, "synthetic", compiled_model(task), length=64, stride=64)
    scorer.backbone, scorer.text = ZeroEncoder(), None  # type: ignore[assignment]
    t0 = time.perf_counter()
    for i, ep in enumerate(s.episodes):
        scorer.score_episode(episode_record(ep, i), list(task.camera_rig.mvr_views()))
    dt = time.perf_counter() - t0
    scorer.close()
    return scorer.frames_rendered, dt


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--render-task", default="window-close")
    a = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp)
        t0 = time.perf_counter()
        cold = probe(suite="cw10", method="mvr", backbone="synthetic", cache=cache, workers=a.workers,
                     log=lambda _: None, fit=False)
        t_cold = time.perf_counter() - t0
        t0 = time.perf_counter()
        warm = probe(suite="cw10", method="mvr", backbone="synthetic", cache=cache, workers=a.workers,
                     log=lambda _: None, fit=False)
        t_warm = time.perf_counter() - t0
        assert [r.auroc for r in cold.rows] == [r.auroc for r in warm.rows]
        frames, t_render = render_rate(a.render_task, cache)
    episodes = sum(len(t.probe.episodes) for t in warm.tasks)
    steps = sum(e.length for t in warm.tasks for e in t.probe.episodes)
    clips = clips_of(warm)
    lo, hi = (clips * VICLIP_L_TFLOP_PER_CLIP / g for g in reversed(GPU_TFLOPS))
    print(f"machine: {platform.processor() or platform.machine()}, {platform.python_version()}")
    print(f"CW10 probe sets: {episodes} episodes, {steps:,} steps; MVR films {clips:,} clips ({clips * 8:,} frames)")
    print(f"cold (play + cache + score): {t_cold:.1f} s; warm (cached): {t_warm:.1f} s "
          f"(of which scoring {warm.seconds['scoring']:.2f} s)")
    print(f"rendering {a.render_task}'s probe frames here: {frames} frames in {t_render:.1f} s = "
          f"{frames / t_render:.1f} frames/s -> CW10: {clips * 8 / (frames / t_render) / 60:.1f} min")
    print(f"ViCLIP-L on CPU here: {clips / VICLIP_L_CPU_CLIPS_S / 3600:.1f} h for CW10's {clips:,} clips; "
          f"one H100 (assumed {GPU_TFLOPS[0]:.0f}-{GPU_TFLOPS[1]:.0f} TFLOP/s sustained fp16): {lo:.0f}-{hi:.0f} s")
    print(warm.summary)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

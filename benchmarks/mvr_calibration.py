"""MVR's calibration at a real VLM's score range (issue 31): f fitted on window-close probe segments, checked on
held-out episodes; and the CPU cost of a relevance refit at D = 2,000 segments.

    .venv/bin/python benchmarks/mvr_calibration.py                 # every arm below, ~30 min on 2 CPU cores
    .venv/bin/python benchmarks/mvr_calibration.py --arms code-0.04,paper-0.04
    .venv/bin/python benchmarks/mvr_calibration.py --cost          # seconds per refit at D = 2,000

Arms: the instrument's units (``0.04``: scores 0.20 + 0.04 * progress, a real video-text cosine's range;
``0.01``: 0.20..0.21; ``unit``: the earlier 0..1 instrument) x MVR's calibration (``code``: the shipped defaults,
tau 0.1, score scale 100, clip 5, 10^4 minimum updates; ``paper``: the ``paper-literal`` variant). Noise is 5 % of
the span in every arm. f is fitted through ``harness probe`` (the probe set's 16 episodes, 4 views each, fed to the
method as training feeds it); the held-out check plays the same recipe on other seeds (3000+) and computes
eq. (9) here, independently of the method's table: r = mean_j max(log sigma((f(s) - f(s'_j)) / tau), -clip / w).
Writes ``reports/examples/probe/calibration.{md,csv,json}``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from core.stats import spearman  # noqa: E402
from harness.probe.run import probe  # noqa: E402
from harness.probe.sets import ProbeRecipe, probe_set  # noqa: E402
from reports.tabular import SimpleTable  # noqa: E402
from runtime.runs.io import atomic_write_text  # noqa: E402

TASK = "window-close"
UNITS = {"0.04": (0.20, 0.04, 90.0), "0.01": (0.20, 0.01, 90.0), "unit": (0.0, 1.0, 0.0)}
"""(offset, span, clip angle) of the instrument."""
ARMS = ("code-0.04", "code-0.01", "code-unit", "paper-0.04", "paper-0.01", "paper-unit")
HELD_OUT = ProbeRecipe(seed=3000)
OUT = ROOT / "reports" / "examples" / "probe"


def log_sigmoid(x: np.ndarray) -> np.ndarray:
    return -np.logaddexp(0.0, -x)


def eq9(f_states: np.ndarray, f_ref: np.ndarray, tau: float, floor: float) -> np.ndarray:
    """Eq. (9) with the code's temperature and clip, written out (not the method's tabulated G)."""
    return np.maximum(log_sigmoid((f_states[:, None] - f_ref[None, :]) / tau), floor).mean(1)


def run_arm(arm: str, log: bool) -> dict:
    calibration, units = arm.split("-", 1)
    offset, span, angle = UNITS[units]
    sets: dict = {"synthetic.offset": offset, "synthetic.span": span, "synthetic.clip_angle": angle,
                  "synthetic.noise": 0.05 * span}
    if calibration == "paper":
        sets["variant"] = "paper-literal"
    t0 = time.perf_counter()
    result = probe(suite="cw10", tasks=[TASK], method="mvr", backbone="synthetic", sets=sets,
                   log=print if log else (lambda _: None))
    tp = result.tasks[0]
    m, amp = tp.method, tp.amplitude
    assert amp is not None
    cfg = m.config
    held = probe_set(m.task, HELD_OUT, log=lambda _: None)
    f_ref = m.f(m.reference.flat_states()).astype(np.float64)
    floor = -cfg.reward_clip / cfg.weight if cfg.reward_clip > 0 and cfg.weight > 0 else -math.inf
    per_ep = [cfg.weight * eq9(m.f(e.observations).astype(np.float64), f_ref, cfg.temperature, floor)
              for e in held.episodes]
    f_means = [float(m.f(e.observations).mean()) for e in held.episodes]
    progress = [e.mean_progress for e in held.episodes]
    succ = [r for r, e in zip(per_ep, held.episodes, strict=True) if e.success]
    rand = [r for r, e in zip(per_ep, held.episodes, strict=True) if e.kind == "random"]
    f_all = np.concatenate([m.f(e.observations) for e in held.episodes])
    row = {"arm": arm, "calibration": calibration, "units": units, "offset": offset, "span": span,
           "temperature": cfg.temperature, "score_scale": cfg.score_scale, "reward_clip": cfg.reward_clip,
           "min_updates": cfg.min_updates, "weight": cfg.weight, "fit_updates": m.fit_updates,
           "probe_spread": amp.spread, "probe_random": amp.low, "probe_success": amp.high,
           "probe_spearman": amp.spearman_progress,
           "held_spearman_f": spearman(f_means, progress),
           "held_random": float(np.concatenate(rand).mean()), "held_success": float(np.concatenate(succ).mean()),
           "held_f_std": float(f_all.std()), "held_episodes": len(held.episodes), "held_successes": len(succ),
           "seconds": time.perf_counter() - t0}
    row["held_spread"] = row["held_success"] - row["held_random"]
    print(f"{arm}: probe spread {row['probe_spread']:+.4f}; held-out Spearman(f, progress) "
          f"{row['held_spearman_f']:.3f}, w*r_VLM {row['held_random']:+.4f} (random) -> "
          f"{row['held_success']:+.4f} (success), spread {row['held_spread']:+.4f}, sd(f) {row['held_f_std']:.3f}; "
          f"{m.fit_updates} updates, {row['seconds']:.0f} s", flush=True)
    return row


def write(rows: list[dict]) -> None:
    def f(x: float, d: int = 4) -> str:
        return "–" if not math.isfinite(x) else f"{x:.{d}f}"

    body = [[r["calibration"], r["units"], f"{r['offset']:g} + {r['span']:g} p", f"{r['temperature']:g}",
             f"{r['score_scale']:g}", f"{r['reward_clip']:g}", str(r["min_updates"]), str(r["fit_updates"]),
             f(r["probe_random"]), f(r["probe_success"]), f(r["probe_spread"]), f(r["held_spearman_f"], 3),
             f(r["held_random"]), f(r["held_success"]), f(r["held_spread"]), f(r["held_f_std"], 3)] for r in rows]
    table = SimpleTable(
        "calibration",
        ["calibration", "units", "score", "tau", "score scale", "clip", "min updates", "updates", "probe random",
         "probe success", "probe spread", "held-out Spearman(f)", "held-out random", "held-out success",
         "held-out spread", "held-out sd(f)"], body,
        [f"MVR on cw10/{TASK}, synthetic oracle instrument (noise 5 % of the span), f fitted on the probe set "
         "(16 episodes x 4 views, `harness probe`), weight w = 0.1. probe *: w * r_VLM per step on the probe set's "
         "random and successful episodes (the amplitude line of `harness probe`); held-out *: the same on the "
         "recipe's episodes from seeds 3000+, eq. (9) computed independently of the method; Spearman(f): episode "
         "mean f against mean oracle progress. Regenerate: .venv/bin/python benchmarks/mvr_calibration.py"])
    OUT.mkdir(parents=True, exist_ok=True)
    atomic_write_text(OUT / "calibration.md", table.to_markdown())
    atomic_write_text(OUT / "calibration.csv", table.to_csv())
    atomic_write_text(OUT / "calibration.json", json.dumps(rows, indent=1) + "\n")


def refit_cost() -> None:
    """Seconds of a first fit (10^4 minimum updates) and of a later refit at D = 2,000 segments of 64 x 39."""
    import torch

    from methods.mvr.data import SegmentDataset
    from methods.mvr.relevance import RelevanceModel
    from methods.mvr.trainer import FitSettings, fit
    from runtime.config import resolve_config

    cfg = resolve_config({"method": "mvr", "steps": 1000})
    rng = np.random.default_rng(0)
    n = 2000
    states = rng.normal(size=(n, 64, 39)).astype(np.float32)
    psi = (0.20 + 0.04 * rng.random(n)).astype(np.float32)
    data = SegmentDataset(cfg.mvr.dataset_size)
    data.add(states, np.zeros(n, int), rng.normal(size=(n, 768)).astype(np.float32), psi, np.arange(n))
    model = RelevanceModel(39, cfg.mvr.hidden, cfg.mvr.embed_dim)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.mvr.lr, weight_decay=cfg.mvr.weight_decay)
    s = FitSettings.from_config(cfg.mvr, device="cpu")
    for label, done in (("first fit (10^4 minimum updates)", 0), ("later refit (early stopping from the start)",
                                                                  s.min_updates)):
        t0 = time.perf_counter()
        out = fit(model, opt, data, s, rng, done)
        dt = time.perf_counter() - t0
        steps = out["gradient_steps"]
        print(f"{label}: {dt:.1f} s, {steps} updates ({1000 * dt / steps:.1f} ms each), "
              f"{out['epochs']} epochs", flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--arms", default=",".join(ARMS), help=f"comma-separated arms (default: {','.join(ARMS)})")
    ap.add_argument("--cost", action="store_true", help="time a refit at D = 2,000 instead")
    ap.add_argument("--verbose", action="store_true")
    args = ap.parse_args()
    if args.cost:
        refit_cost()
        return 0
    rows = [run_arm(a, args.verbose) for a in args.arms.split(",")]
    previous = json.loads((OUT / "calibration.json").read_text()) if (OUT / "calibration.json").is_file() else []
    merged = {r["arm"]: r for r in previous} | {r["arm"]: r for r in rows}
    write([merged[a] for a in ARMS if a in merged])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

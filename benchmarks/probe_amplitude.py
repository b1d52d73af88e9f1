"""What each VLM method hands the agent at a real VLM's score range: `harness probe`'s amplitude per method.

    .venv/bin/python benchmarks/probe_amplitude.py          # ~3 min; MVR's rows come from mvr_calibration.py

On cw10/window-close with the synthetic oracle instrument in its default cosine units (0.20 + 0.04 * progress,
noise 0.002) and in its earlier 0..1 units, each method is probed with its reward fitted on the probe set as training
would fit it (`harness.probe.amplitude`): VLM-RM at its default weight (1, MVR's code) and at MVR's 0.1 (the
harness's earlier default), RoboCLIP (adapted: one bonus per episode), FuRL (learned with the agent: not measured).
MVR's rows (code and paper-literal calibration) are read from ``reports/examples/probe/calibration.json``
(``benchmarks/mvr_calibration.py``). Writes ``reports/examples/probe/amplitude.{md,csv}``.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from harness.probe.run import probe  # noqa: E402
from reports.tabular import SimpleTable  # noqa: E402
from runtime.runs.io import atomic_write_text  # noqa: E402

TASK = "window-close"
OUT = ROOT / "reports" / "examples" / "probe"
UNITS = {"cosine": {"synthetic.noise": 0.002},
         "unit": {"synthetic.offset": 0.0, "synthetic.span": 1.0, "synthetic.clip_angle": 0.0,
                  "synthetic.noise": 0.05}}
ARMS = (("vlm-rm", "default (w = 1, standardised fit)", {}),
        ("vlm-rm", "w = 1, raw MSE fit", {"vlm_rm.standardize_targets": False}),
        ("vlm-rm", "earlier default (w = 0.1, raw MSE fit)",
         {"vlm_rm.weight": 0.1, "vlm_rm.standardize_targets": False}),
        ("roboclip", "adapted (weight 1)", {}), ("furl", "default", {}))
USES = {"mvr": "code: w = 0.1, tau 0.1, scale 100, clip 5 (mvr-rl/mvr)",
        "vlm-rm": "MVR's code adds the fitted CLIP score unscaled (w = 1); VLM-RM itself: the CLIP reward alone",
        "roboclip": "RoboCLIP: the raw S3D similarity alone, at the episode's end (PPO); the MVR paper gives no weight",
        "furl": "FuRL: (success - 1) + 0.05 * cos of learned projection heads (fuyw/FuRL)"}


def main() -> int:
    rows: list[list[str]] = []

    def f(x: float, d: int = 4) -> str:
        return "–" if not math.isfinite(x) else f"{x:+.{d}f}"

    cal = OUT / "calibration.json"
    for r in json.loads(cal.read_text()) if cal.is_file() else []:
        if r["units"] in ("0.04", "unit"):
            units = "cosine" if r["units"] == "0.04" else "unit"
            rows.append(["mvr", f"{r['calibration']} calibration", units, "per step", f(r["probe_random"]),
                         f(r["probe_success"]), f(r["probe_spread"]), USES["mvr"] if r["calibration"] == "code"
                         else "the paper's text (variant paper-literal)"])
    for method, label, sets in ARMS:
        for units, extra in UNITS.items():
            result = probe(suite="cw10", tasks=[TASK], method=method, backbone="synthetic", sets={**extra, **sets},
                           log=lambda _: None)
            a = result.tasks[0].amplitude
            assert a is not None
            print(f"{method} {label} [{units}]: {a.line()}", flush=True)
            rows.append([method, label, units, a.form, f(a.low), f(a.high), f(a.spread), USES[method]])
    table = SimpleTable(
        "amplitude", ["method", "setting", "instrument units", "form", "random", "success", "spread",
                      "its own paper or code"], rows,
        [f"cw10/{TASK}, synthetic oracle instrument: cosine units (0.20 + 0.04 * progress, noise 0.002: a real "
         "video-text model's range) and the earlier 0..1 units (noise 0.05). The term the agent receives, in reward "
         "units, averaged over the random-action and the successful probe episodes' steps (per episode: the final "
         "transition's bonus, against MetaWorld returns of hundreds to thousands per 500-step episode), each method's "
         "reward fitted on the probe set as training would fit it. MVR at w = 0.1. Regenerate: "
         ".venv/bin/python benchmarks/mvr_calibration.py && .venv/bin/python benchmarks/probe_amplitude.py"])
    OUT.mkdir(parents=True, exist_ok=True)
    for name, text in (("amplitude.md", table.to_markdown()), ("amplitude.csv", table.to_csv())):
        atomic_write_text(OUT / name, text)
    print(table.to_markdown())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

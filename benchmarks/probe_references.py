"""The probe's reference rows: what a perfect, a useless and a view-biased scorer score on every probe set.

A user's real-VLM numbers (``harness probe --method mvr --backbone viclip-l``) stand beside these:

- **oracle**: the synthetic instrument scoring the task's ground-truth progress (no noise): the ceiling;
- **null**: the synthetic instrument drawing U(0, 1) per segment (no task knowledge), 20 seeds, mean ± sd: the
  floor (AUROC ≈ 0.5, Spearman ≈ 0);
- **biased**: the oracle plus a per-view bias (az000 +0.012, az090 -0.008) and noise 0.002, in the instrument's
  cosine units (0.20 + 0.04 * progress: the earlier 0.3, -0.2 and 0.05 on its 0..1 scale): ranking within a view
  survives, the spread of the views' means (0.020) is the bias MVR's relevance model exists to remove.

All through MVR's reward path (64-step segments from the four azimuth views). Writes
``reports/examples/probe/`` (``references.{md,tex,csv}``, ``probe_sets.{md,csv}``) and prints the tables:

    .venv/bin/python benchmarks/probe_references.py                  # CW10 and humanoid
    .venv/bin/python benchmarks/probe_references.py --suites cw10 --null-seeds 5
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from harness.probe.report import ground_truth_table  # noqa: E402
from harness.probe.run import probe  # noqa: E402
from harness.probe.scoring import ALL_VIEWS  # noqa: E402
from reports.tabular import SimpleTable  # noqa: E402
from runtime.runs.io import atomic_write_text  # noqa: E402

SCORERS = {"oracle": {}, "biased": {"synthetic.bias": "az000=0.012,az090=-0.008", "synthetic.noise": 0.002}}
NULL = {"synthetic.progress": "null"}
METRICS = ("spearman_progress", "spearman_return", "auroc", "pairs", "step_corr", "view_spread")
TITLES = ("Spearman (progress)", "Spearman (return)", "AUROC (success)", "pairs like progress", "per-step r",
          "view spread")


def headline(result: object) -> dict[str, dict[str, float]]:
    """Task -> the ψ row over all views, as metric -> value."""
    out = {}
    for r in result.rows:  # type: ignore[attr-defined]
        if r.signal == "ψ" and r.view == ALL_VIEWS:
            out[r.task] = {m: getattr(r, m) for m in METRICS}
    return out


def cell(values: list[float]) -> str:
    v = [x for x in values if math.isfinite(x)]
    if not v:
        return "–"
    if len(values) == 1:
        return f"{v[0]:.3f}"
    return f"{np.mean(v):.3f} ± {np.std(v, ddof=1):.3f}"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--suites", default="cw10,humanoid")
    p.add_argument("--null-seeds", type=int, default=20)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", default=str(ROOT / "reports" / "examples" / "probe"))
    a = p.parse_args()
    rows: list[list[str]] = []
    sets = []
    seconds: dict[str, float] = {}
    for suite in a.suites.split(","):
        t0 = time.perf_counter()
        runs = {name: [probe(suite=suite, backbone="synthetic", sets=s, workers=a.workers, log=_quiet, fit=False)]
                for name, s in SCORERS.items()}
        sets += [t.probe for t in runs["oracle"][0].tasks]
        runs["null"] = [probe(suite=suite, backbone="synthetic", sets={**NULL, "seed": k}, workers=a.workers,
                              fit=False, log=_quiet) for k in range(a.null_seeds)]
        seconds[suite] = time.perf_counter() - t0
        for name in ("oracle", "null", "biased"):
            per = [headline(r) for r in runs[name]]
            for task in per[0]:
                rows.append([task, name, *(cell([h[task][m] for h in per]) for m in METRICS)])
        print(f"{suite}: {seconds[suite]:.0f} s", flush=True)
    notes = ["ψ of MVR's reward path (64-step segments, the four azimuth views), averaged over the views; null: "
             f"mean ± sd over {a.null_seeds} seeds of the null scorer; –: undefined (humanoid: no successes).",
             "Regenerate: .venv/bin/python benchmarks/probe_references.py"]
    table = SimpleTable("references", ["task", "scorer", *TITLES], rows, notes,
                        "Reference rows of harness probe: the synthetic oracle, the null scorer, a view-biased oracle")
    out = Path(a.out)
    for ext, text in ((".md", table.to_markdown()), (".tex", table.to_latex()), (".csv", table.to_csv())):
        atomic_write_text(out / f"references{ext}", text)
    gt = ground_truth_table(sets)
    atomic_write_text(out / "probe_sets.md", gt.to_markdown())
    atomic_write_text(out / "probe_sets.csv", gt.to_csv())
    print(table.to_markdown())
    print(gt.to_markdown())
    return 0


def _quiet(_: str) -> None:
    pass


if __name__ == "__main__":
    raise SystemExit(main())

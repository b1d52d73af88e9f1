"""Does L_reg still reduce what a view bias costs MVR's relevance model at the code's calibration? (issue 31)

    .venv/bin/python benchmarks/l_reg_view_bias.py          # about 2 min on two cores

The study of ``tests/methods/test_mvr_learning.py``, over 6 seeds and five settings: 200 segments of 8 states
(8-d) around random centres, scored by the synthetic instrument with progress tanh(s . u), a per-view bias as large
as the signal's range (0, +0.6, +1.2, -0.6 in the 0..1 units; times 0.04 in cosine units) and content + view-identity
embeddings; f (64 wide) fitted with and without L_reg (40 epochs at most, no minimum updates); held-out Spearman of
f with the true progress on 300 new segments. The number per setting is mean (sd) over seeds of Spearman with L_reg
minus without, under the bias. Results: ``benchmarks/RESULTS.md``, "L_reg and the view bias at the code's
calibration".
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from core.stats import spearman  # noqa: E402
from methods.mvr.data import SegmentDataset  # noqa: E402
from methods.mvr.relevance import RelevanceModel  # noqa: E402
from methods.mvr.trainer import FitSettings, fit  # noqa: E402
from vlm.backbones.synthetic import SyntheticBackbone  # noqa: E402

VIEWS = ("az000", "az090", "az180", "az270")
BIAS = {"az000": 0.0, "az090": 0.6, "az180": 1.2, "az270": -0.6}
DIM, T = 8, 8
LITERAL = {"score_scale": 1.0, "temperature": 1.0}
SETTINGS = (("0..1 units, paper-literal", "unit", LITERAL), ("0..1 units, code calibration", "unit", {}),
            ("cosine units, code calibration (default)", "cosine", {}),
            ("cosine units, score scale 100, tau 1", "cosine", {"temperature": 1.0}),
            ("cosine units, paper-literal", "cosine", LITERAL))


def segments(n: int, rng: np.random.Generator) -> np.ndarray:
    centres = rng.normal(size=(n, 1, DIM))
    return (centres + 0.05 * rng.normal(size=(n, T, DIM))).astype(np.float32)


def learn(use_reg: bool, seed: int, units: str, calibration: dict) -> float:
    rng = np.random.default_rng(seed)
    u = rng.normal(size=DIM)
    u /= np.linalg.norm(u)

    def progress(states: np.ndarray) -> np.ndarray:
        return np.tanh(states @ u)

    if units == "unit":
        vlm = SyntheticBackbone(progress, view_bias=BIAS, noise=0.02, seed=seed, view_embedding=0.5, views=VIEWS,
                                scale=1.0, offset=0.0, clip_angle=0.0, embed_dim=2)
    else:
        vlm = SyntheticBackbone(progress, view_bias={k: 0.04 * v for k, v in BIAS.items()}, noise=0.02 * 0.04,
                                seed=seed, view_embedding=0.5, views=VIEWS)
    train = segments(200, rng)
    views = [VIEWS[i] for i in rng.integers(0, 4, 200)]
    emb, score = vlm.encode_states(train, views)
    data = SegmentDataset(200)
    data.add(train, np.array([VIEWS.index(v) for v in views]), emb, score, np.arange(200))
    torch.manual_seed(seed)
    model = RelevanceModel(DIM, hidden=64, embed_dim=32)
    opt = torch.optim.AdamW(model.parameters(), lr=1e-3, weight_decay=1e-3)
    fit(model, opt, data, FitSettings(batch_pairs=64, pairs_per_epoch=640, max_epochs=40, patience=5,
                                      val_fraction=0.1, use_reg=use_reg, min_updates=0, **calibration), rng)
    test = segments(300, rng)
    with torch.no_grad():
        f = model(torch.from_numpy(test)).mean(1).numpy()
    return spearman(f, progress(test).mean(1))


def main() -> int:
    torch.set_num_threads(1)
    print("| setting | Spearman with L_reg | without | with - without (mean, sd) | L_reg better |")
    print("|---|---|---|---|---|")
    for name, units, calibration in SETTINGS:
        reg = np.array([learn(True, s, units, calibration) for s in range(1, 7)])
        noreg = np.array([learn(False, s, units, calibration) for s in range(1, 7)])
        d = reg - noreg
        print(f"| {name} | {reg.mean():.3f} | {noreg.mean():.3f} | {d.mean():+.3f} ({d.std(ddof=1):.3f}) | "
              f"{int((d > 0).sum())}/6 |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

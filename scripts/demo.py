"""`make demo`: a short real MVR run on CW10 window-close, with ViCLIP-L when its weights are present.

Without the weights (no model hub here) it uses the synthetic backbone, a test instrument that scores
segments from states instead of frames, and says so, with the command that fetches ViCLIP-L.
"""

from __future__ import annotations

import sys

from harness.cli import main as harness_main
from vlm.backbones.weights import MissingWeightsError, resolve_backbone_weights

OUT = "runs/demo"
RUN = f"{OUT}/cw10/window-close/mvr/seed0"


def main() -> int:
    try:
        path = resolve_backbone_weights("viclip-l")
        backbone = "viclip-l"
        print(f"[demo] ViCLIP-L weights found at {path}: MVR with the real VLM")
    except MissingWeightsError as err:
        backbone = "synthetic"
        print("[demo] NOTICE: ViCLIP-L weights are not on this machine, so this demo runs MVR with the "
              "'synthetic' backbone: a test instrument (scores computed from states, not a VLM).")
        print(f"[demo] {err}".replace("\n", "\n[demo] "))
    args = ["run", "--method", "mvr", "--backbone", backbone, "--suite", "cw10", "--task", "window-close",
            "--seed", "0", "--budget", "smoke", "--out", OUT, "--force",
            # 4 envs of 500-step episodes: the first episodes end at step 2000, in time for the refit there (with the
            # default 8 envs none would end before step 4000, and MVR would never act in this 4,000-step run)
            "--set", "env.n_envs=4", "--set", "mvr.update_every=2000", "--set", "mvr.render_every=1",
            "--set", "mvr.min_segments=8"]
    print("[demo] harness " + " ".join(args))
    rc = harness_main(args)
    if rc == 0:
        print(f"\n[demo] results: {RUN}  (eval.csv, updates.csv, summary.json, tb/)")
        print(f"[demo] inspect: .venv/bin/harness show {RUN}")
    return rc


if __name__ == "__main__":
    sys.exit(main())

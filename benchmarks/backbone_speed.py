"""Clips/s of the ViCLIP backbones (real architecture, random weights) at batch 1 and 32, preprocessing included.

Each measurement runs a 2-clip warm-up, then ``--batches`` timed batches (default: 3 at batch 1, 1 at
batch 32, which keeps ViCLIP-L on 2 CPU cores to about a quarter of an hour). Input: random uint8 clips
of 8 frames at 224 x 224. Prints a markdown table for benchmarks/RESULTS.md.

    .venv/bin/python benchmarks/backbone_speed.py [--backbones viclip-b viclip-l] [--batch-sizes 1 32]
        [--device cpu|cuda|auto] [--batches-small 3] [--batches-large 1]
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import torch  # noqa: E402

from vlm.backbones import make_backbone  # noqa: E402
from vlm.backbones.viclip import VICLIP_CONFIGS, random_clips  # noqa: E402


def clips_per_second(name: str, batch: int, n_batches: int, device: str) -> tuple[float, float]:
    """(clips/s, seconds per batch) of ``encode_video`` over ``n_batches`` batches after a short warm-up."""
    bb = make_backbone(name, device=device, batch_size=batch, random_weights=True)
    clips = random_clips(batch, VICLIP_CONFIGS[name.removeprefix("viclip-")])
    bb.encode_video(clips[:2])  # warm-up (kernels, allocator) on 2 clips: a full warm-up batch of 32 costs minutes
    if bb.device.type == "cuda":
        torch.cuda.synchronize()
    start = time.perf_counter()
    for _ in range(n_batches):
        bb.encode_video(clips)
    if bb.device.type == "cuda":
        torch.cuda.synchronize()
    elapsed = time.perf_counter() - start
    return batch * n_batches / elapsed, elapsed / n_batches


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--backbones", nargs="+", default=["viclip-b", "viclip-l"])
    p.add_argument("--batch-sizes", nargs="+", type=int, default=[1, 32])
    p.add_argument("--batches-small", type=int, default=3, help="timed batches for batch sizes < 8")
    p.add_argument("--batches-large", type=int, default=1, help="timed batches for batch sizes >= 8")
    p.add_argument("--device", default="cpu")
    args = p.parse_args()
    print(f"date: {datetime.date.today()}  machine: {platform.machine()} {os.cpu_count()} cores, "
          f"torch {torch.__version__}, {torch.get_num_threads()} threads, device {args.device}")
    print("\n| backbone | batch | timed batches | s / batch | clips/s |\n|---|---|---|---|---|")
    for name in args.backbones:
        for batch in args.batch_sizes:
            n = args.batches_small if batch < 8 else args.batches_large
            cps, spb = clips_per_second(name, batch, n, args.device)
            print(f"| {name} (random weights) | {batch} | {n} | {spb:.2f} | {cps:.3f} |", flush=True)


if __name__ == "__main__":
    main()

"""The prepared GPU check: what the harness achieves on one GPU, in at most 8 minutes, as one JSON + Markdown summary.

    .venv/bin/python benchmarks/gpu_check.py [--out DIR]      # on a GPU machine (after make install ACCEL=cuda)
    .venv/bin/python benchmarks/gpu_check.py --cpu --tiny     # the same parts on the CPU at tiny sizes (CI, tests)

Parts, each in a child process of its own (a clean device, its own time limit; one that fails or overruns is
recorded as such and the others still run):
- ``tqc``: SBX TQC updates/s at the paper's settings (batch 256, [256]x3 actor and critics, 50 quantiles, 16
  gradient steps per call) from a filled replay buffer, on JAX's default device and on the CPU (JAX_PLATFORMS=cpu)
  in the same check.
- ``render``: MetaWorld window-close's 4-view rig replayed from a recorded episode at 224x224 (the paper's
  resolution), ms/frame, with the GL backend the harness picked (EGL on NVIDIA machines).
- ``viclip``: ViCLIP-L/14 clips/s with random weights, batch 32, fp16 autocast on CUDA (fp32 on the CPU).
- ``run``: an MVR run on cw10/window-close at the paper's settings with ViCLIP-L (random weights) for a fixed
  number of steps: env steps/s and the share of wall time in rendering, encoding, agent updates, reward-model fits
  and evaluation; then the projected wall time of a 1M-step run next to the paper's 25 min (RTX 4090).
The projection: learning_starts steps at the warm-up rate, the rest at the rate measured after the first update
(fits and evaluations excluded), plus 10 fits and 10 evaluations at their measured cost (1M / 10^5 each).
``--cpu`` keeps everything on the CPU; ``--tiny`` shrinks networks, batches, the model, the rig's resolution and
the run so the whole check takes about a minute (sizes are in the JSON). Numbers from ``--tiny`` are no benchmark.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.gpu_check_parts import (
    PAPER_MIN_PER_1M,
    PARTS,
    SIZES,
    cuda_available,
    now,
    part_render,
    part_tqc,
    part_viclip,
)
from benchmarks.gpu_check_run import part_run


def run_part(name: str, mode: str, cpu: bool, out: Path) -> dict[str, Any]:
    """One part in this process (the ``--part`` child); the run's directory goes under ``out/runs``."""
    sizes = SIZES[mode]
    device = "cpu" if cpu else "auto"
    if name == "tqc":
        return part_tqc(sizes)
    if name == "render":
        return part_render(sizes)
    if name == "viclip":
        return part_viclip(sizes, "cpu" if cpu else "cuda" if cuda_available() else "cpu")
    if name == "run":
        return part_run(sizes, device, mode == "tiny", out / "runs")
    raise SystemExit(f"unknown part {name!r}; valid: {', '.join(PARTS)}")


# ------------------------------------------------------------------------------------------------ the check


def _child(name: str, mode: str, cpu: bool, platform_cpu: bool, timeout: float, out: Path) -> dict[str, Any]:
    """Run one part in a child process; its JSON result, or ``{"error": ...}`` (failure, overrun)."""
    env = dict(os.environ)
    if cpu or platform_cpu:
        env["JAX_PLATFORMS"] = "cpu"
    if cpu:
        env["CUDA_VISIBLE_DEVICES"] = ""
    cmd = [sys.executable, str(Path(__file__).resolve()), "--part", name, "--mode", mode, "--out", str(out)]
    cmd += ["--cpu"] if cpu else []
    t0 = now()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env, cwd=str(ROOT))
    except subprocess.TimeoutExpired:
        return {"error": f"over its {timeout:.0f} s limit", "process_s": now() - t0}
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    if proc.returncode != 0 or not lines:
        tail = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()][-1:] or [f"exit {proc.returncode}"]
        return {"error": tail[0][:400], "process_s": now() - t0}
    out = json.loads(lines[-1])
    out["process_s"] = now() - t0
    return out


def machine() -> dict[str, Any]:
    """What the check ran on: host, CPUs, GPUs (nvidia-smi), library versions."""
    from harness.doctor import Facts, probe_jax, probe_machine, probe_torch

    f = Facts()
    probe_machine(f)
    probe_torch(f)
    probe_jax(f)
    return {"date": datetime.datetime.now().isoformat(timespec="seconds"), "host": platform.node(),
            "system": f.system, "python": f.python, "cpus": f.cpus, "affinity": len(f.affinity), "gpus": f.gpus,
            "torch": f.torch.version, "torch_cuda": f.torch.cuda_build, "cudnn": f.torch.cudnn,
            "jax": f.jax.version, "jax_backend": f.jax.backend, "jax_devices": f.jax.devices,
            "jax_cuda_plugin": f.jax.cuda_plugin, "mujoco_gl": os.environ.get("MUJOCO_GL", "")}


def _fmt(x: Any, spec: str = ".1f") -> str:
    return "n/a" if x is None else format(x, spec)


def markdown(summary: dict[str, Any]) -> str:
    """The summary as Markdown: one table per part, errors named."""
    m, p = summary["machine"], summary["parts"]
    lines = [f"# GPU check ({summary['mode']}{', CPU only' if summary['cpu'] else ''})", "",
             f"{m['date']} on {m['host']}: {m['system']}, {m['cpus']} CPUs, GPU: {'; '.join(m['gpus']) or 'none'}; "
             f"torch {m['torch']} (CUDA {m['torch_cuda'] or 'none'}), JAX {m['jax']} ({m['jax_backend']}), "
             f"MUJOCO_GL={m['mujoco_gl']}; total {summary['wall_s']:.0f} s.", ""]
    if summary["mode"] == "tiny":
        lines += ["Tiny sizes: a check that the script works, not a benchmark.", ""]

    def err(part: dict[str, Any] | None) -> str | None:
        return None if part is None else part.get("error")

    if "tqc_default" in p:
        lines += ["## TQC updates (SBX, paper settings)", "", "| device | updates/s | updates timed | compile s |",
                  "|---|---:|---:|---:|"]
        for key in ("tqc_default", "tqc_cpu"):
            part = p.get(key)
            if part is None:
                continue
            if err(part):
                lines.append(f"| {key} | failed: {err(part)} | | |")
            else:
                lines.append(f"| {part['device']} ({part['backend']}) | {part['updates_per_s']:.0f} | "
                             f"{part['updates']} | {part['compile_s']:.1f} |")
        if "tqc_speedup_default_over_cpu" in summary:
            speedup = summary["tqc_speedup_default_over_cpu"]
            lines += ["", f"Speed-up of JAX's default device over the CPU: x{speedup:.1f}"]
        lines.append("")
    if "render" in p:
        r = p["render"]
        lines += ["## Rendering (4-view rig, window-close)", ""]
        lines += [f"failed: {err(r)}"] if err(r) else [
            f"{r['gl']} at {r['size']}x{r['size']}: {r['ms_per_frame']:.2f} ms/frame ({r['frames_per_s']:.0f} "
            f"frames/s over {r['frames']} frames of {', '.join(r['views'])}); first frame with context "
            f"{r['first_frame_ms']:.0f} ms"]
        lines.append("")
    if "viclip" in p:
        v = p["viclip"]
        lines += ["## ViCLIP-L encoding (random weights)", ""]
        lines += [f"failed: {err(v)}"] if err(v) else [
            f"{v['device']}, {v['dtype']}, {v['parameters'] / 1e6:.0f}M parameters, batch {v['batch']}: "
            f"{v['clips_per_s']:.1f} clips/s"]
        lines.append("")
    if "run" in p:
        run = p["run"]
        lines += ["## MVR run (window-close, ViCLIP-L random weights)", ""]
        if err(run):
            lines.append(f"failed: {err(run)}")
        else:
            lines += [f"{run['steps']:,} steps in {run['wall_s']:.1f} s: {run['env_steps_per_s']:.0f} env steps/s "
                      f"({run['n_envs']} envs, learning starts {run['learning_starts']:,}, render 1 of every "
                      f"{run['render_every']} episodes at {run['render_size']}px, a fit every "
                      f"{run['update_every']:,} steps)", "", "| activity | share of wall time | s |",
                      "|---|---:|---:|"]
            for k, share in sorted(run["shares"].items(), key=lambda kv: -kv[1]):
                lines.append(f"| {k} | {100 * share:.1f}% | {_fmt(run['seconds'].get(k, share * run['wall_s']))} |")
            proj = run.get("projection")
            if proj:
                lines += ["", f"Projected 1M-step run: **{proj['minutes_1M']:.1f} min** (paper: "
                          f"{PAPER_MIN_PER_1M:.0f} min on one RTX 4090; x{proj['ratio_to_paper']:.2f}); warm-up "
                          f"{proj['warmup_steps_per_s']:.0f} steps/s, learning {proj['learning_steps_per_s']:.0f} "
                          f"steps/s, a fit {proj['fit_s_each']:.1f} s, an evaluation {proj['evaluation_s_each']:.1f} "
                          f"s. {proj['note']}."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cpu", action="store_true", help="everything on the CPU (no GPU needed)")
    p.add_argument("--tiny", action="store_true", help="tiny sizes: checks the script, measures nothing useful")
    p.add_argument("--out", default="runs/gpu_check", help="folder of gpu_check.json, gpu_check.md and the run")
    p.add_argument("--parts", nargs="+", choices=PARTS, default=list(PARTS), help="run only these parts")
    p.add_argument("--part", choices=PARTS, help=argparse.SUPPRESS)  # a child: one part, JSON on stdout
    p.add_argument("--mode", choices=tuple(SIZES), default="paper", help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.part:
        print(json.dumps(run_part(a.part, a.mode, a.cpu, Path(a.out).resolve())), flush=True)
        return 0
    mode = "tiny" if a.tiny else "paper"
    limits = SIZES[mode]["timeouts"]
    out = Path(a.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    t0 = now()
    parts: dict[str, Any] = {}
    for name in a.parts:
        print(f"[gpu_check] {name} ...", file=sys.stderr, flush=True)
        if name == "tqc":
            parts["tqc_default"] = _child("tqc", mode, a.cpu, False, limits["tqc"] / (1 if a.cpu else 2), out)
            if not a.cpu:  # the same updates on the CPU, for the GPU's speed-up
                parts["tqc_cpu"] = _child("tqc", mode, False, True, limits["tqc"] / 2, out)
        else:
            parts[name] = _child(name, mode, a.cpu, False, limits[name], out)
        for key, value in parts.items():
            if key.startswith(name) and "error" in value:
                print(f"[gpu_check] {key} failed: {value['error']}", file=sys.stderr, flush=True)
    tq, tc = parts.get("tqc_default", {}), parts.get("tqc_cpu", {})
    summary = {"mode": mode, "cpu": a.cpu, "machine": machine(), "parts": parts, "wall_s": now() - t0,
               "sizes": {k: v for k, v in SIZES[mode].items() if k != "timeouts"}}
    if "updates_per_s" in tq and "updates_per_s" in tc:
        summary["tqc_speedup_default_over_cpu"] = tq["updates_per_s"] / tc["updates_per_s"]
    (out / "gpu_check.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / "gpu_check.md").write_text(markdown(summary))
    print(markdown(summary))
    print(f"[gpu_check] wrote {out / 'gpu_check.json'} and {out / 'gpu_check.md'} in {summary['wall_s']:.0f} s",
          file=sys.stderr)
    failed = [k for k, v in parts.items() if "error" in v]
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

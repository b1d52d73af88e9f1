"""The screen of `harness doctor`: one row per item of `Facts`, then the warnings and errors, then the verdict."""

from __future__ import annotations

from harness.doctor.facts import Facts
from harness.doctor.findings import Finding, exit_code


def _ranges(cpus: list[int]) -> str:
    """[0, 1, 2, 5] -> ``0-2,5``."""
    parts: list[str] = []
    for c in cpus:
        if parts and "-" not in parts[-1] and int(parts[-1]) == c - 1:
            parts[-1] = f"{parts[-1]}-{c}"
        elif parts and "-" in parts[-1] and int(parts[-1].split("-")[1]) == c - 1:
            parts[-1] = f"{parts[-1].split('-')[0]}-{c}"
        else:
            parts.append(str(c))
    return ",".join(parts)


def render(f: Facts, found: list[Finding]) -> str:
    """The screen: one block per item, then the warnings and errors, then the verdict."""
    lines = ["mvr-harness doctor: what a run on this machine would use"]

    def row(label: str, text: str) -> None:
        lines.append(f"{label:<10} {text}")

    gpus = "; ".join(f.gpus) or ("an NVIDIA device node, no nvidia-smi" if f.nvidia_device else "none")
    row("machine", f"{f.system}, Python {f.python}; {f.cpus} CPUs, {len(f.affinity)} usable "
        f"(affinity {_ranges(f.affinity) or '?'}); GPU: {gpus}")
    j = f.jax
    if j.error:
        row("agent", f"JAX {j.version or '?'} (jaxlib {j.jaxlib or 'missing'}): cannot start: {j.error}")
    else:
        plugin = j.cuda_plugin or "CPU-only"
        row("agent", f"SBX on JAX {j.version} (jaxlib {j.jaxlib}, {plugin}): backend {j.backend}, "
            f"devices {', '.join(j.devices)}")
    flags = [f"JAX_PLATFORMS={j.platforms_env}"] if j.platforms_env else []
    flags += [f"XLA_FLAGS={j.xla_flags}"] if j.xla_flags else []
    if flags:
        row("", "; ".join(flags))
    t = f.torch
    if t.error:
        row("VLM", f"torch cannot be imported: {t.error}")
    else:
        build = f"CUDA {t.cuda_build}" if t.cuda_build else "CPU build"
        dev = ", ".join(t.devices) if t.cuda_available else "cpu"
        row("VLM", f"torch {t.version} ({build}, cuDNN {t.cudnn or 'none'}), {t.threads} threads; "
            f"vlm.device=auto -> {'cuda: ' + dev if t.cuda_available else 'cpu'}")
    g = f.gl
    if g.error:
        row("GL", f"{g.backend or 'none'} ({g.reason}): test render failed: {g.error}")
    elif g.ms_per_frame is None or g.first_ms is None:
        row("GL", f"{g.backend or 'none'} ({g.reason}); no test render")
    else:
        row("GL", f"{g.backend} ({g.reason}); test render {g.size}x{g.size}: {g.ms_per_frame:.1f} ms/frame "
            f"(first frame with context {g.first_ms:.0f} ms)")
    for i, w in enumerate(f.weights):
        text = f"{w.name:<34} " + (f"{w.where}: {w.path}" if w.path else f"{w.problem}  ({w.fix})")
        row("weights" if i == 0 else "", text)
    for i, a in enumerate(f.assets):
        text = f"{a.name:<34} " + (f"{a.where}: {a.path} (sha256 ok)" if a.path else f"{a.problem}")
        row("assets" if i == 0 else "", text)
    vers = [f"{v.dist} {v.installed or 'MISSING'}" + (f" ({v.required})" if v.required else "")
            + ("" if v.ok else " !") for v in f.versions]
    for i in range(0, len(vers), 4):
        row("versions" if i == 0 else "", "; ".join(vers[i:i + 4]))
    built = [f"{p.what} {p.seconds:.1f} s" if p.seconds is not None else f"{p.what} FAILED" for p in f.probes]
    if built:
        row("builds", "; ".join(built))
    if f.internals_checked or f.internals_missing:
        row("internals", f"{f.internals_checked} SB3/SBX internals checked on the agent: "
            + (", ".join(f.internals_missing) + " missing" if f.internals_missing else "all present"))
    for x in found:
        lines.append(f"{x.level.upper() + ':':<10} {x.text}")
    code = exit_code(found)
    n_warn = sum(x.level == "warning" for x in found)
    verdict = ("a default run can start here" if code == 0 else "a default run could not start here")
    lines.append(f"{'result':<10} {verdict} ({n_warn} warning{'s' if n_warn != 1 else ''}; exit {code})")
    return "\n".join(lines)

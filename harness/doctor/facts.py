"""What `harness doctor` finds on a machine, as plain data: `Facts` and its parts (JAX, torch, GL, weights and
assets, versions, the builds); the findings and the screen read only these, and tests build them by hand."""

from __future__ import annotations

from dataclasses import dataclass, field

RENDER_SIZE = 224
"""Side in pixels of the GL test render (the paper's rendering resolution)."""


@dataclass
class JaxFacts:
    """The JAX the agent (SBX) trains with."""

    version: str | None = None
    jaxlib: str | None = None
    backend: str | None = None
    devices: list[str] = field(default_factory=list)
    cuda_plugin: str | None = None
    """The installed jax CUDA plugin (``jax-cuda12-plugin 0.10.2``), None for a CPU-only jaxlib."""
    platforms_env: str | None = None
    xla_flags: str | None = None
    error: str | None = None


@dataclass
class TorchFacts:
    """The torch the VLM backbones and reward-model fits use."""

    version: str | None = None
    cuda_build: str | None = None
    """CUDA version torch was built for (``torch.version.cuda``), None for a CPU build."""
    cuda_available: bool = False
    devices: list[str] = field(default_factory=list)
    cudnn: str | None = None
    threads: int | None = None
    error: str | None = None


@dataclass
class GlFacts:
    """MuJoCo's offscreen GL backend and a test render's time."""

    backend: str = ""
    reason: str = ""
    size: int = RENDER_SIZE
    first_ms: float | None = None
    ms_per_frame: float | None = None
    error: str | None = None


@dataclass
class Located:
    """Where one weight file or asset resolves (``where``: a variable, the cache, package data), or its problem."""

    name: str
    where: str | None = None
    path: str | None = None
    problem: str | None = None
    fix: str = ""
    shipped: bool = False


@dataclass
class VersionFact:
    """An installed distribution's version against the project's requirement."""

    dist: str
    installed: str | None
    required: str

    @property
    def ok(self) -> bool:
        if self.installed is None:
            return False
        if not self.required:
            return True
        from packaging.specifiers import SpecifierSet

        return SpecifierSet(self.required).contains(self.installed, prereleases=True)


@dataclass
class Probe:
    """One thing built to see that a default run can start (an agent, an env), its time or its error."""

    what: str
    seconds: float | None = None
    error: str | None = None


@dataclass
class Facts:
    """Everything `collect` found; `findings` and `render` read only this (tests build it by hand)."""

    python: str = ""
    system: str = ""
    cpus: int = 0
    affinity: list[int] = field(default_factory=list)
    gpus: list[str] = field(default_factory=list)
    """GPUs the NVIDIA driver lists (``nvidia-smi``), empty without a working driver."""
    nvidia_device: bool = False
    """An NVIDIA device node exists (``/dev/nvidia*``)."""
    jax: JaxFacts = field(default_factory=JaxFacts)
    torch: TorchFacts = field(default_factory=TorchFacts)
    gl: GlFacts = field(default_factory=GlFacts)
    weights: list[Located] = field(default_factory=list)
    assets: list[Located] = field(default_factory=list)
    versions: list[VersionFact] = field(default_factory=list)
    probes: list[Probe] = field(default_factory=list)
    internals_checked: int = 0
    internals_missing: list[str] = field(default_factory=list)

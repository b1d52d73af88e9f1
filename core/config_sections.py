"""Config sections that a suite or a backbone brings with its registration (``humanoid.h1_model``,
``synthetic.noise``): ``SECTIONS`` maps a section name to its class and owner, and every run's config holds them
(`runtime.config.config_class`), so a new suite or backbone adds its options without touching the run's sections.

Each section is a frozen dataclass whose ``SECTION`` is its name; its fields declare their identity as any config
field does (`core.identity_fields`): undeclared, a field enters a run's identity only away from its default, so
registering a section leaves every existing run id unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, is_dataclass

from core.registry import Registry


@dataclass(frozen=True)
class ConfigSection:
    """A registered section: its config class and who brought it (``suite 'humanoid'``, ``backbone 'synthetic'``)."""

    config: type
    owner: str

    def __post_init__(self) -> None:
        if not is_dataclass(self.config) or not getattr(self.config, "SECTION", ""):
            raise ValueError(f"{self.owner}: config section {self.config!r} must be a dataclass with a SECTION name")


SECTIONS: Registry[ConfigSection] = Registry("config section")
"""Section name -> `ConfigSection`, in registration order (the order of a run's config)."""


def register_section(config: type, owner: str, description: str = "") -> ConfigSection:
    """Register ``config`` under its ``SECTION`` name for ``owner``; a name taken already fails naming its owner."""
    name = str(getattr(config, "SECTION", ""))
    if name in SECTIONS:
        raise ValueError(f"{owner}: config section {name!r} is already registered by {SECTIONS.get(name).owner}")
    return SECTIONS.register(name, ConfigSection(config, owner), description)

"""What a method reads of the run's config: `RunView`, a Protocol that the runtime's RunConfig satisfies.

Methods never import the runtime (the floors of tests/test_architecture.py); mypy checks both sides against these
read-only members (the run's config is frozen): a method that reads another field, or a RunConfig that loses one,
fails ``make typecheck``.
"""

from __future__ import annotations

from typing import Any, Protocol


class AgentView(Protocol):
    """What a method reads of the run's ``agent`` section (read-only: the run's config is frozen)."""

    @property
    def learning_starts(self) -> int: ...
    @property
    def gradient_steps(self) -> int: ...


class EnvView(Protocol):
    """What a method reads of the run's ``env`` section."""

    @property
    def n_envs(self) -> int: ...


class VlmView(Protocol):
    """What a method reads of the run's ``vlm`` section."""

    @property
    def backbone(self) -> str | None: ...


class RunView(Protocol):
    """What a method may read of the run's config (the harness's RunConfig satisfies it; the type checker checks)."""

    @property
    def seed(self) -> int: ...
    @property
    def steps(self) -> int | None: ...
    @property
    def variant(self) -> str | None: ...
    @property
    def agent(self) -> AgentView: ...
    @property
    def env(self) -> EnvView: ...
    @property
    def vlm(self) -> VlmView: ...
    @property
    def method_config(self) -> Any: ...

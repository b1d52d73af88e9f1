"""The harness's subclasses of the library classes: what the harness changes in an agent is an override here, never
a method assigned on a library instance ("subclass, don't patch").

`build_agent` builds every off-policy agent as ``Harness<Algo>`` (`HarnessAgent` before the library's algorithm
class in the MRO) and every SBX policy as ``Harness<Policy>`` (`HarnessPolicy` before the library's policy class).
Each override calls the library's method (``super()``) and then asks one optional, documented hook attribute; with
the hook unset (None) it returns the library's result unchanged. The subclasses add no state of their own: an
agent file (agent.bin) holds the same as the library class's, and checkpoints load either way. The methods they
override are contract entries (`runtime.agents.internals.LIBRARY_INTERNALS`: loop.sample_action, sbx.predict).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np

from runtime.agents.obs_norm import ObsNormalizer

ActionHook = Callable[[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
"""``(obs, actions, buffer_actions) -> (actions, buffer_actions)``: the exploration actions of one vector step."""


class HarnessAgent:
    """Mixin of every off-policy agent the harness builds (SB3's ``OffPolicyAlgorithm`` and SBX's)."""

    action_hook: ActionHook | None = None
    """Called every vector step of ``collect_rollouts`` with the observations acted on (``_last_obs``) and the
    library's (env actions, buffer actions); what it returns is stepped and stored. None: the library's actions.
    Set by `runtime.agents.relay.RelayAgent` (FuRL's relay agent acts for some envs)."""

    def _sample_action(self, learning_starts: int, action_noise: Any = None,
                       n_envs: int = 1) -> tuple[np.ndarray, np.ndarray]:
        actions, buffer_actions = super()._sample_action(learning_starts, action_noise, n_envs)  # type: ignore[misc]
        hook = self.action_hook
        if hook is None:
            return actions, buffer_actions
        return hook(np.asarray(self._last_obs), actions, buffer_actions)  # type: ignore[attr-defined]


class HarnessPolicy:
    """Mixin of every SBX policy the harness builds (``BaseJaxPolicy`` subclasses)."""

    obs_norm: ObsNormalizer | None = None
    """SimBa's RSNorm (``agent.normalize_obs``): when set, every observation the policy acts on (acting, evaluation,
    ``predict`` and ``forward``) is normalised by it first. None: raw observations. Set by `build_agent`."""

    def _predict(self, observation: np.ndarray, deterministic: bool = False) -> Any:
        norm = self.obs_norm
        if norm is not None:
            observation = norm.normalize(observation)
        return super()._predict(observation, deterministic=deterministic)  # type: ignore[misc]


@cache
def harness_class(mixin: type, base: type) -> type:
    """``Harness<Base>``: ``mixin`` before the library class ``base`` in the MRO, made once per pair."""
    name = f"Harness{base.__name__}"
    return type(name, (mixin, base), {"__module__": __name__, "__qualname__": name,
                                      "__doc__": f"{base.__module__}.{base.__qualname__} with {mixin.__name__}."})

"""The one adapter onto SB3/sb3-contrib/SBX internals, one concept per module:

- (`runtime.agent_kinds`, beside this package so that runtime/config/ can read it: the registry of what
  ``agent.name`` builds, `AGENTS` of `AgentKind`, re-exported here);
- `build`: agents from config (`build_agent`), a method's `AgentSpec` (`agent_spec`, `agent_kind`,
  `rollout_transitions`);
- `overrides`: the harness's subclasses of the library classes (`HarnessAgent`, `HarnessPolicy`): overrides with
  documented hooks instead of methods patched on instances;
- `buffer`: `ShapedReplayBuffer` (r_task and bonus beside the shaped reward, relabeling) and `ReplayBufferView`;
- `obs_norm`: SimBa's RSNorm (`ObsNormalizer`);
- `state`: agent parameters and RNG keys without pickle (agent.bin), the loop state a checkpoint needs;
- `relay`: the second agent of a method's `RelaySpec` (`RelayAgent`, FuRL);
- `internals`: `LIBRARY_INTERNALS`, every private library name relied on (tests/runtime/test_sb3_contract.py).

Modules of this package import each other directly, never through this file, which only re-exports.
"""

from runtime.agent_kinds import AGENTS, AgentKind
from runtime.agents.buffer import RELABEL_CHUNK, ReplayBufferView, ShapedReplayBuffer
from runtime.agents.build import agent_kind, agent_spec, build_agent, linear_schedule, rollout_transitions
from runtime.agents.internals import LIBRARY_INTERNALS, LibraryInternal, library_class
from runtime.agents.obs_norm import ObsNormalizer, obs_normalizer
from runtime.agents.overrides import ActionHook, HarnessAgent, HarnessPolicy, harness_class
from runtime.agents.relay import RelayAgent, relay_config
from runtime.agents.state import (
    UnsafeCheckpointError,
    agent_state_bytes,
    last_obs,
    load_agent_state,
    load_agent_state_bytes,
    loop_state,
    policy_key_snapshot,
    save_agent_state,
    set_loop_state,
)

__all__ = [
    "AGENTS", "LIBRARY_INTERNALS", "RELABEL_CHUNK", "ActionHook", "AgentKind", "HarnessAgent", "HarnessPolicy",
    "LibraryInternal", "ObsNormalizer", "RelayAgent", "ReplayBufferView", "ShapedReplayBuffer",
    "UnsafeCheckpointError", "agent_kind", "agent_spec", "agent_state_bytes", "build_agent", "harness_class",
    "last_obs", "library_class", "linear_schedule", "load_agent_state", "load_agent_state_bytes", "loop_state",
    "obs_normalizer", "policy_key_snapshot", "relay_config", "rollout_transitions", "save_agent_state",
    "set_loop_state",
]

"""The contract with the agent libraries: every private SB3/sb3-contrib/SBX attribute and behaviour the agents
package (and the loop's callback) relies on, in one list, checked by tests/runtime/test_sb3_contract.py and
`harness doctor`.
"""

from __future__ import annotations

import importlib
import inspect
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class LibraryInternal:
    """One private attribute or behaviour of SB3/sb3-contrib/SBX that this package relies on.

    The pinned versions (pyproject.toml) are the ones these were checked on; tests/runtime/test_sb3_contract.py checks
    every entry against the installed libraries, so an upgrade that renames or changes one fails there, not in results.
    """

    key: str
    """Short stable id (the contract test's parameter id)."""
    owner: str
    """``module:Class`` whose instances carry ``names`` (subclasses included)."""
    names: tuple[str, ...]
    """Attributes an instance must have (methods of the class, or attributes the library sets in ``__init__``)."""
    use: str
    """What this package (or the loop in runtime/session.py) does with them."""
    behaviour: str = ""
    """The behaviour relied on beyond the names existing; empty: the names are all. Each is checked by a test."""
    signature: str = ""
    """For a method the harness overrides in a subclass (runtime/agents/overrides.py): its parameters as the
    library defines them (``name=default, ...`` without ``self``). The library's own definition (the classes above
    the harness's in the MRO) must exist with exactly these; the override's super() call relies on them."""

    def owner_class(self) -> type:
        """The class ``owner`` names; ImportError/AttributeError when it is gone."""
        module, _, name = self.owner.partition(":")
        obj: Any = importlib.import_module(module)
        for part in name.split("."):
            obj = getattr(obj, part)
        return obj

    def missing(self, obj: Any) -> list[str]:
        """``Class.name`` for every name the library part of ``obj`` lacks (Class: `library_class`), with
        ``(signature ...)`` where an overridden method's parameters changed."""
        cls = library_class(obj)
        out = []
        for name in self.names:
            if not self.signature:
                present = hasattr(obj, name) if cls is type(obj) else _library_has(obj, name)
                if not present:
                    out.append(f"{cls.__name__}.{name}")
                continue
            fn = _library_attr(type(obj), name)
            if fn is None:
                out.append(f"{cls.__name__}.{name}")
            elif parameters(fn) != self.signature:
                out.append(f"{cls.__name__}.{name} (signature ({parameters(fn)}), relied on: ({self.signature}))")
        return out


def _is_harness(cls: type) -> bool:
    return cls.__module__.startswith("runtime.agents")


def library_class(obj: Any) -> type:
    """The library class under the harness's subclass of ``obj`` (`runtime.agents.overrides`), or its own class."""
    return next(c for c in type(obj).__mro__ if not _is_harness(c))


def _library_attr(cls: type, name: str) -> Any:
    """``name`` as the first library class in ``cls``'s MRO defines it (the harness's overrides skipped), or None."""
    for c in cls.__mro__:
        if not _is_harness(c) and name in vars(c):
            return vars(c)[name]
    return None


def _library_has(obj: Any, name: str) -> bool:
    """Whether ``obj`` has ``name`` other than through the harness's classes (an instance attribute counts)."""
    if _library_attr(type(obj), name) is not None:
        return True
    return hasattr(obj, name) and not any(_is_harness(c) and name in vars(c) for c in type(obj).__mro__)


def parameters(fn: Any) -> str:
    """A function's parameters without ``self``: ``a, b=None, c=1``."""
    params = [p for p in inspect.signature(fn).parameters.values() if p.name != "self"]
    return ", ".join(p.name if p.default is p.empty else f"{p.name}={p.default!r}" for p in params)


LIBRARY_INTERNALS: tuple[LibraryInternal, ...] = (
    # --- SB3's replay buffer (every backend: SBX reuses SB3's buffers) -------------------------------------
    LibraryInternal(
        "buffer.storage", "stable_baselines3.common.buffers:ReplayBuffer",
        ("observations", "next_observations", "actions", "rewards", "dones", "timeouts", "pos", "full",
         "buffer_size", "n_envs", "optimize_memory_usage", "to_torch"),
        "ShapedReplayBuffer reads and writes the arrays directly (float32 storage, relabel, checkpoints)",
        "the size given is the total over envs: arrays are [size // n_envs, n_envs, ...] and buffer_size is the row "
        "count; add() writes row `pos`, then advances it (wrapping, setting `full`)"),
    LibraryInternal(
        "buffer.get_samples", "stable_baselines3.common.buffers:ReplayBuffer", ("_get_samples",),
        "ShapedReplayBuffer overrides it and calls SB3's to build a batch at given indices",
        "its first global-numpy draw is np.random.randint(0, n_envs, size=len(batch_inds)), the env column: "
        "_raw_samples_at reseeds the global RNG and replays that draw to find the sampled transitions"),
    LibraryInternal(
        "buffer.samples", "stable_baselines3.common.type_aliases:ReplayBufferSamples",
        ("_replace", "observations", "next_observations", "rewards"),
        "batches get their rewards (batch_reward) and observations (RSNorm) swapped with NamedTuple._replace"),
    # --- SB3's off-policy loop (SBX's algorithms inherit it) -------------------------------------------------
    LibraryInternal(
        "loop.sample_action", "stable_baselines3.common.off_policy_algorithm:OffPolicyAlgorithm", ("_sample_action",),
        "HarnessAgent (overrides.py, the base of every off-policy agent built) overrides _sample_action: it calls "
        "the library's, then the optional action_hook (RelayAgent acts for some envs: FuRL)",
        "collect_rollouts calls self._sample_action(learning_starts, action_noise, n_envs) every step and steps the "
        "env with the first of the (actions, buffer_actions) it returns, storing the second",
        signature="learning_starts, action_noise=None, n_envs=1"),
    LibraryInternal(
        "loop.rewards_in_place", "stable_baselines3.common.off_policy_algorithm:OffPolicyAlgorithm",
        ("collect_rollouts",),
        "HarnessCallback (runtime/session.py) shapes callback.locals['rewards'] in place in _on_step",
        "the rewards array in callback.locals after on_step() is the one stored in the replay buffer"),
    LibraryInternal(
        "loop.counters", "stable_baselines3.common.off_policy_algorithm:OffPolicyAlgorithm",
        ("_last_obs", "_last_episode_starts", "_n_updates", "_episode_num", "_stats_window_size",
         "_current_progress_remaining", "ep_info_buffer", "ep_success_buffer", "num_timesteps", "learning_starts"),
        "last_obs/loop_state/set_loop_state checkpoint and restore the loop; RelayAgent copies the progress"),
    # --- SBX (JAX) agents ------------------------------------------------------------------------------------
    LibraryInternal(
        "sbx.predict", "sbx.common.policies:BaseJaxPolicy", ("_predict",),
        "HarnessPolicy (overrides.py, the base of every SBX policy built) overrides _predict: with obs_norm set "
        "(agent.normalize_obs) it normalises the observations before calling the library's (RSNorm for acting and "
        "evaluation)",
        "BaseJaxPolicy.predict calls self._predict(observation, deterministic=...) and uses its actions",
        signature="observation, deterministic=False"),
    LibraryInternal(
        "sbx.train_states", "sbx.common.policies:BaseJaxPolicy", ("actor_state",),
        "_sbx_states finds the policy's flax TrainStates by scanning vars(policy) (plus model.ent_coef_state) "
        "and checkpoints them with flax.serialization",
        "vars(policy) holds every TrainState of the networks (actor_state and the critics' qf*_state) as plain "
        "instance attributes, and setattr of a restored state takes effect"),
    LibraryInternal(
        "sbx.keys", "sbx.common.policies:BaseJaxPolicy", ("key", "noise_key"),
        "agent_state_bytes/policy_key_snapshot save and restore the policy's JAX keys (exploration noise)"),
    LibraryInternal(
        "sbx.model", "sbx.common.off_policy_algorithm:OffPolicyAlgorithmJax", ("key", "ent_coef_state", "train"),
        "the model's JAX key and entropy TrainState are checkpointed; RelayAgent calls train(gradient_steps, "
        "batch_size) on its own agent",
        "train() draws its batch through self.replay_buffer.sample(...), so a buffer override or view is used"),
    # --- SB3 / sb3-contrib (torch) agents --------------------------------------------------------------------
    LibraryInternal(
        "torch.save_params", "stable_baselines3.common.base_class:BaseAlgorithm", ("_get_torch_save_params",),
        "agent_state_bytes saves the state dicts it names (dotted paths from the model) and log_ent_coef",
        "the first list holds dotted attribute paths of objects with state_dict()/load_state_dict()"),
    LibraryInternal(
        "torch.ent_coef.sac", "stable_baselines3.sac.sac:SAC", ("log_ent_coef",),
        "agent_state_bytes saves the learned entropy coefficient (read with getattr: a rename would skip it silently)"),
    LibraryInternal(
        "torch.ent_coef.tqc", "sb3_contrib.tqc.tqc:TQC", ("log_ent_coef",),
        "as torch.ent_coef.sac, for sb3-contrib's TQC"),
)
"""Every private SB3/SBX attribute and behaviour this package (and the loop's callback) relies on, in one place.

Not listed: gymnasium's ``_np_random`` (runtime/envs.py) and SB3's public API (learn, predict, callbacks)."""

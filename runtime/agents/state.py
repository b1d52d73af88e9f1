"""What a checkpoint holds of an agent: network/optimiser parameters and RNG keys without pickle (agent.bin), and the
loop state of SB3's training loop (counters, episode statistics, the observations acted on next).

These and `runtime.agents.internals.LIBRARY_INTERNALS` are the only places the runtime reads or writes the agent
libraries' private attributes.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from runtime.agents.internals import library_class
from runtime.agents.obs_norm import obs_normalizer

# --- agent state: network/optimiser parameters and RNG keys, without pickle ------------------------


def _is_sbx(model: Any) -> bool:
    return library_class(model).__module__.startswith("sbx")


def _sbx_states(model: Any) -> dict[str, Any]:
    from flax.training.train_state import TrainState

    states = {f"policy.{k}": v for k, v in vars(model.policy).items() if isinstance(v, TrainState)}
    if isinstance(getattr(model, "ent_coef_state", None), TrainState):
        states["ent_coef_state"] = model.ent_coef_state
    return states


def save_agent_state(model: Any, path: Path, policy_keys: dict[str, np.ndarray] | None = None) -> None:
    """Parameters, optimiser states and RNG keys of the agent to ``path`` (msgpack or torch state dict).

    ``policy_keys`` (from `policy_key_snapshot`) replaces the policy's current keys in the file.
    """
    path.write_bytes(agent_state_bytes(model, policy_keys))


class UnsafeCheckpointError(ValueError):
    """An agent file that torch's weights-only loader refuses: loading it would run code, so it is never loaded."""


def load_agent_state(model: Any, path: Path) -> None:
    """Inverse of `save_agent_state` on an agent built with the same config."""
    load_agent_state_bytes(model, path.read_bytes(), str(path))


def agent_state_bytes(model: Any, policy_keys: dict[str, np.ndarray] | None = None) -> bytes:
    """`save_agent_state`'s payload in memory (a second agent's state inside a method's checkpoint)."""
    if _is_sbx(model):
        from flax import serialization

        payload = {name: serialization.to_state_dict(s) for name, s in _sbx_states(model).items()}
        payload["keys"] = {
            "model.key": np.asarray(model.key),
            "policy.key": np.asarray(model.policy.key),
            "policy.noise_key": np.asarray(model.policy.noise_key),
        }
        if policy_keys:
            payload["keys"].update(policy_keys)
        norm = obs_normalizer(model)
        if norm is not None:
            payload["obs_norm"] = norm.state_arrays()
        return bytes(serialization.msgpack_serialize(payload))
    import torch

    state = {"policy": model.policy.state_dict()}
    for name in model._get_torch_save_params()[0]:
        obj = model
        for part in name.split("."):
            obj = getattr(obj, part)
        state[name] = obj.state_dict()
    if getattr(model, "log_ent_coef", None) is not None:
        state["log_ent_coef"] = model.log_ent_coef.detach().clone()
    buf = io.BytesIO()
    torch.save(state, buf)
    return buf.getvalue()


def load_agent_state_bytes(model: Any, data: bytes, where: str = "agent state") -> None:
    """Inverse of `agent_state_bytes` on an agent built with the same config."""
    if _is_sbx(model):
        import jax.numpy as jnp
        from flax import serialization

        payload = serialization.msgpack_restore(data)
        for name, current in _sbx_states(model).items():
            if name not in payload:
                raise ValueError(f"agent checkpoint {where} lacks {name!r}; it was written by a different agent")
            restored = serialization.from_state_dict(current, payload[name])
            owner, attr = (model.policy, name.split(".", 1)[1]) if name.startswith("policy.") else (model, name)
            setattr(owner, attr, restored)
        keys = payload["keys"]
        model.key = jnp.asarray(keys["model.key"])
        model.policy.key = jnp.asarray(keys["policy.key"])
        model.policy.noise_key = jnp.asarray(keys["policy.noise_key"])
        norm = obs_normalizer(model)
        if norm is not None:
            if "obs_norm" not in payload:
                raise ValueError(f"agent checkpoint {where} lacks the observation statistics of agent.normalize_obs")
            norm.load_state_arrays(payload["obs_norm"])
        return
    import pickle

    import torch

    try:
        state = torch.load(io.BytesIO(data), weights_only=True)
    except pickle.UnpicklingError:  # torch's text advises a trusting reload: never passed on for this file
        raise UnsafeCheckpointError(f"not a safe checkpoint (it would run code to load): {where}") from None
    except (RuntimeError, EOFError) as err:
        first = str(err).strip().split(". ")[0].splitlines()[0][:160] if str(err).strip() else type(err).__name__
        raise ValueError(f"{where} is not a readable torch checkpoint ({first})") from None
    if not isinstance(state, dict) or "policy" not in state:
        raise ValueError(f"{where} holds no agent state (a torch file of something else)")
    try:
        model.policy.load_state_dict(state["policy"])
        for name in model._get_torch_save_params()[0]:
            obj = model
            for part in name.split("."):
                obj = getattr(obj, part)
            obj.load_state_dict(state[name])
    except RuntimeError as err:  # shapes or names that are another agent's
        raise ValueError(f"agent checkpoint {where} does not fit the agent ({str(err).strip()[:160]})") from None
    if "log_ent_coef" in state:
        with torch.no_grad():
            model.log_ent_coef.copy_(state["log_ent_coef"])


def policy_key_snapshot(model: Any) -> dict[str, np.ndarray] | None:
    """The policy's RNG keys (SBX), captured at rollout end so a resume replays the next noise draw."""
    if not _is_sbx(model):
        return None
    return {"policy.key": np.asarray(model.policy.key), "policy.noise_key": np.asarray(model.policy.noise_key)}


# --- the agent's loop state: the only place the runtime reads or writes SB3's private attributes ---------


def last_obs(agent: Any) -> np.ndarray:
    """The observations the agent acts on next (SB3's ``_last_obs``), float32[n_envs, obs_dim]."""
    return np.asarray(agent._last_obs, dtype=np.float32)


def loop_state(agent: Any) -> dict[str, Any]:
    """Counters and episode statistics of the agent's training loop, JSON-ready (for a checkpoint)."""
    return {
        "n_updates": int(agent._n_updates),
        "episode_num": int(agent._episode_num),
        "action_space_rng": agent.action_space.np_random.bit_generator.state,
        "last_episode_starts": np.asarray(agent._last_episode_starts).tolist(),
        "ep_info_buffer": list(agent.ep_info_buffer or []),
        "ep_success_buffer": [float(x) for x in (agent.ep_success_buffer or [])],
    }


def set_loop_state(agent: Any, state: dict[str, Any], step: int, obs: np.ndarray) -> None:
    """Inverse of `loop_state`: the loop continues at ``step`` from observations ``obs`` [n_envs, obs_dim]."""
    from collections import deque

    agent._last_obs = np.asarray(obs).astype(agent.observation_space.dtype)
    agent._last_episode_starts = np.asarray(state["last_episode_starts"], dtype=bool)
    agent.num_timesteps = int(step)
    agent._n_updates = int(state["n_updates"])
    agent._episode_num = int(state["episode_num"])
    agent.action_space.np_random.bit_generator.state = state["action_space_rng"]
    agent.ep_info_buffer = deque(state["ep_info_buffer"], maxlen=agent._stats_window_size)
    agent.ep_success_buffer = deque(state["ep_success_buffer"], maxlen=agent._stats_window_size)

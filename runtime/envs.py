"""The training/evaluation env wrapper: episode records for methods, and exact snapshots for resume.

`TrackedEnv` records each episode (observations, task rewards, success flags and, when asked, the
MuJoCo states and the scene needed to re-render it) and can snapshot itself mid-episode as (RNG states before the
last reset, actions since): restoring resets with those RNG states and replays the actions, which
MuJoCo's determinism turns into the same state, whatever the env keeps internally.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from core.rendering import Scene, capture_scene, capture_state


def _chain(env: Any) -> list[Any]:
    out = [env]
    while hasattr(out[-1], "env"):
        out.append(out[-1].env)
    return out


def rng_states(env: Any) -> list[dict[str, Any] | None]:
    """Bit-generator states of every seeded generator along a wrapper chain (JSON-ready)."""
    states: list[dict[str, Any] | None] = []
    for layer in _chain(env):
        gen = vars(layer).get("_np_random")
        states.append(dict(gen.bit_generator.state) if isinstance(gen, np.random.Generator) else None)
    return states


def set_rng_states(env: Any, states: list[dict[str, Any] | None]) -> None:
    layers = _chain(env)
    if len(layers) != len(states):
        raise ValueError(f"env snapshot has {len(states)} wrapper layers, this env has {len(layers)}")
    for layer, state in zip(layers, states, strict=True):
        if state is None:
            continue
        gen = vars(layer).get("_np_random")
        if not isinstance(gen, np.random.Generator):
            gen = np.random.Generator(getattr(np.random, state["bit_generator"])())
            layer._np_random = gen
        gen.bit_generator.state = state


class SuccessReward(gym.Wrapper):
    """Sparse task reward: ``info["success"]`` (MetaWorld's 0/1 flag) replaces the dense reward."""

    def step(self, action: Any) -> Any:
        obs, _, terminated, truncated, info = self.env.step(action)
        return obs, float(info.get("success", 0.0)), terminated, truncated, info


class TrackedEnv(gym.Wrapper):
    """Records episodes (``info["episode_record"]`` at the last step) and supports exact snapshots.

    With ``record_physics`` a record carries the physics state of every step and the episode's scene
    (`core.rendering.capture_scene` after its reset), plain arrays that survive the vector env's copy of infos."""

    def __init__(self, env: gym.Env, *, record_physics: bool = False,
                 handles: Callable[[Any], tuple[Any, Any]] | None = None) -> None:
        super().__init__(env)
        self.record_physics = record_physics
        self._handles = handles
        self._reset_rng: list[dict[str, Any] | None] = rng_states(env)
        self._reset_seed: int | None = None
        self._actions: list[np.ndarray] = []
        self._clear()

    def _clear(self) -> None:
        self._obs: list[np.ndarray] = []
        self._rew: list[float] = []
        self._succ: list[float] = []
        self._phys: list[np.ndarray] = []
        self._scene: Scene | None = None
        self._last_obs: np.ndarray | None = None

    def _capture(self) -> None:
        if self.record_physics and self._handles is not None:
            model, data = self._handles(self.env)
            self._phys.append(capture_state(model, data))

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        self._reset_rng = rng_states(self.env)
        self._reset_seed = seed
        self._actions = []
        self._clear()
        obs, info = self.env.reset(seed=seed, options=options)
        self._last_obs = np.asarray(obs, dtype=np.float32)
        if self.record_physics and self._handles is not None:  # what this reset wrote into the model
            self._scene = capture_scene(self._handles(self.env)[0])
        self._capture()
        return obs, info

    def step(self, action: Any) -> Any:
        action = np.array(action, copy=True)
        self._actions.append(action)
        obs, reward, terminated, truncated, info = self.env.step(action)
        assert self._last_obs is not None, "step() before reset()"
        self._obs.append(self._last_obs)
        self._rew.append(float(reward))
        self._succ.append(float(info.get("success", 0.0)))
        self._last_obs = np.asarray(obs, dtype=np.float32)
        if terminated or truncated:
            info = dict(info)
            info["episode_record"] = {
                "observations": np.stack(self._obs),
                "task_rewards": np.asarray(self._rew, dtype=np.float32),
                "successes": np.asarray(self._succ, dtype=np.float32),
                "physics": np.stack(self._phys[: len(self._obs)]) if self._phys else None,
                "scene": self._scene,
            }
        else:
            self._capture()
        return obs, reward, terminated, truncated, info

    def snapshot(self) -> dict[str, Any]:
        """(RNG states before the current episode's reset, its reset seed, the actions since)."""
        acts = np.stack(self._actions) if self._actions else np.zeros((0, *(self.action_space.shape or ())), np.float32)
        return {"rng": self._reset_rng, "seed": self._reset_seed, "actions": acts}

    def restore(self, snap: dict[str, Any]) -> np.ndarray:
        """Bring the env to the snapshot's state (reset + replay); return the current observation."""
        set_rng_states(self.env, snap["rng"])
        obs, _ = self.reset(seed=snap.get("seed"))
        for a in snap["actions"]:
            obs, _, terminated, truncated, _ = self.step(a)
            if terminated or truncated:
                raise RuntimeError("env snapshot replay ended an episode early: the env is not deterministic")
        return np.asarray(obs)

"""Pixel-conditioned observations (``obs.visual=<encoder>[:view]``): the agent sees concat(state, encoder(frame)).

Every env step, each env's current instant is rendered offscreen from one view of the task's camera rig and a
frozen image encoder embeds the frames of all envs in one batch; the embedding is appended to the state
vector. Layout of an observation: ``[0, state_dim)`` the task's state (``TaskSpec.obs_dim``), then
``embed_dim`` encoder features.

Who sees what: the agent (actor, critics, replay buffer) sees the whole observation; reward models see the
state part only. Episode records (what reward methods learn from) come from `runtime.envs.TrackedEnv`, which
sits inside the visual layer and records states, and `runtime.shaping.Shaping` cuts the state part out of
every batch it scores (online rewards, relabels, sample-time rewards), as does the evaluation's r_VLM. This is
the MVR paper's pixel study ("MVR reuses the multi-view reward pipeline without extra tuning"): the reward
pipeline is the state-based one, unchanged.

Pieces: `FrameSource` (a per-env gym wrapper below `TrackedEnv`: renders the env's current instant from its
own model, and the final instant of an episode into ``info["terminal_frame"]`` before the vector env resets
it), `VisualVecEnv` (an SB3 VecEnv wrapper: batches the frames, encodes, concatenates, fixes
``terminal_observation``), `VisualEnv` (the same for the single evaluation env) and `VisualObservations` (the
encoder, view and sizes one run's envs share).

Frames are rendered from a copy of the live physics state (``mj_setState`` + ``mj_forward`` on the renderer's
own ``MjData``) and of the live scene (`capture_scene` of the env's model: MetaWorld moves bodies in the model at
reset) on the renderer's own copy of the env's ``MjModel``, so rendering never changes a rollout.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnvWrapper

from core.rendering import CameraRig, SceneRenderer, capture_scene, capture_state
from runtime.config import ObsConfig
from runtime.envs import TrackedEnv
from tasks.base import TaskSpec
from vlm.encoders import make_encoder
from vlm.encoders.base import ImageEncoder

TERMINAL_FRAME = "terminal_frame"
"""The info key of the frame of the instant an episode ended in (popped by the visual layer)."""


class FrameSource(gym.Wrapper):
    """Renders the wrapped env's current instant from one rig view (lazily; its own renderer and MjData)."""

    def __init__(self, env: gym.Env, handles: Callable[[Any], tuple[Any, Any]], rig: CameraRig, view: str,
                 width: int, height: int, visual: str = "fast") -> None:
        super().__init__(env)
        rig.get(view)  # an unknown view fails here, naming the rig's views
        self._handles, self.rig, self.view = handles, rig, view
        self.width, self.height, self.visual = width, height, visual
        self._renderer: SceneRenderer | None = None
        self.frames_rendered = 0

    def frame(self) -> np.ndarray:
        """uint8[H, W, 3] of the env's current physics state from ``view``."""
        model, data = self._handles(self.env)
        if self._renderer is None or self._renderer.source_model is not model:
            if self._renderer is not None:
                self._renderer.close()
            self._renderer = SceneRenderer(model, self.rig, self.width, self.height, self.visual)
        self._renderer.set_scene(capture_scene(model))  # the live scene (MetaWorld moves bodies at reset)
        self._renderer.set_state(capture_state(model, data))
        self.frames_rendered += 1
        return self._renderer.render(self.view)

    def step(self, action: Any) -> Any:
        obs, reward, terminated, truncated, info = self.env.step(action)
        if terminated or truncated:  # the vector env resets right after: this instant is gone then
            info = {**info, TERMINAL_FRAME: self.frame()}
        return obs, reward, terminated, truncated, info

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()


def frame_source(env: Any) -> FrameSource:
    """The `FrameSource` layer of a wrapped env."""
    layer = env
    while not isinstance(layer, FrameSource):
        if not hasattr(layer, "env"):
            raise TypeError(f"{type(env).__name__} has no FrameSource layer: build it with VisualObservations.wrap")
        layer = layer.env
    return layer


class VisualObservations:
    """What one run's envs share: the frozen encoder, the view, the frame size and the observation layout."""

    def __init__(self, cfg: ObsConfig, task: TaskSpec, render_visual: str = "fast",
                 encoder: ImageEncoder | None = None) -> None:
        self.encoder = encoder if encoder is not None else make_encoder(cfg.encoder, device=cfg.device,
                                                                       weights=cfg.weights)
        self.task, self.spec = task, cfg.visual
        self.view = cfg.view or task.camera_rig.observation_view()
        task.camera_rig.get(self.view)
        self.width, self.height, self.render_visual = cfg.width, cfg.height, render_visual
        self.state_dim, self.embed_dim = int(task.obs_dim), int(self.encoder.embed_dim)

    @property
    def width_total(self) -> int:
        """Observation width: state + embedding."""
        return self.state_dim + self.embed_dim

    def wrap(self, env: gym.Env) -> FrameSource:
        """``env`` with a `FrameSource` for this run's view (the layer below `TrackedEnv`)."""
        return FrameSource(env, self.task.handles, self.task.camera_rig, self.view, self.width, self.height,
                           self.render_visual)

    def embed(self, frames: list[np.ndarray]) -> np.ndarray:
        """float32[len(frames), embed_dim]: all frames in one encoder batch."""
        if not frames:
            return np.zeros((0, self.embed_dim), np.float32)
        out = np.asarray(self.encoder.encode(np.stack(frames)), np.float32)
        if out.shape != (len(frames), self.embed_dim):
            raise RuntimeError(f"encoder {self.encoder.name} returned {out.shape}, expected "
                               f"({len(frames)}, {self.embed_dim})")
        return out

    def concat(self, states: np.ndarray, emb: np.ndarray) -> np.ndarray:
        """concat(state, embedding) along the last axis, float32."""
        states = np.asarray(states, np.float32)
        if states.shape[-1] != self.state_dim:
            raise ValueError(f"states have width {states.shape[-1]}, the task's state is {self.state_dim} wide")
        return np.concatenate([states, emb.reshape(*states.shape[:-1], self.embed_dim)], axis=-1)

    def space(self) -> spaces.Box:
        return spaces.Box(-np.inf, np.inf, (self.width_total,), np.float32)

    def vec_env(self, venv: DummyVecEnv) -> VisualVecEnv:
        return VisualVecEnv(venv, self)

    def single_env(self, env: TrackedEnv) -> VisualEnv:
        return VisualEnv(env, self)

    def info(self) -> dict[str, Any]:
        """meta.json's ``observation.visual`` entry."""
        return {**self.encoder.info(), "spec": self.spec, "view": self.view, "frame": [self.height, self.width],
                "render_visual": self.render_visual}


def observation_meta(task: TaskSpec, visual: VisualObservations | None) -> dict[str, Any]:
    """meta.json's ``observation`` entry: widths, the visual part and what reward models see."""
    state = int(task.obs_dim)
    return {"width": visual.width_total if visual else state, "state_width": state,
            "visual": visual.info() if visual else None,
            "reward_input": f"state: observation[:{state}]"}


class VisualVecEnv(VecEnvWrapper):
    """A DummyVecEnv whose observations are concat(state, embedding), frames of all envs encoded in one batch."""

    def __init__(self, venv: DummyVecEnv, visual: VisualObservations) -> None:
        super().__init__(venv, observation_space=visual.space())
        self.visual = visual
        self.sources = [frame_source(e) for e in venv.envs]

    def observe(self, states: np.ndarray) -> np.ndarray:
        """Full observations of every env's current instant, given their states [n_envs, state_dim].

        One batch of all n_envs frames, at every step and after a resume alike: an encoder's float results may
        depend on the batch size, and a resumed run must see exactly the observations of an uninterrupted one.
        """
        return self.visual.concat(states, self.visual.embed([s.frame() for s in self.sources]))

    def reset(self) -> np.ndarray:
        return self.observe(np.asarray(self.venv.reset()))

    def step_wait(self) -> Any:
        obs, rewards, dones, infos = self.venv.step_wait()
        ended = [i for i, d in enumerate(dones) if d]
        if ended:  # final instants in a batch of their own: the current frames' batch is always the same n_envs
            emb = self.visual.embed([infos[i].pop(TERMINAL_FRAME) for i in ended])
            for j, i in enumerate(ended):
                infos[i]["terminal_observation"] = self.visual.concat(infos[i]["terminal_observation"], emb[j])
        return self.observe(np.asarray(obs)), rewards, dones, infos


class VisualEnv(gym.Wrapper):
    """The single evaluation env with visual observations (a `TrackedEnv` with a `FrameSource` inside)."""

    env: TrackedEnv

    def __init__(self, env: TrackedEnv, visual: VisualObservations) -> None:
        super().__init__(env)
        self.visual, self.source = visual, frame_source(env)
        self.observation_space = visual.space()

    def _full(self, obs: Any, frame: np.ndarray | None = None) -> np.ndarray:
        frame = self.source.frame() if frame is None else frame
        return self.visual.concat(np.asarray(obs), self.visual.embed([frame])[0])

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        obs, info = self.env.reset(seed=seed, options=options)
        return self._full(obs), info

    def step(self, action: Any) -> Any:
        obs, reward, terminated, truncated, info = self.env.step(action)
        frame = info.pop(TERMINAL_FRAME, None) if isinstance(info, dict) else None
        return self._full(obs, frame), reward, terminated, truncated, info

    def snapshot(self) -> dict[str, Any]:
        return self.env.snapshot()

    def restore(self, snap: dict[str, Any]) -> np.ndarray:
        return self._full(self.env.restore(snap))


def build_visual(cfg: ObsConfig, task: TaskSpec, render_visual: str = "fast") -> VisualObservations | None:
    """The run's visual observations, or None when ``obs.visual`` is empty (state observations)."""
    return VisualObservations(cfg, task, render_visual) if cfg.visual else None

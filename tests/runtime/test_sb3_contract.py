"""The SB3/SBX contract: every private attribute and behaviour `runtime.agents.LIBRARY_INTERNALS` lists holds for the
installed library versions, so an upgrade that renames or changes one fails here instead of silently in results.

Each entry's ``names`` are checked on agents built the harness's way (SBX TQC/SAC, SB3 SAC, sb3-contrib TQC on
Pendulum, tiny networks), on the library's part of them: a method the harness overrides in its subclasses
(runtime/agents/overrides.py) must exist in the library with the entry's ``signature``, and its behaviour check shows
that the library's loop calls it. Each entry with a ``behaviour`` has its own check in `BEHAVIOURS`. The last tests
show the contract failing when an internal is renamed or changed (monkeypatched).
"""

from __future__ import annotations

import tomllib
from collections.abc import Callable
from importlib.metadata import version
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from flax.training.train_state import TrainState
from gymnasium import spaces
from packaging.requirements import Requirement
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import DummyVecEnv

from runtime.agents import LIBRARY_INTERNALS, LibraryInternal, agent_state_bytes, build_agent, load_agent_state_bytes
from runtime.config import resolve_config

SMALL = {"agent.net_arch": "16", "agent.critic_net_arch": "16,16", "agent.batch_size": 16, "agent.buffer_size": 512,
         "env.n_envs": 2, "agent.learning_starts": 10_000}
"""Tiny agents that stay in their random warm-up while `learn` runs (no update is compiled there)."""
PINNED = ("sbx-rl", "stable-baselines3", "sb3-contrib")


def _agent(name: str, backend: str = "sbx", seed: int = 0) -> Any:
    cfg = resolve_config({"agent.name": name, "agent.backend": backend, **SMALL}).agent
    env = DummyVecEnv([lambda: gym.make("Pendulum-v1") for _ in range(2)])
    return build_agent(cfg, env, seed=seed, total_steps=1000, n_envs=2)


def missing_names(entry: LibraryInternal, objects: dict[str, Any]) -> list[str]:
    """What of ``entry`` the built ``objects`` lack: its owner class, or ``Class.name`` per missing name (Class: the
    library class under the harness's subclass), ``Class.name (signature ...)`` per overridden method changed."""
    try:
        cls = entry.owner_class()
    except (ImportError, AttributeError) as err:
        return [f"{entry.owner} ({err})"]
    carriers = [obj for obj in objects.values() if isinstance(obj, cls)]
    if not carriers:
        return [f"no built object is a {entry.owner}"]
    return sorted({m for obj in carriers for m in entry.missing(obj)})


@pytest.fixture(scope="module")
def built() -> dict[str, Any]:
    """One agent per backend and algorithm the harness builds after a short `learn` (warm-up only), their policies
    and replay buffers, and a sampled batch."""
    models = {"sbx_tqc": _agent("tqc"), "sbx_sac": _agent("sac"), "sb3_tqc": _agent("tqc", "sb3"),
              "sb3_sac": _agent("sac", "sb3")}
    objects: dict[str, Any] = dict(models)
    for key, model in models.items():
        model.learn(total_timesteps=32)
        objects[f"{key}.policy"], objects[f"{key}.replay_buffer"] = model.policy, model.replay_buffer
    objects["samples"] = models["sbx_tqc"].replay_buffer.sample(4)
    return objects


# ------------------------------------------------------------------------------------ the list itself


def test_the_list_is_well_formed() -> None:
    keys = [e.key for e in LIBRARY_INTERNALS]
    assert len(keys) == len(set(keys)) and all(e.names and e.use for e in LIBRARY_INTERNALS)
    with_behaviour = {e.key for e in LIBRARY_INTERNALS if e.behaviour}
    assert with_behaviour == set(BEHAVIOURS), "every listed behaviour needs a check here, and every check an entry"


def test_installed_versions_are_the_pinned_ones() -> None:
    """The contract was checked on the pinned versions: an installed version outside the pins is not covered."""
    deps = tomllib.loads((Path(__file__).resolve().parents[2] / "pyproject.toml").read_text())["project"]
    reqs = {Requirement(r).name: Requirement(r) for r in deps["dependencies"]}
    for dist in PINNED:
        req = reqs[dist]
        assert req.specifier and any(s.operator in ("<", "<=", "==", "~=") for s in req.specifier), (
            f"{dist} has no upper bound in pyproject.toml")
        assert req.specifier.contains(version(dist)), f"{dist} {version(dist)} is outside the pin {req}"


@pytest.mark.parametrize("entry", LIBRARY_INTERNALS, ids=lambda e: e.key)
def test_names_exist(entry: LibraryInternal, built: dict[str, Any]) -> None:
    assert missing_names(entry, built) == [], f"{entry.key}: {entry.use}"


# ------------------------------------------------------------------------------------ the behaviours


def check_buffer_storage(built: dict[str, Any]) -> None:
    buf = ReplayBuffer(12, spaces.Box(-1, 1, (5,)), spaces.Box(-1, 1, (2,)), n_envs=4)
    assert buf.buffer_size == 3 and buf.observations.shape == (3, 4, 5) and buf.actions.shape == (3, 4, 2)
    assert buf.rewards.shape == buf.dones.shape == buf.timeouts.shape == (3, 4)
    rows = []
    for i in range(4):
        rows.append(buf.pos)
        obs = np.full((4, 5), i, np.float32)
        buf.add(obs, obs + 0.5, np.zeros((4, 2)), np.full(4, i), np.zeros(4), [{}] * 4)
    assert rows == [0, 1, 2, 0] and buf.full and buf.pos == 1
    assert buf.observations[0, 0, 0] == 3 and buf.next_observations[1, 0, 0] == 1.5 and buf.rewards[2, 3] == 2


def check_buffer_get_samples(built: dict[str, Any]) -> None:
    buf = ReplayBuffer(24, spaces.Box(-1e6, 1e6, (1,)), spaces.Box(-1, 1, (1,)), n_envs=3)
    for row in range(8):
        obs = np.array([[10 * row + env] for env in range(3)], np.float32)
        buf.add(obs, obs, np.zeros((3, 1)), np.zeros(3), np.zeros(3), [{}] * 3)
    inds = np.array([0, 5, 7, 2, 2, 6])
    state = np.random.get_state()
    try:
        np.random.seed(123)
        samples = ReplayBuffer._get_samples(buf, inds)
        np.random.seed(123)
        env_inds = np.random.randint(0, high=3, size=(len(inds),))
    finally:
        np.random.set_state(state)
    got = samples.observations.numpy().reshape(-1)
    assert np.array_equal(got, 10 * inds + env_inds), "SB3's env column is no longer its first global-RNG draw"


class _Probe(BaseCallback):
    """Records the actions each step used and overwrites the step's rewards in place."""

    def __init__(self) -> None:
        super().__init__()
        self.actions: list[np.ndarray] = []

    def _on_step(self) -> bool:
        self.actions.append(np.array(self.locals["actions"]))
        self.locals["rewards"][:] = 7.0
        return True


def _probe_learn(model: Any, steps: int = 16) -> tuple[_Probe, list[Any]]:
    """``learn`` with `_Probe` and the harness's ``_sample_action`` override asking an ``action_hook`` that records
    its calls and returns constant actions."""
    calls: list[Any] = []
    n = model.n_envs

    def hook(obs: np.ndarray, actions: np.ndarray, buffer_actions: np.ndarray) -> tuple[Any, Any]:
        calls.append((obs.shape, actions.shape, buffer_actions.shape))
        return np.full((n, 1), 0.25, np.float32), np.full((n, 1), -0.5, np.float32)

    model.action_hook = hook
    probe = _Probe()
    pos = model.replay_buffer.pos
    try:
        model.learn(total_timesteps=steps * n, callback=probe, reset_num_timesteps=False)
    finally:
        del model.action_hook  # back to the class's None
    assert calls == [((n, 3), (n, 1), (n, 1))] * steps, "the loop did not call _sample_action once per vector step"
    return probe, [model.replay_buffer, pos]


def check_loop_sample_action(built: dict[str, Any]) -> None:
    for key in ("sbx_tqc", "sb3_sac"):
        model = built[key]
        probe, (buf, pos) = _probe_learn(model)
        assert len(probe.actions) == 16 and all(np.all(a == 0.25) for a in probe.actions), key
        assert np.all(buf.actions[pos:pos + 16] == -0.5), f"{key}: the buffer stores the second action of the pair"


def check_loop_rewards_in_place(built: dict[str, Any]) -> None:
    for key in ("sbx_sac", "sb3_tqc"):
        model = built[key]
        _, (buf, pos) = _probe_learn(model)
        assert np.all(buf.rewards[pos:pos + 16] == 7.0), f"{key}: shaping callback.locals['rewards'] is not stored"


class _ZeroNorm:
    """An ``obs_norm`` for `HarnessPolicy._predict` that records its calls and maps every observation to zeros."""

    def __init__(self) -> None:
        self.seen: list[int] = []

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        self.seen.append(len(obs))
        return np.zeros_like(obs)


def check_sbx_predict(built: dict[str, Any]) -> None:
    model = built["sbx_tqc"]
    obs = np.random.default_rng(0).normal(size=(3, 3)).astype(np.float32)
    zeros, _ = model.predict(np.zeros_like(obs), deterministic=True)
    assert not np.array_equal(model.predict(obs, deterministic=True)[0], zeros)
    norm = _ZeroNorm()
    model.policy.obs_norm = norm
    try:
        action, _ = model.predict(obs, deterministic=True)
    finally:
        del model.policy.obs_norm  # back to the class's None
    assert norm.seen == [3], "predict did not call _predict once with the batch"
    assert np.array_equal(action, zeros), "predict does not act on what _predict was given"


def _nested_train_states(obj: Any, depth: int = 0) -> int:
    """TrainStates inside containers (not plain attributes), which a scan of vars() would miss."""
    if depth > 3:
        return 0
    if isinstance(obj, dict):
        values = list(obj.values())
    elif isinstance(obj, (list, tuple)) and not isinstance(obj, TrainState):
        values = list(obj)
    else:
        return 0
    return sum(isinstance(v, TrainState) + _nested_train_states(v, depth + 1) for v in values)


def check_sbx_train_states(built: dict[str, Any]) -> None:
    critics = {"sbx_tqc": {"qf1_state", "qf2_state"}, "sbx_sac": {"qf_state"}}
    for key, names in critics.items():
        policy = built[key].policy
        found = {k for k, v in vars(policy).items() if isinstance(v, TrainState)}
        assert found == {"actor_state", *names}, (key, found)
        assert sum(_nested_train_states(v) for v in vars(policy).values()) == 0, f"{key}: a TrainState is nested"
    obs = np.random.default_rng(0).normal(size=(5, 3)).astype(np.float32)
    a, b = _agent("tqc", seed=1), _agent("tqc", seed=2)
    assert not np.allclose(a.predict(obs, deterministic=True)[0], b.predict(obs, deterministic=True)[0])
    load_agent_state_bytes(b, agent_state_bytes(a))  # restores by setattr of each TrainState found
    assert np.array_equal(a.predict(obs, deterministic=True)[0], b.predict(obs, deterministic=True)[0])


def check_sbx_model(built: dict[str, Any]) -> None:
    model = built["sbx_sac"]
    buf = model.replay_buffer
    sizes: list[int] = []

    def sample(batch_size: int, env: Any = None) -> Any:
        sizes.append(batch_size)
        return type(buf).sample(buf, batch_size, env)

    buf.sample = sample
    try:
        model.train(gradient_steps=2, batch_size=8)
    finally:
        del buf.sample
    assert sizes and sum(sizes) == 16, sizes


def check_torch_save_params(built: dict[str, Any]) -> None:
    for key in ("sb3_tqc", "sb3_sac"):
        model = built[key]
        for name in model._get_torch_save_params()[0]:
            obj = model
            for part in name.split("."):
                obj = getattr(obj, part)
            assert callable(obj.state_dict) and callable(obj.load_state_dict), (key, name)


BEHAVIOURS: dict[str, Callable[[dict[str, Any]], None]] = {
    "buffer.storage": check_buffer_storage, "buffer.get_samples": check_buffer_get_samples,
    "loop.sample_action": check_loop_sample_action, "loop.rewards_in_place": check_loop_rewards_in_place,
    "sbx.predict": check_sbx_predict, "sbx.train_states": check_sbx_train_states, "sbx.model": check_sbx_model,
    "torch.save_params": check_torch_save_params,
}


@pytest.mark.parametrize("key", sorted(BEHAVIOURS))
def test_behaviour_holds(key: str, built: dict[str, Any]) -> None:
    BEHAVIOURS[key](built)


# ------------------------------------------------------------------------- the contract fails when it should


def test_a_renamed_internal_fails_the_contract(monkeypatch: pytest.MonkeyPatch, built: dict[str, Any]) -> None:
    entry = next(e for e in LIBRARY_INTERNALS if e.key == "loop.sample_action")
    assert missing_names(entry, built) == []
    original = OffPolicyAlgorithm._sample_action
    monkeypatch.delattr(OffPolicyAlgorithm, "_sample_action")  # as if SB3 renamed it ...
    monkeypatch.setattr(OffPolicyAlgorithm, "_sample_action_v2", original, raising=False)  # ... to this
    missing = missing_names(entry, built)
    assert "TQC._sample_action" in missing and "SAC._sample_action" in missing


def test_a_changed_signature_fails_the_contract(monkeypatch: pytest.MonkeyPatch, built: dict[str, Any]) -> None:
    """An overridden method whose library signature changes fails, though the harness's override still exists."""
    entry = next(e for e in LIBRARY_INTERNALS if e.key == "sbx.predict")
    from sbx.tqc.policies import TQCPolicy

    def _predict(self: Any, observation: np.ndarray, deterministic: bool = False, key: Any = None) -> Any:
        raise AssertionError("never called")

    monkeypatch.setattr(TQCPolicy, "_predict", _predict)
    missing = missing_names(entry, built)
    assert any(m.startswith("TQCPolicy._predict (signature") for m in missing), missing


def test_a_changed_behaviour_fails_the_contract(monkeypatch: pytest.MonkeyPatch, built: dict[str, Any]) -> None:
    original = ReplayBuffer._get_samples

    def draws_something_first(self: ReplayBuffer, batch_inds: np.ndarray, env: Any = None) -> Any:
        np.random.random()  # a library change that draws before the env column
        return original(self, batch_inds, env)

    monkeypatch.setattr(ReplayBuffer, "_get_samples", draws_something_first)
    with pytest.raises(AssertionError, match="first global-RNG draw"):
        check_buffer_get_samples(built)


def test_a_missing_owner_fails_the_contract(built: dict[str, Any]) -> None:
    gone = LibraryInternal("x", "stable_baselines3.common.buffers:RenamedBuffer", ("pos",), "nothing")
    assert missing_names(gone, built)[0].startswith("stable_baselines3.common.buffers:RenamedBuffer")

"""The builds of `harness doctor`: what a default run builds first (a tiny SBX agent on JAX's default device, the
default suites' envs), timed, and `runtime.agents.LIBRARY_INTERNALS` checked on the agent."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from harness.doctor.facts import Facts, Probe
from harness.doctor.probes import short_error


def _timed(facts: Facts, what: str, fn: Callable[[], Any]) -> Any:
    """``fn()``, recorded in ``facts.probes`` with its time, or with its error (then None)."""
    t0 = time.perf_counter()
    try:
        out = fn()
    except Exception as err:
        facts.probes.append(Probe(what, error=short_error(err)))
        return None
    facts.probes.append(Probe(what, seconds=time.perf_counter() - t0))
    return out


def tiny_agent() -> Any:
    """An SBX TQC agent as a run builds it, at tiny sizes on two Pendulum envs, through its loop's warm-up."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv

    from runtime.agents import build_agent
    from runtime.config import resolve_config

    cfg = resolve_config({"agent.net_arch": "8", "agent.buffer_size": 256, "agent.batch_size": 8,
                          "env.n_envs": 2}).agent
    env = DummyVecEnv([lambda: gym.make("Pendulum-v1") for _ in range(2)])
    model = build_agent(cfg, env, seed=0, total_steps=1000, n_envs=2)
    model.learn(total_timesteps=16)  # the loop's warm-up: sets the internals the harness reads
    return model


def check_internals(objects: list[Any]) -> tuple[int, list[str]]:
    """(entries checked, ``Class.name`` missing) of `LIBRARY_INTERNALS` on ``objects`` (an agent and its parts);
    entries no object is an instance of are left to tests/runtime/test_sb3_contract.py."""
    from runtime.agents import LIBRARY_INTERNALS

    checked, missing = 0, []
    for entry in LIBRARY_INTERNALS:
        try:
            cls = entry.owner_class()
        except (ImportError, AttributeError):
            missing.append(f"{entry.owner} (gone)")
            continue
        carriers = [o for o in objects if isinstance(o, cls)]
        if carriers:
            checked += 1
            missing += sorted({m for o in carriers for m in entry.missing(o)})
    return checked, missing


def probe_runs(facts: Facts) -> None:
    """Build what a default run builds first: the SBX agent (on JAX's default device) and the suites' envs."""
    if facts.jax.error is None:
        model = _timed(facts, "SBX TQC agent", tiny_agent)
        if model is not None:
            facts.internals_checked, facts.internals_missing = check_internals(
                [model, model.policy, model.replay_buffer])

    import tasks
    from runtime.config import RunConfig

    def env(spec: tasks.TaskSpec) -> Callable[[], None]:
        def build() -> None:
            e = spec.configured().make_env(0)
            e.reset(seed=0)
            e.close()

        return build

    for suite in tasks.SUITES.names():  # a default run's task, else the suite's first
        name = RunConfig.task if suite == RunConfig.suite else tasks.suite_tasks(suite)[0].name
        _timed(facts, f"env {suite}/{name}", env(tasks.get_task(suite, name)))

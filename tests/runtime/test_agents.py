"""The agents of ``agent.name``: published presets, validation, the SBX model each builds, SimBa's RSNorm, checkpoint
round trips, the relay agent's section and ``harness list agents``."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import optax
import pytest
import sbx
from sbx.common.policies import BaseJaxPolicy
from sbx.crossq.policies import CrossQPolicy, SimbaCrossQPolicy
from sbx.sac.policies import SACPolicy, SimbaSACPolicy
from sbx.tqc.policies import SimbaTQCPolicy, TQCPolicy
from stable_baselines3.common.vec_env import DummyVecEnv

from runtime.agent_kinds import agent_names
from runtime.agents import (
    AGENTS,
    AgentKind,
    HarnessAgent,
    HarnessPolicy,
    ObsNormalizer,
    ShapedReplayBuffer,
    agent_state_bytes,
    build_agent,
    library_class,
    load_agent_state_bytes,
    relay_config,
)
from runtime.config import AGENT_NAMES, AGENT_PRESETS, AgentConfig, ConfigError, resolve_config

BUILT = {"tqc": (sbx.TQC, TQCPolicy), "sac": (sbx.SAC, SACPolicy), "simba-tqc": (sbx.TQC, SimbaTQCPolicy),
         "simba-sac": (sbx.SAC, SimbaSACPolicy), "crossq": (sbx.CrossQ, CrossQPolicy),
         "simba-crossq": (sbx.CrossQ, SimbaCrossQPolicy)}
SMALL = {"agent.net_arch": "16", "agent.critic_net_arch": "16,16", "agent.batch_size": 32, "agent.buffer_size": 4000}


def agent_cfg(name: str, **sets: object) -> AgentConfig:
    """``agent.name=name`` resolved as ``harness run`` resolves it (preset, then ``sets``), two envs."""
    return resolve_config({"agent.name": name, "env.n_envs": 2, **SMALL, **sets}).agent


def pendulum(n: int = 2) -> DummyVecEnv:
    return DummyVecEnv([lambda: gym.make("Pendulum-v1") for _ in range(n)])


# --------------------------------------------------------------------------------- presets and validation

def test_presets_are_the_published_settings_and_tqc_sac_keep_the_papers():
    simba = resolve_config({"agent.name": "simba-sac"}).agent
    assert (simba.learning_rate_start, simba.learning_rate_end, simba.weight_decay, simba.net_arch,
            simba.critic_net_arch, simba.tau, simba.ent_coef, simba.target_entropy_scale, simba.gradient_steps,
            simba.train_every, simba.learning_starts, simba.normalize_obs, simba.use_sde, simba.batch_size) == (
        1e-4, 1e-4, 1e-2, (128,), (512, 512), 0.005, "auto_0.01", 0.5, 32, 16, 5000, True, False, 256)
    assert dataclasses.replace(resolve_config({"agent.name": "simba-tqc"}).agent, name="simba-sac") == simba
    crossq = resolve_config({"agent.name": "crossq"}).agent
    assert (crossq.learning_rate_start, crossq.learning_rate_end, crossq.adam_beta1, crossq.policy_delay,
            crossq.net_arch, crossq.critic_net_arch, crossq.learning_starts, crossq.use_sde, crossq.gradient_steps,
            crossq.weight_decay, crossq.normalize_obs) == (1e-3, 1e-3, 0.5, 3, (256, 256), (2048, 2048), 5000,
                                                          False, 16, 0.0, False)
    simba_crossq = resolve_config({"agent.name": "simba-crossq"}).agent
    assert (simba_crossq.net_arch, simba_crossq.critic_net_arch, simba_crossq.weight_decay,
            simba_crossq.policy_delay, simba_crossq.adam_beta1) == ((128,), (512, 512), 1e-2, 3, 0.5)
    for name in ("tqc", "sac"):
        assert dataclasses.replace(resolve_config({"agent.name": name}).agent, name="tqc") == AgentConfig()
    assert set(AGENT_PRESETS) | {"tqc", "sac"} == set(AGENT_NAMES) == set(AGENTS.names()) - {"ppo"}


def test_set_file_and_budget_override_a_preset(tmp_path):
    cfg = resolve_config({"agent.name": "simba-sac", "agent.weight_decay": 0.1, "budget": "smoke"})
    assert cfg.agent.weight_decay == 0.1 and cfg.agent.learning_starts == 1000  # smoke's, after the preset
    assert cfg.agent.learning_rate_start == 1e-4 and cfg.env.n_envs == 8  # the harness around it stays the paper's
    path = tmp_path / "run.toml"
    path.write_text('[agent]\nname = "crossq"\npolicy_delay = 2\n')
    from_file = resolve_config(config_file=path)
    assert (from_file.agent.name, from_file.agent.policy_delay, from_file.agent.adam_beta1) == ("crossq", 2, 0.5)


@pytest.mark.parametrize("sets, message", [
    ({"agent.name": "simba-sac", "agent.backend": "sb3"}, "agent.name=simba-sac needs agent.backend=sbx"),
    ({"agent.name": "crossq", "agent.learning_rate_end": 1e-4}, "agent.name=crossq keeps a constant learning rate"),
    ({"agent.weight_decay": -0.1}, "agent.weight_decay must be in [0.0, 1.0], got -0.1"),
    ({"agent.adam_beta1": 1.0}, "agent.adam_beta1 must be in [0, 1), got 1.0"),
    ({"agent.policy_delay": 0}, "agent.policy_delay must be"),
    ({"agent.critic_net_arch": "0,4"}, "agent.critic_net_arch must be positive layer widths"),
    ({"agent.target_entropy_scale": 0}, "agent.target_entropy_scale must be in (0.0, 10.0], got 0.0"),
    ({"agent.backend": "sb3", "agent.normalize_obs": True}, "agent.normalize_obs=true needs agent.backend=sbx"),
    ({"agent.backend": "sb3", "agent.policy_delay": 2}, "agent.policy_delay=2 needs agent.backend=sbx"),
    ({"agent.name": "simba"}, "agent.name='simba' is not valid; choose one of: tqc, sac, simba-tqc, simba-sac"),
])
def test_bad_agent_values_fail_with_one_line(sets, message):
    with pytest.raises(ConfigError) as err:
        resolve_config(sets)
    assert message in str(err.value) and "\n" not in str(err.value)


# --------------------------------------------------------------------------------- the built models

@pytest.mark.parametrize("name", list(BUILT))
def test_build_agent_makes_the_sbx_class_and_policy_with_the_configured_values(name):
    cfg = agent_cfg(name)
    model = build_agent(cfg, pendulum(), seed=0, total_steps=1000, n_envs=2)
    algo, policy = BUILT[name]
    assert library_class(model) is algo and library_class(model.policy) is policy  # under the harness's subclasses
    assert isinstance(model, HarnessAgent) and isinstance(model.policy, HarnessPolicy)
    assert type(model).__bases__ == (HarnessAgent, algo) and type(model.policy).__bases__ == (HarnessPolicy, policy)
    assert model.policy.net_arch_pi == [16] and model.policy.net_arch_qf == [16, 16]
    assert (model.batch_size, model.gradient_steps, model.learning_starts, model.gamma, model.use_sde) == (
        32, cfg.gradient_steps, cfg.learning_starts, 0.99, cfg.use_sde)
    assert model.train_freq.frequency == 8 and model.policy_delay == cfg.policy_delay
    assert model.learning_rate(1.0) == cfg.learning_rate_start and model.learning_rate(0.0) == cfg.learning_rate_end
    assert model.target_entropy == pytest.approx(-cfg.target_entropy_scale * 1)  # Pendulum: one action dimension
    assert model.ent_coef_init == cfg.ent_coef
    assert isinstance(model.replay_buffer, ShapedReplayBuffer)
    if name != "crossq" and name != "simba-crossq":
        assert model.tau == cfg.tau
    if "tqc" in name:
        assert model.policy.n_quantiles == 50 and model.policy.top_quantiles_to_drop_per_net == 5
    if "crossq" in name:  # batch renorm in actor and critics: running statistics live beside the parameters
        assert model.policy.batch_norm and model.policy.batch_norm_actor
        assert "batch_stats" in vars(model.policy.qf_state) and model.policy.qf_state.batch_stats
    if name in ("tqc", "sac"):  # the paper's Adam: SBX's own default, untouched
        assert model.policy.optimizer_class is optax.adam and model.policy.optimizer_kwargs == {}
    else:
        wd = cfg.weight_decay
        assert model.policy.optimizer_class is (optax.adamw if wd else optax.adam)
        assert model.policy.optimizer_kwargs == ({"b1": cfg.adam_beta1, "weight_decay": wd} if wd
                                                 else {"b1": cfg.adam_beta1})
    if name.startswith("simba") and "crossq" not in name:  # inject_hyperparams: the values the optimiser uses
        hyper = model.policy.actor_state.opt_state.hyperparams
        assert float(hyper["weight_decay"]) == pytest.approx(0.01, rel=1e-6)
        assert float(hyper["learning_rate"]) == pytest.approx(1e-4, rel=1e-6)
    norm = getattr(model, "obs_norm", None)
    assert (norm is not None) == cfg.normalize_obs == (name in ("simba-tqc", "simba-sac"))
    assert model.replay_buffer.obs_norm is norm


def test_the_paper_agents_build_as_before_and_sb3_takes_adamw():
    cfg = agent_cfg("sac", **{"agent.critic_net_arch": ""})
    model = build_agent(cfg, pendulum(), seed=0, total_steps=1000, n_envs=2)
    assert model.policy.net_arch_pi == model.policy.net_arch_qf == [16] and model.target_entropy == -1.0
    import torch

    sb3 = build_agent(agent_cfg("sac", **{"agent.backend": "sb3", "agent.weight_decay": 0.01,
                                          "agent.adam_beta1": 0.5}), pendulum(), 0, 1000, 2)
    opt = sb3.policy.actor.optimizer
    assert type(opt) is torch.optim.AdamW and opt.defaults["weight_decay"] == 0.01 and opt.defaults["betas"] == (
        0.5, 0.999)


# --------------------------------------------------------------------------------- SimBa's RSNorm

def test_rsnorm_tracks_stored_states_normalises_batches_and_actions_and_keeps_raw_states_elsewhere():
    cfg = agent_cfg("simba-sac", **{"agent.learning_starts": 10_000})  # random actions only: nothing to compile
    model = build_agent(cfg, pendulum(), seed=0, total_steps=1000, n_envs=2)
    model.learn(192)  # 12 rollouts of 8 vector steps
    buf, norm = model.replay_buffer, model.obs_norm
    assert isinstance(norm, ObsNormalizer) and buf.pos == 96
    raw = buf.observations[:buf.pos].reshape(-1, 3).astype(np.float64)
    assert norm.count == pytest.approx(1e-4 + 192)
    np.testing.assert_allclose(norm.mean, raw.mean(0), rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(norm.var, raw.var(0), rtol=1e-4, atol=1e-7)
    normalised = norm.normalize(raw)
    np.testing.assert_allclose(normalised.mean(0), 0.0, atol=1e-4)
    np.testing.assert_allclose(normalised.std(0), 1.0, atol=1e-3)

    state = buf.rng.bit_generator.state
    batch = buf.sample(64)
    buf.rng.bit_generator.state = state
    plain = buf.sample_with(buf.rng, 64)  # the same transitions, raw
    np.testing.assert_array_equal(batch.observations.numpy(), norm.normalize(plain.observations.numpy()))
    np.testing.assert_array_equal(batch.next_observations.numpy(), norm.normalize(plain.next_observations.numpy()))
    np.testing.assert_array_equal(batch.rewards.numpy(), plain.rewards.numpy())
    assert not np.allclose(plain.observations.numpy(), batch.observations.numpy())

    seen = []
    buf.relabel(lambda obs, task, bonus: seen.append(obs.copy()) or obs[:, 0])  # eq. (8) sees raw states
    np.testing.assert_array_equal(np.concatenate(seen), buf.observations[:buf.pos].reshape(-1, 3))
    np.testing.assert_array_equal(buf.rewards[:buf.pos].reshape(-1), buf.observations[:buf.pos, :, 0].reshape(-1))

    obs = buf.observations[7]
    action, _ = model.predict(obs, deterministic=True)
    mean = np.asarray(BaseJaxPolicy.select_action(model.policy.actor_state, norm.normalize(obs)))
    np.testing.assert_allclose(action, model.policy.unscale_action(np.clip(mean, -1, 1)), rtol=1e-6)


def test_crossq_trains_on_the_relabeled_rewards_of_the_shaped_buffer():
    model = build_agent(agent_cfg("crossq", **{"agent.learning_starts": 10_000}), pendulum(), 0, 1000, 2)
    model.learn(64)
    buf = model.replay_buffer
    assert buf.relabel(lambda obs, task, bonus: np.full(len(obs), 5.0, np.float32)) == 64
    seen, sample = [], buf.sample
    buf.sample = lambda n, env=None: seen.append(sample(n, env)) or seen[-1]
    before = np.asarray(model.policy.qf_state.params["VmapCritic_0"]["Dense_0"]["kernel"]).copy()
    model.train(gradient_steps=3, batch_size=8)  # the critic's (and every 3rd: the actor's) update
    assert len(seen) == 1 and seen[0].rewards.shape == (24, 1) and np.all(seen[0].rewards.numpy() == 5.0)
    assert not np.array_equal(before, np.asarray(model.policy.qf_state.params["VmapCritic_0"]["Dense_0"]["kernel"]))
    assert model._n_updates == 3


def test_agent_state_round_trip_restores_parameters_and_observation_statistics():
    cfg = agent_cfg("simba-sac", **{"agent.learning_starts": 10_000})
    trained = build_agent(cfg, pendulum(), seed=0, total_steps=1000, n_envs=2)
    trained.learn(100)
    fresh = build_agent(cfg, pendulum(), seed=1, total_steps=1000, n_envs=2)
    obs = trained.replay_buffer.observations[:8, 0]
    assert not np.allclose(fresh.predict(obs, deterministic=True)[0], trained.predict(obs, deterministic=True)[0])
    load_agent_state_bytes(fresh, agent_state_bytes(trained))
    np.testing.assert_array_equal(fresh.obs_norm.mean, trained.obs_norm.mean)
    np.testing.assert_array_equal(fresh.obs_norm.var, trained.obs_norm.var)
    assert fresh.obs_norm.count == trained.obs_norm.count
    for deterministic in (True, False):  # the sampled action too: the RNG keys came with the parameters
        np.testing.assert_array_equal(fresh.predict(obs, deterministic=deterministic)[0],
                                      trained.predict(obs, deterministic=deterministic)[0])
    plain = build_agent(dataclasses.replace(cfg, normalize_obs=False), pendulum(), seed=0, total_steps=1000, n_envs=2)
    with pytest.raises(ValueError, match="lacks the observation statistics"):
        load_agent_state_bytes(fresh, agent_state_bytes(plain))


def test_a_relay_agent_is_the_specs_plain_agent_whatever_the_main_one_is():
    main = resolve_config({"agent.name": "simba-sac", "agent.gamma": 0.95}).agent
    relay = relay_config(main, {"name": "sac", "learning_starts": 0})
    assert relay == dataclasses.replace(AgentConfig(), name="sac", gamma=0.95, learning_starts=0)
    tqc = resolve_config({"agent.normalize_obs": True}).agent  # an explicit choice is the run's, kept
    assert relay_config(tqc, {"name": "sac"}).normalize_obs


def test_list_agents_prints_every_agent_with_one_line(capsys):
    from harness.cli import main

    assert main(["list", "agents"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split()[0] for ln in lines] == AGENTS.names()
    described = {ln.split()[0]: ln.split(None, 1)[1] for ln in lines}
    assert "SimBa as published" in described["simba-sac"] and "Bhatt et al. 2024" in described["crossq"]
    assert all(len(d) > 20 for d in described.values())


def test_runs_made_before_these_options_keep_their_ids():
    from core.config import to_dict
    from runtime.runs import config_digest, run_identity_rules

    later = {k for k, rule in run_identity_rules("task-only").keys.items() if rule.enters == "away"}
    for over in ({}, {"method": "mvr", "agent.name": "sac"}):
        cfg = to_dict(resolve_config(over))
        earlier = {**cfg, "agent": {k: v for k, v in cfg["agent"].items() if f"agent.{k}" not in later}}
        assert len(earlier["agent"]) == len(cfg["agent"]) - 6 and config_digest(earlier) == config_digest(cfg)
    simba = to_dict(resolve_config({"agent.name": "simba-sac"}))
    assert config_digest(simba) != config_digest({**simba, "agent": {**simba["agent"], "normalize_obs": False}})


# --------------------------------------------------------------------------------- a new agent is one entry

TOY = AgentKind("sac", backends={"sbx": "sbx:SAC"}, constant_lr=True, sources="this test", preset={
    "learning_rate_start": 3e-4, "learning_rate_end": 3e-4, "net_arch": (16,), "critic_net_arch": (16, 16),
    "batch_size": 32, "buffer_size": 2_000, "learning_starts": 100, "gradient_steps": 4, "use_sde": False})
"""A tiny SAC preset, SBX only, with a constant learning rate."""


@pytest.fixture
def toy_agent():
    """``toy-sac`` registered as a user would (one `AGENTS.register`), removed afterwards; the config's field types
    (cached by core.config) are re-read so that ``agent.name`` accepts it."""
    from core.config import type_hints

    AGENTS.register("toy-sac", TOY, "a toy SAC preset for tests: 16-wide networks, 100 warm-up transitions")
    type_hints.cache_clear()
    try:
        yield TOY
    finally:
        AGENTS._entries.pop("toy-sac")
        type_hints.cache_clear()


def test_a_registered_agent_preset_resolves_checks_builds_and_trains(toy_agent):
    assert "toy-sac" in agent_names() and "toy-sac" not in AGENT_NAMES  # the CLI's choices are the shipped agents
    cfg = resolve_config({"agent.name": "toy-sac", "env.n_envs": 2}).agent
    assert (cfg.net_arch, cfg.critic_net_arch, cfg.learning_starts, cfg.use_sde) == ((16,), (16, 16), 100, False)
    for sets, message in (({"agent.backend": "sb3"}, "agent.name=toy-sac needs agent.backend=sbx"),
                          ({"agent.learning_rate_end": 1e-4}, "agent.name=toy-sac keeps a constant learning rate")):
        with pytest.raises(ConfigError, match=message):  # the entry's facts are the config's checks
            resolve_config({"agent.name": "toy-sac", **sets})
    assert relay_config(cfg, {"name": "sac"}) == dataclasses.replace(AgentConfig(), name="sac")  # preset undone
    model = build_agent(cfg, pendulum(), seed=0, total_steps=400, n_envs=2)
    assert library_class(model) is sbx.SAC and library_class(model.policy) is SACPolicy
    model.learn(400)
    assert model.num_timesteps == 400 and model._n_updates > 0 and model._n_updates % 4 == 0  # 4 per phase
    assert model.replay_buffer.n_stored == 400 and np.isfinite(model.replay_buffer.rewards[:200]).all()

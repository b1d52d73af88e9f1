"""Run identity declared on the config fields (`core.identity_fields`): every existing run id unchanged (golden
digests computed with the hand-kept lists before the move), a new field safe by default, every field declared."""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field, make_dataclass, replace
from typing import Any

import pytest

from core.config import iter_keys, to_dict
from core.identity_fields import ALWAYS, NEVER, SET, Identity, identity_rules, only_when, since
from methods import METHODS
from runtime.config import AgentConfig, RunConfig, config_class, default_config, resolve_config
from runtime.runs import config_digest, identity, run_identity_rules

identity_module = importlib.import_module("runtime.runs.identity")  # the package exports the function `identity`

GOLDEN: dict[str, tuple[dict[str, Any], str]] = {
    "cw10_task_only_default": ({}, "42742f6d29d7ab6008f79740bee48e606886a48099a390a2278ae8d4bdcb81f0"),
    "cw10_task_only_steps": ({"steps": 1000, "task": "push"},
                             "3e73020eb0f96d04a9bc3e4b7846ff2d19b8bfb1868bdd39c48f92274b0ab2c6"),
    "mvr_sparse": ({"method": "mvr", "variant": "sparse"},
                   "fd79086a1074af581697f6922968f013440311a3d7fbbfc89cb00c9b2d6cc5eb"),
    "mvr_temperature_clip": ({"method": "mvr", "mvr.temperature": 1.0, "mvr.reward_clip": 0.0, "mvr.min_updates": 0},
                             "2d349ee4fddf14df833f36406825f468284e23c595505b3bebb19a342be7ad63"),
    "mvr_temperature_other": ({"method": "mvr", "mvr.temperature": 0.5, "mvr.reward_clip": 2.0},
                              "d72537f1c7e9843e5b6f9acf981c62a683ee5740b294685ae1f54e52dd59d82b"),
    "mvr_synthetic_default": ({"method": "mvr", "vlm.backbone": "synthetic"},
                              "6ca47e3c704b4e46b9823eb80d53179b738f4076a021c4a7c410208a0dce5fc1"),
    "mvr_synthetic_legacy_units": (
        {"method": "mvr", "vlm.backbone": "synthetic", "vlm.synthetic_offset": 0.0, "vlm.synthetic_span": 1.0,
         "vlm.synthetic_clip_angle": 0.0, "mvr.temperature": 1.0, "mvr.score_scale": 1.0, "mvr.reward_clip": 0.0,
         "mvr.min_updates": 0, "mvr.max_epochs": 50},
        "d5c6ff88eecea018db40756e90a7393344a5ff2cec3a0292bdcb0a3cf98f22a4"),
    "task_only_obs_visual": ({"obs.visual": "test", "obs.width": 64},
                             "07b9042f468d3b0481218632d4314bd261c7d7e0423d6704ecbe1e8e33b2747e"),
    "vlm_rm_default": ({"method": "vlm-rm"}, "188613dd6bf8bb1e8e138f2dde1804c4e8e046a7ae6f7132f2f2c75eb604b79d"),
    "vlm_rm_raw_fit": ({"method": "vlm-rm", "vlm_rm.weight": 0.1, "vlm_rm.standardize_targets": False},
                       "5557740bded507fa9ab323feafd1aecc2ab880eaa11ef02278b0cc8d37177a1e"),
    "simba_sac_humanoid": ({"suite": "humanoid", "task": "stand", "agent.name": "simba-sac"},
                           "64cba8a0b9a6295144d125f2a3dcf48db89afee7e10519e6c712b9cf4cad8cd3"),
    "crossq": ({"agent.name": "crossq"}, "e0ce23b423cf83a2fb0466ee104ba4ecf4107172c622ed8917870f098817acd8"),
    "mvr_reward_from": ({"method": "mvr", "reward_from": "/tmp/r"},
                        "5d6b79bb98a1949443d074191a33ce2fca23c8c75de98bf58a277ed243f9ce0f"),
    "roboclip": ({"method": "roboclip", "vlm.synthetic_noise": 0.1},
                 "46d3fbe9cffdb32c1de85bb9a331cf212480d4469418ff36efc188e5cc3c76c1"),
    "furl": ({"method": "furl", "env.h1_ankle_mesh": "/x.stl", "out": "/tmp/o", "log.every": 8000},
             "0099e1714fa4a6766cb8cefa54a8ce2e772b6f11e636139cea082e600d6ba17e"),
    "oracle_label": ({"method": "oracle", "label": "w=0.5", "seed": 3},
                     "b85b59b85201d47f74db9b9810268cc244c6caa030e41b1f6f3c890cca9fe2b2"),
}
"""Resolved configs -> their ``config_digest`` under the hand-kept lists (IDENTITY_DEFAULTS, BACKBONE_KEYS, ...)
that the field declarations replaced: computed with that code before the move."""

GOLDEN_STORED: dict[str, tuple[dict[str, Any], str]] = {
    "old_unknown_keys": ({"method": "task-only", "seed": 1, "removed_top": 5, "agent": {"gamma": 0.9, "gone": 1},
                          "log": {"gone": 3}, "obs": {"gone": 1}, "out": "x"},
                         "3c9c594d7f2515591d720c46b24bac55f7980a8a66bbca54aae8072ac94d52f9"),
    "old_other_section": ({"method": "task-only", "mvr": {"temperature": 1.0, "reward_clip": 0.0},
                           "vlm": {"synthetic_offset": 0.0, "backbone": "synthetic"}},
                          "842e3471315be1d747cc4438c4658faa649a2b181db047ba903df6fcb1320041"),
    "old_unknown_method": ({"method": "nope", "agent": {"critic_net_arch": []}, "x": {"y": 1}},
                           "46fd72f2975fa5d17e06b5cc9defd164248e32bef6c9661f09d9a217c743d0e1"),
    "old_obs_on": ({"method": "mvr", "obs": {"visual": "r3m-50", "gone": 2}, "mvr": {"temperature": 1.0, "x": 1}},
                   "c615cc51fe62ae810e8e015ac62bc0518ec6efb211094a213930e44328a3a7ac"),
    "bool_vs_int": ({"method": "task-only", "agent": {"normalize_obs": 0, "policy_delay": 1.0}},
                    "589562430654faae620bdedc69c414a9634b6dabbbe97c599a21a45f03bda2b0"),
}
"""Stored configs of older shapes (keys no field holds, another method's section, an unknown method) -> the digest
the hand-kept lists gave them."""


@pytest.mark.parametrize("name", list(GOLDEN))
def test_every_existing_run_id_is_unchanged(name: str) -> None:
    overrides, digest = GOLDEN[name]
    assert config_digest(resolve_config(overrides)) == digest


@pytest.mark.parametrize("name", list(GOLDEN_STORED))
def test_stored_configs_of_older_shapes_keep_their_ids(name: str) -> None:
    stored, digest = GOLDEN_STORED[name]
    assert config_digest(stored) == digest


PROJECT_METHODS = [i.name for i in METHODS.infos() if i.config is None or i.config.__module__.startswith("methods.")]
"""The project's registered methods (not a test's toy)."""


@pytest.mark.parametrize("method", PROJECT_METHODS)
def test_every_config_field_declares_its_identity(method: str) -> None:
    """Undeclared fields would be safe (out of the id at their default), but a later change of that default would
    move the value they are compared with: declare ALWAYS, NEVER or since(<the behaviour before the field>)."""
    rules = run_identity_rules(method)
    assert rules.undeclared == (), f"declare the identity of {rules.undeclared} (core.identity_fields)"
    assert set(rules.keys) == {k for k, _, _, _ in iter_keys(config_class(method))}


def _rules_of(method: str, enters: str) -> dict[str, Any]:
    """Key (as it enters the identity: a moved field under its old key) -> legacy value, of the rules ``enters``."""
    rules = run_identity_rules(method)
    return {rules.old_keys.get(k, k): r.legacy for k, r in rules.keys.items() if r.enters == enters}


def test_the_declarations_hold_what_the_hand_kept_lists_held() -> None:
    common = {"agent.critic_net_arch": [], "agent.target_entropy_scale": 1.0, "agent.weight_decay": 0.0,
              "agent.adam_beta1": 0.9, "agent.policy_delay": 1, "agent.normalize_obs": False,
              "vlm.synthetic_offset": 0.0, "vlm.synthetic_span": 1.0, "vlm.synthetic_clip_angle": 0.0,
              "reward_from": ""}
    assert _rules_of("task-only", "away") == common
    assert _rules_of("mvr", "away") == {**common, "mvr.temperature": 1.0, "mvr.reward_clip": 0.0,
                                        "mvr.min_updates": 0}
    assert _rules_of("vlm-rm", "away") == {**common, "vlm_rm.standardize_targets": False}
    rules = run_identity_rules("mvr")
    synthetic = {rules.old_keys.get(k, k) for k, r in rules.keys.items() if ("vlm.backbone", "synthetic") in r.when}
    assert synthetic == {"vlm.synthetic_offset", "vlm.synthetic_span", "vlm.synthetic_clip_angle"}
    assert all(r.when == (("obs.visual", SET),) and r.enters == "always"
               for k, r in rules.keys.items() if k.startswith("obs."))
    log = {f"log.{k}" for k, _, _, _ in iter_keys(type(RunConfig().log))}
    assert set(_rules_of("mvr", "never")) == {"out", "env.h1_ankle_mesh", *log}
    assert rules.old_keys["humanoid.h1_model"] == "env.h1_model"  # moved: enters under its old key


@pytest.mark.parametrize("method", PROJECT_METHODS)
def test_never_keys_never_change_the_id(method: str) -> None:
    base = {"method": method, "steps": 1000}
    digest = config_digest(resolve_config(base))
    moved = {"out": "elsewhere", "env.h1_ankle_mesh": "/some/h1_ankle_link.stl", "log.tensorboard": False,
             "log.progress": False, "log.every": 16, "log.wandb": True, "log.wandb_project": "p",
             "log.wandb_entity": "e", "log.wandb_group": "g", "log.wandb_mode": "online"}
    cfg = resolve_config({**base, **moved})
    assert config_digest(cfg) == digest
    assert not any(k == "out" or k.startswith("log.") or k.endswith("h1_ankle_mesh") for k in identity(to_dict(cfg)))


# ------------------------------------------------------------------------------- a new field is safe by default


def _with_new_fields(monkeypatch: pytest.MonkeyPatch, method: str) -> type[RunConfig]:
    """A run config class with one undeclared new field in the agent section and one in the method section, made
    the class `identity` reads for ``method``."""
    agent = make_dataclass("AgentConfig", [("new_knob", float, field(default=0.5))], bases=(AgentConfig,),
                           frozen=True)
    base = config_class(method)
    info = METHODS.info(method)
    assert info.config is not None and info.section is not None
    section = make_dataclass(info.config.__name__, [("new_option", str, field(default="off"))],
                             bases=(info.config,), frozen=True)
    cls = make_dataclass("RunConfig", [("agent", agent, field(default_factory=agent)),
                                       (info.section, section, field(default_factory=section))],
                         bases=(base,), frozen=True)
    monkeypatch.setattr(identity_module, "config_class", lambda m: cls if m == method else config_class(m))
    return cls


@pytest.mark.parametrize("method", ["mvr", "vlm-rm"])
def test_a_new_field_at_its_default_leaves_existing_ids_unchanged(monkeypatch: pytest.MonkeyPatch,
                                                                   method: str) -> None:
    before = to_dict(default_config(method))  # a config.json written before the fields existed
    digest = config_digest(before)
    cls = _with_new_fields(monkeypatch, method)
    now = cls(method=method)
    assert to_dict(now)["agent"]["new_knob"] == 0.5
    assert config_digest(now) == config_digest(before) == digest
    section = run_identity_rules(method).keys
    assert section["agent.new_knob"] == Identity("away", 0.5)
    away = replace(now, agent=replace(now.agent, new_knob=0.7))
    assert config_digest(away) != digest and identity(to_dict(away))["agent.new_knob"] == 0.7
    name = METHODS.info(method).section
    assert name is not None
    changed = replace(now, **{name: replace(getattr(now, name), new_option="on")})
    assert config_digest(changed) != digest and identity(to_dict(changed))[f"{name}.new_option"] == "on"


# ------------------------------------------------------------------------------------------ the declaration API


@dataclass(frozen=True)
class _Inner:
    a: int = field(default=1, metadata=ALWAYS)
    b: int = field(default=2, metadata=since(0))
    c: int = field(default=3, metadata=since(0, when=("mode", "x")))
    d: int = 4  # undeclared


@dataclass(frozen=True)
class _Outer:
    mode: str = field(default="", metadata=ALWAYS)
    path: str = field(default="", metadata=NEVER)
    inner: _Inner = field(default_factory=_Inner)
    switched: _Inner = field(default_factory=_Inner, metadata=only_when("mode"))
    quiet: _Inner = field(default_factory=_Inner, metadata=NEVER)


def test_the_rules_of_each_declaration() -> None:
    rules = identity_rules(_Outer)
    assert rules.undeclared == ("inner.d", "switched.d")  # quiet.d: its section never enters
    flat = {"mode": "", "path": "p", "inner.a": 1, "inner.b": 0, "inner.c": 3, "inner.d": 4, "inner.old": 9,
            "switched.a": 1, "switched.old": 1, "quiet.a": 5, "quiet.old": 1, "gone": 1}
    assert rules.select(flat) == {"gone": 1, "inner.a": 1, "inner.old": 9, "mode": ""}
    on = {**flat, "mode": "x", "inner.b": 7, "inner.d": 5}
    assert rules.select(on) == {"gone": 1, "inner.a": 1, "inner.b": 7, "inner.c": 3, "inner.d": 5, "inner.old": 9,
                                "mode": "x", "switched.a": 1, "switched.old": 1}

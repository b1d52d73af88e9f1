"""A run's identity: the config keys that make it what it is, and their digest (checked on every resume)."""

from __future__ import annotations

import hashlib
import json
from typing import TYPE_CHECKING, Any

from runtime.config import flatten, to_dict
from runtime.runs.io import _json_default

if TYPE_CHECKING:
    from runtime.config import RunConfig

# Keys that may differ between the stored config and a rerun without it being a different run.
NON_IDENTITY_KEYS = ("out", "log.", "env.h1_ankle_mesh")  # the mesh path: its sha256 is checked
IDENTITY_DEFAULTS: dict[str, Any] = {
    "agent.critic_net_arch": [], "agent.target_entropy_scale": 1.0, "agent.weight_decay": 0.0,
    "agent.adam_beta1": 0.9, "agent.policy_delay": 1, "agent.normalize_obs": False,
    # the instrument's units before they were options (scores 0..1)
    "vlm.synthetic_offset": 0.0, "vlm.synthetic_span": 1.0, "vlm.synthetic_clip_angle": 0.0,
    "reward_from": "",  # a reward learned online, as before the option
}
"""Keys that enter a run's identity only away from these values: a new option listed here with its default (the
behaviour without it) leaves the ids, checkpoints and directories of existing runs unchanged while it is at that
default. A method's config section declares its own in an ``IDENTITY_DEFAULTS`` class variable (field -> value),
which `identity` adds for runs of that method."""


BACKBONE_KEYS: dict[str, str] = {
    "vlm.synthetic_offset": "synthetic", "vlm.synthetic_span": "synthetic", "vlm.synthetic_clip_angle": "synthetic",
}
"""Keys that enter a run's identity only when ``vlm.backbone`` is the named backbone (its own options): a new option
of one backbone leaves the ids of runs on other backbones unchanged."""


def json_digest(obj: Any) -> str:
    """sha256 of a JSON value's canonical text (sorted keys): what state.json's own ``digest`` covers."""
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=_json_default)
    return hashlib.sha256(text.encode()).hexdigest()


SWITCHED_SECTIONS = {"obs.": "obs.visual"}
"""Sections (key prefix -> their switch) that enter a run's identity only when their switch is on (non-empty): a
state-observation run's id (and checkpoint digest) is the same with or without the ``obs`` section in its config."""


def method_identity_defaults(method: object) -> dict[str, Any]:
    """The ``IDENTITY_DEFAULTS`` the run's method section declares, as dotted keys ({} for none or unknown)."""
    from core.registry import UnknownNameError
    from methods import METHODS

    try:
        info = METHODS.info(str(method))
    except UnknownNameError:
        return {}
    declared = getattr(info.config, "IDENTITY_DEFAULTS", {}) if info.config is not None else {}
    return {f"{info.section}.{k}": v for k, v in declared.items()}


def identity(cfg_dict: dict[str, Any]) -> dict[str, Any]:
    """The config keys that make a run what it is, flattened: ``out`` and logging settings excluded, as are
    `IDENTITY_DEFAULTS` (and the method section's own) at their values, `SWITCHED_SECTIONS` whose switch is off and
    `BACKBONE_KEYS` of a backbone the run does not use."""
    flat = flatten(cfg_dict)
    defaults = {**IDENTITY_DEFAULTS, **method_identity_defaults(flat.get("method", ""))}
    off = [prefix for prefix, switch in SWITCHED_SECTIONS.items() if not flat.get(switch)]
    skip = (*NON_IDENTITY_KEYS, *off)
    return {k: v for k, v in sorted(flat.items()) if not any(k == p or k.startswith(p) for p in skip)
            and not (k in defaults and v == defaults[k])
            and not (k in BACKBONE_KEYS and flat.get("vlm.backbone") != BACKBONE_KEYS[k])}


def config_digest(cfg: RunConfig | dict[str, Any]) -> str:
    """sha256 of a run config's identity keys: stored in every checkpoint and summary, checked on resume."""
    return json_digest(identity(cfg if isinstance(cfg, dict) else to_dict(cfg)))

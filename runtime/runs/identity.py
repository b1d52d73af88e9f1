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
LATER_DEFAULTS: dict[str, Any] = {
    "agent.critic_net_arch": [], "agent.target_entropy_scale": 1.0, "agent.weight_decay": 0.0,
    "agent.adam_beta1": 0.9, "agent.policy_delay": 1, "agent.normalize_obs": False,
}
"""Keys added after runs existed (issue 15's agent options), part of a run's identity only away from these values
(the behaviour before them): runs made earlier keep their ids, checkpoints and directories."""


def json_digest(obj: Any) -> str:
    """sha256 of a JSON value's canonical text (sorted keys): what state.json's own ``digest`` covers."""
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=_json_default)
    return hashlib.sha256(text.encode()).hexdigest()


OFF_SECTIONS = {"obs.": "obs.visual"}
"""Sections that are no part of a run's identity while their switch is off (empty): a state-observation run has
the id (and checkpoint digest) it had before the ``obs`` section existed."""


def identity(cfg_dict: dict[str, Any]) -> dict[str, Any]:
    """The config keys that make a run what it is (``out`` and logging settings excluded, `LATER_DEFAULTS` at their
    values too), flattened."""
    flat = flatten(cfg_dict)
    off = [prefix for prefix, switch in OFF_SECTIONS.items() if not flat.get(switch)]
    skip = (*NON_IDENTITY_KEYS, *off)
    return {k: v for k, v in sorted(flat.items()) if not any(k == p or k.startswith(p) for p in skip)
            and not (k in LATER_DEFAULTS and v == LATER_DEFAULTS[k])}


def config_digest(cfg: RunConfig | dict[str, Any]) -> str:
    """sha256 of a run config's identity keys: stored in every checkpoint and summary, checked on resume."""
    return json_digest(identity(cfg if isinstance(cfg, dict) else to_dict(cfg)))

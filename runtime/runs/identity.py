"""A run's identity: the config keys that make it what it is, and their digest (checked on every resume).

Whether and when a key enters is declared on its config field (`core.identity_fields`: ``ALWAYS``, ``NEVER``,
``since(value)``, ``only_when(key)``); a field without a declaration enters only away from its default.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

from core.identity_fields import IdentityRules, identity_rules
from core.registry import UnknownNameError
from runtime.config import RunConfig, config_class, flatten, to_dict
from runtime.runs.io import _json_default


def json_digest(obj: Any) -> str:
    """sha256 of a JSON value's canonical text (sorted keys): what state.json's own ``digest`` covers."""
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=_json_default)
    return hashlib.sha256(text.encode()).hexdigest()


def run_identity_rules(method: object) -> IdentityRules:
    """The identity rule of every key of a run of ``method``: RunConfig's fields and its method section's (for an
    unknown method RunConfig's alone; a key no field holds enters at every value, as before its rule existed)."""
    cls: type = RunConfig
    try:
        cls = config_class(str(method))
    except UnknownNameError:
        pass
    return identity_rules(cls)


def identity(cfg_dict: dict[str, Any]) -> dict[str, Any]:
    """The config keys that make a run what it is, flattened and sorted: each key that its field's declared rule
    admits at its value (``out`` and ``log.*`` never, ``obs.*`` only with ``obs.visual`` set, ...)."""
    flat = flatten(cfg_dict)
    return run_identity_rules(flat.get("method", "")).select(flat)


def config_digest(cfg: RunConfig | dict[str, Any]) -> str:
    """sha256 of a run config's identity keys: stored in every checkpoint and summary, checked on resume."""
    return json_digest(identity(cfg if isinstance(cfg, dict) else to_dict(cfg)))

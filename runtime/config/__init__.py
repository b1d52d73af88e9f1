"""The run's configuration: the run sections, plus the section of the run's method from its registration.

Resolution order (DESIGN.md): dataclass defaults <- agent preset (`AGENT_PRESETS`, by ``agent.name``) <- budget
preset <- config file <- ``--set key=value``.
Every field's one-line docstring is the text that ``harness config`` prints. The method's section
(e.g. ``<section>.weight``) belongs to the method (``methods/<m>/config.py``, registered with it):
`config_class` adds only the chosen method's section, so a run's config (and its id) holds what it uses.

One concept a module, each importing only those above it in this list:

``sections``  the run's sections other than the agent's (env, eval, checkpoint, render, vlm, obs, log), their
              parser `parse_visual` and the bounds `MAX_STEPS`, `MAX_SEED`
``agent``     `AgentConfig`, the ``agent.name`` choices (`AGENT_NAMES`) and `AGENT_PRESETS`
``run``       `RunConfig` and `config_class` (RunConfig + the method's section), `default_config`
``checks``    checks against this machine and the task, made where a run is built (`check_devices`, `check_views`)
``resolve``   `resolve_config` (the resolution order above), `from_dict`, `all_keys`, `section_owner`

This package's API, re-exported for its users.
"""

from core.config import ConfigError, apply_overrides, flatten, to_dict
from runtime.config.agent import AGENT_NAMES, AGENT_PRESETS, AgentConfig
from runtime.config.checks import VIEW_FIELDS, check_devices, check_views
from runtime.config.resolve import (
    BUDGETS,
    SMOKE_PRESET,
    all_keys,
    apply_run_overrides,
    from_dict,
    resolve_config,
    section_owner,
)
from runtime.config.run import RunConfig, check_visual_view, config_class, default_config
from runtime.config.sections import (
    MAX_SEED,
    MAX_STEPS,
    CheckpointConfig,
    EnvConfig,
    EvalConfig,
    LogConfig,
    ObsConfig,
    RenderConfig,
    VlmConfig,
    check_backbone,
    parse_visual,
)

__all__ = ["AGENT_NAMES", "AGENT_PRESETS", "BUDGETS", "MAX_SEED", "MAX_STEPS", "SMOKE_PRESET",
           "VIEW_FIELDS", "AgentConfig", "CheckpointConfig", "ConfigError", "EnvConfig", "EvalConfig", "LogConfig",
           "ObsConfig", "RenderConfig", "RunConfig", "VlmConfig", "all_keys", "apply_overrides", "apply_run_overrides",
           "check_backbone", "check_devices", "check_views", "check_visual_view", "config_class", "default_config",
           "flatten", "from_dict", "parse_visual", "resolve_config", "section_owner", "to_dict"]

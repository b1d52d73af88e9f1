"""MetaWorld CW10 (Continual World's ten tasks) on metaworld 3.x ``-v3`` envs: the ``cw10`` suite.

``SUITE`` is its registration (`tasks.suite.Suite`: the ten tasks, the success metric, VLM-RM's baseline prompt,
the probe's scripted experts); it has no config section.
"""

from tasks.metaworld.cw10 import CW10_PROMPTS, DESCRIPTION, NAME, make_cw10_env, suite_specs
from tasks.metaworld.expert import PROBE_KIT
from tasks.suite import Suite

SUITE = Suite(NAME, DESCRIPTION, tuple(suite_specs()), metric="success", baseline_prompt="a robot gripper",
              probe=PROBE_KIT)
"""The suite's registration."""

__all__ = ["CW10_PROMPTS", "NAME", "SUITE", "make_cw10_env", "suite_specs"]

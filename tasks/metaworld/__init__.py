"""MetaWorld CW10 (Continual World's ten tasks) on metaworld 3.x ``-v3`` envs: the ``cw10`` suite."""

from tasks.metaworld.cw10 import CW10_PROMPTS, SUITE, make_cw10_env, suite_specs

__all__ = ["CW10_PROMPTS", "SUITE", "make_cw10_env", "suite_specs"]

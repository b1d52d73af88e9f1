"""MetaWorld CW10 (Continual World's ten tasks) on metaworld 3.x ``-v3`` envs: the ``cw10`` suite."""

from tasks.metaworld.cw10 import CW10_PROMPTS, make_cw10_env, register_cw10

__all__ = ["CW10_PROMPTS", "make_cw10_env", "register_cw10"]

register_cw10()

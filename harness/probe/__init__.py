"""``harness probe``: judge a reward method's signal in minutes, on episodes of known progress, before any RL.

`sets` plays and caches each task's probe set (scripted experts and their graded corruptions, random policies)
through the training env stack; `scoring` films it through the method's own reward path and measures every
signal (`metrics`); `run` ties them to a config or a trained run; `report` writes the tables and plots;
`command` is the command line.
"""

from harness.probe.run import ProbeResult, probe
from harness.probe.sets import ProbeEpisode, ProbeRecipe, ProbeSet, default_recipe, probe_set

__all__ = ["default_recipe", "ProbeEpisode", "ProbeRecipe", "ProbeResult", "ProbeSet", "probe", "probe_set"]

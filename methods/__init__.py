"""Reward methods. ``METHODS`` maps a name to its registration: class, config section, variants, title, agent.

A new method is one folder and one ``METHODS.register(...)`` call here; the runtime learns everything
it needs about a method (its config section, which agent a variant trains, its report title, whether it films) from
the registration and the `RewardMethod` interface, never from the method's name.
"""

from __future__ import annotations

from methods.base import (
    AgentSpec,
    BatchReward,
    Episode,
    ReferenceSequence,
    RelaySpec,
    RewardMethod,
    Segment,
    StateSignal,
    UpdateReport,
)
from methods.furl import FurlConfig
from methods.mvr import MVR_PRESETS, MVR_VARIANTS, MvrConfig
from methods.oracle import ORACLE_VARIANTS, OracleConfig, OracleProgress
from methods.registration import MethodInfo, MethodRegistry
from methods.roboclip import ROBOCLIP_VARIANTS, RoboclipConfig, roboclip_agent
from methods.task_only import TaskOnly
from methods.vlm_rm import VLM_RM_VARIANTS, VlmRmConfig

METHODS = MethodRegistry()

# Registration order is the column order of report tables (the paper's: MVR first). Classes whose code imports torch
# are named by path and imported when a run builds them, so listing or configuring methods imports no torch.
METHODS.register("mvr", "methods.mvr.method:MVR", config=MvrConfig, title="MVR", variants=MVR_VARIANTS,
                 presets=MVR_PRESETS, films=True,
                 description="MVR: state relevance from multi-view video comparisons, r = r_task + w*r_VLM")
METHODS.register("task-only", TaskOnly, title="TQC", variants=("sparse",),
                 description="TQC/SAC on the task reward only (no VLM, no rendering)")
METHODS.register("vlm-rm", "methods.vlm_rm.method:VlmRm", config=VlmRmConfig, title="VLM-RM", variants=VLM_RM_VARIANTS,
                 films=True,
                 description="VLM-RM: CLIP goal-baseline rewards of filmed frames fitted by a state model, "
                             "r = r_task + w*f(s)")
METHODS.register("roboclip", "methods.roboclip.method:RoboClip", config=RoboclipConfig, title="RoboCLIP",
                 variants=ROBOCLIP_VARIANTS, agent=roboclip_agent, films=True,
                 description="RoboCLIP: episode video-prompt similarity added at the final transition "
                             "(adapted: ViCLIP+TQC, the default; original: S3D+PPO)")
METHODS.register("furl", "methods.furl.method:Furl", config=FurlConfig, title="FuRL", films=True,
                 description="FuRL: projection heads aligned online, (success-1) + rho*r_vlm per sampled batch, "
                             "relay RL")
METHODS.register("oracle", OracleProgress, config=OracleConfig, title="Oracle", variants=ORACLE_VARIANTS,
                 description="diagnostic: r = r_task + w*progress(s), the task's ground-truth progress (CW10), "
                             "no VLM")


__all__ = ["METHODS", "AgentSpec", "BatchReward", "Episode", "MethodInfo", "ReferenceSequence", "RelaySpec",
           "RewardMethod", "Segment", "StateSignal", "UpdateReport"]

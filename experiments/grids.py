"""The paper's studies as grids of runs: `Block` (one cartesian product), `Grid` (a named union of blocks).

Data only (stdlib): which suites, tasks, methods, variants, value axes and seeds each table or figure of the
paper runs. `harness.sweep` expands a grid into resolved run configs; ``harness sweep --list-grids`` lists
these with their run counts.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["ABLATION_TASKS", "CW10_SEEDS", "GRIDS", "HUMANOID_SEEDS", "HUMANOID_TABLE1_TASKS", "MAIN_METHODS",
           "LADDER_TASKS", "ORACLE_TASKS", "PAPER_GRID", "PIXEL_OBS", "SIMBA_AGENT", "Block", "Grid"]


@dataclass(frozen=True)
class Block:
    """One cartesian product of runs: (suite, task) x method x variant x axis values x seed.

    ``tasks`` empty means every task of each suite; a task may be written ``suite/task``. ``variants``
    holds None for the method itself. ``axes`` are (dotted config key, values) pairs.
    """

    suites: tuple[str, ...] = ("cw10",)
    tasks: tuple[str, ...] = ()
    methods: tuple[str, ...] = ("task-only",)
    variants: tuple[str | None, ...] = (None,)
    axes: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    seeds: tuple[int, ...] = (0,)
    sets: tuple[tuple[str, Any], ...] = ()
    """Fixed (dotted key, value) overrides of every run of the block: part of the study, not a labelled axis."""


@dataclass(frozen=True)
class Grid:
    """A named grid: its blocks, a description and the paper table or figure it reproduces (``--list-grids``)."""

    name: str
    description: str
    blocks: tuple[Block, ...]
    source: str = ""
    in_paper: bool = True
    """Part of ``--grid paper`` (the union of the paper's studies); False for the harness's own checks."""


HUMANOID_SEEDS = (0, 1, 2)
"""The paper reports HumanoidBench means over three seeds."""
CW10_SEEDS = (0, 1, 2, 3, 4)
"""... and MetaWorld success rates over five seeds."""
HUMANOID_TABLE1_TASKS = ("walk", "run", "stair", "slide", "stand", "sit_simple", "sit_hard", "balance_simple",
                         "balance_hard")
"""The nine humanoid tasks of Table 1; the suite's tenth, pole, belongs to the occlusion study only."""
ABLATION_TASKS = ("stand", "run", "slide", "sit_hard")
"""The four humanoid tasks of the paper's ablation tables (Stand, Run, Slide, Sit_Hard); the ablation figures
(components, views, w) do not list theirs, and these are assumed (the text discusses Stand, Run, Slide, Sit_Hard)."""
MAIN_METHODS = ("mvr", "task-only", "vlm-rm", "roboclip")
"""Methods run for Tables 1-2 (DreamerV3 is a published reference row, not a run)."""


def _abl(methods: Sequence[str] = ("mvr",), variants: Sequence[str | None] = (None,),
         axes: tuple[tuple[str, tuple[Any, ...]], ...] = ()) -> Block:
    return Block(suites=("humanoid",), tasks=ABLATION_TASKS, methods=tuple(methods), variants=tuple(variants),
                 axes=axes, seeds=HUMANOID_SEEDS)


def _main_blocks(methods: Sequence[str]) -> tuple[Block, ...]:
    return (Block(suites=("humanoid",), tasks=HUMANOID_TABLE1_TASKS, methods=tuple(methods), seeds=HUMANOID_SEEDS),
            Block(suites=("cw10",), methods=tuple(methods), seeds=CW10_SEEDS))


def _cw10(methods: Sequence[str], variants: Sequence[str | None]) -> Block:
    return Block(suites=("cw10",), methods=tuple(methods), variants=tuple(variants), seeds=CW10_SEEDS)


SIMBA_AGENT = "simba-sac"
"""The agent of the Simba study (tab:simba_followup): the paper's Simba column is quoted from the SimBa publication
(Lee et al.), whose agent is SAC on SimBa networks; pairing MVR with that same learner leaves the shaping term as
the only difference between the two columns (``simba-tqc`` would change the learner as well)."""

ORACLE_TASKS = ("window-close", "handle-press-side")
"""CW10 tasks of the oracle study (grid ``oracle``): two that sparse TQC does not learn in 10^5 steps."""
ORACLE_SEEDS = (0, 1, 2)
UNIT_INSTRUMENT = (("synthetic.offset", 0.0), ("synthetic.span", 1.0), ("synthetic.clip_angle", 0.0))
"""The synthetic instrument in its earlier units: scores 0..1 (plus the bias), not a real VLM's cosine range."""
PAPER_LITERAL_MVR = (("mvr.temperature", 1.0), ("mvr.score_scale", 1.0), ("mvr.reward_clip", 0.0),
                     ("mvr.min_updates", 0))
"""MVR at the paper-literal calibration (MVR's ``paper-literal`` variant's values but the epoch cap, which the
studies set themselves)."""
ORACLE_VLM = (("vlm.backbone", "synthetic"), ("synthetic.bias", "az000=0.3"), ("synthetic.noise", 0.05),
              *UNIT_INSTRUMENT)
"""The oracle study's and the first ladder's VLM: the synthetic instrument in its 0..1 units, a 0.3 score bias on
one view (az000), noise 0.05. Those studies ran MVR at the paper-literal calibration (`PAPER_LITERAL_MVR`); both
sets reproduce their recorded runs (same run ids: those fields enter a run's id only away from these values,
their `since(...)` declarations)."""


def _oracle(method: str, variant: str, axes: tuple[tuple[str, tuple[Any, ...]], ...] = ()) -> Block:
    sets = (*ORACLE_VLM, *PAPER_LITERAL_MVR) if method != "task-only" else ()
    return Block(suites=("cw10",), tasks=ORACLE_TASKS, methods=(method,), variants=(variant,), axes=axes,
                 seeds=ORACLE_SEEDS, sets=sets)


LADDER_TASKS = {"window-close": (0, 1, 2, 3, 4), "handle-press-side": (0, 1, 2)}
"""CW10 tasks of the oracle ladder (grid ``oracle-ladder``) with their seeds: window-close (5 seeds) and
handle-press-side, the other CW10 task on which dense TQC learns at the ladder's reduced settings (a pilot of arm A
on faucet-close, push and peg-unplug-side found none of them learning in 10^5 steps; benchmarks/RESULTS.md)."""
LADDER_WEIGHTS = (0.1, 1.0)
"""Weights of arm C (oracle progress straight into the reward): MVR's default w and w = 1."""


def _rung(task: str, seeds: tuple[int, ...], method: str, variant: str | None,
          axes: tuple[tuple[str, tuple[Any, ...]], ...] = (), sets: tuple[tuple[str, Any], ...] = ()) -> Block:
    return Block(suites=("cw10",), tasks=(task,), methods=(method,), variants=(variant,), axes=axes, seeds=seeds,
                 sets=sets)


LADDER_MVR = (*ORACLE_VLM, *PAPER_LITERAL_MVR)
"""The first ladder's MVR arms: the 0..1 instrument and the paper-literal calibration (as recorded)."""


def _ladder() -> tuple[Block, ...]:
    """Arms A-F of the oracle ladder per task (F, MVR-Dense with the oracle, on 3 seeds everywhere)."""
    blocks: list[Block] = []
    for task, seeds in LADDER_TASKS.items():
        blocks += [_rung(task, seeds, "task-only", None), _rung(task, seeds, "task-only", "sparse"),  # A, B
                   _rung(task, seeds, "oracle", "sparse", axes=(("oracle.weight", LADDER_WEIGHTS),)),  # C
                   _rung(task, seeds, "mvr", "sparse", sets=LADDER_MVR,                                 # D, E
                         axes=(("synthetic.progress", ("task", "null")),)),
                   _rung(task, seeds[:3], "mvr", None, sets=LADDER_MVR)]                                # F
    # D at w = 1 (the scale C needs, if it does), window-close only
    blocks.append(_rung("window-close", (0, 1, 2), "mvr", "sparse", axes=(("mvr.weight", (1.0,)),), sets=LADDER_MVR))
    return tuple(blocks)


CODE_LADDER_SEEDS: dict[str, dict[str, tuple[int, ...]]] = {
    "window-close": {"wide": tuple(range(10)), "narrow": tuple(range(5))},
    "handle-press-side": {"wide": (0, 1, 2), "narrow": (0, 1, 2)}}
"""Seeds of the ladder at MVR's code calibration: window-close 10 for B, D and frozen (their successes are sporadic),
5 for the other arms; handle-press-side 3 for each of its arms."""
CLEAN_ORACLE = (("vlm.backbone", "synthetic"),)
"""The synthetic instrument at its defaults: a real VLM's cosine units (0.20 + 0.04 * progress), no bias, no noise."""
BIASED_ORACLE_BIAS = "az000=0.012"
BIASED_ORACLE_NOISE = 0.002
"""The first ladder's view bias (0.3 on az000) and noise (0.05) on the 0..1 scale, in the instrument's cosine units."""
FROZEN_REWARDS = "frozen-rewards"
"""Where the frozen arm's rewards are (``<run root>/frozen-rewards/cw10/<task>``, written by
``benchmarks/oracle_ladder.py --fit-frozen``); the ladder's sweeps run with the run root as working directory."""


def frozen_reward(task: str) -> str:
    """The frozen arm's ``reward_from`` for ``task``: relative to the run root (see `FROZEN_REWARDS`)."""
    return f"{FROZEN_REWARDS}/cw10/{task}"


def _code_ladder() -> tuple[Block, ...]:
    """The ladder again, MVR at its code's calibration (issue 32): A, B, C (w 0.1, 1), D (clean oracle), D-biased,
    D-paper (the first ladder's D: paper-literal, 0..1 instrument with its bias), frozen, E (null), F (dense)."""
    blocks: list[Block] = []
    for task, seeds in CODE_LADDER_SEEDS.items():
        wide, narrow = seeds["wide"], seeds["narrow"]
        full = task == "window-close"
        blocks += [_rung(task, narrow, "task-only", None),                                             # A
                   _rung(task, wide, "task-only", "sparse"),                                            # B
                   _rung(task, narrow, "oracle", "sparse",                                              # C
                         axes=(("oracle.weight", LADDER_WEIGHTS if full else (1.0,)),)),
                   _rung(task, wide, "mvr", "sparse", sets=CLEAN_ORACLE),                               # D
                   _rung(task, wide, "mvr", "sparse", sets=CLEAN_ORACLE,                                # frozen
                         axes=(("reward_from", (frozen_reward(task),)),)),
                   _rung(task, narrow, "mvr", "sparse", sets=CLEAN_ORACLE,                              # E
                         axes=(("synthetic.progress", ("null",)),))]
        if full:
            blocks += [_rung(task, narrow, "mvr", "sparse", sets=(*CLEAN_ORACLE,                       # D-biased
                                                                    ("synthetic.noise", BIASED_ORACLE_NOISE)),
                             axes=(("synthetic.bias", (BIASED_ORACLE_BIAS,)),)),
                       _rung(task, narrow, "mvr", "sparse", axes=(("mvr.score_scale", (1.0,)),),         # D-paper
                             sets=(*(kv for kv in LADDER_MVR if kv[0] != "mvr.score_scale"), ("mvr.max_epochs", 10))),
                       _rung(task, narrow, "mvr", None, sets=CLEAN_ORACLE)]                              # F
    return tuple(blocks)


PIXEL_OBS = "r3m-50:corner2"
"""The pixel study's observation (``obs.visual``): R3M ResNet-50 features of the ``corner2`` view appended to the
state. The paper names "R3M-ViT", of which no checkpoint is released (R3M's loader offers ResNet-18/34/50 only),
nor the view; ResNet-50 is R3M's main model and corner2 the usual pixel-MetaWorld camera."""


def _pixels() -> Block:
    return Block(suites=("cw10",), methods=("task-only", "mvr"), axes=(("obs.visual", (PIXEL_OBS,)),),
                 seeds=CW10_SEEDS)


GRIDS: dict[str, Grid] = {g.name: g for g in (
    Grid("main", "Tables 1-2: MVR, TQC (task-only), VLM-RM, RoboCLIP on 9 humanoid (3 seeds) and 10 CW10 tasks "
         "(5 seeds)", _main_blocks(MAIN_METHODS), "Table 1 (Performance), Table 2 (tab:metaworld_results)"),
    Grid("components", "MVR and its variants w/o reg, w/o reference, direct, MVR-CLIP",
         (_abl(variants=(None, "no-reg", "no-reference", "direct", "clip")),), "fig:ablation"),
    Grid("views", "MVR with 1-4 views", (_abl(variants=(None, "views-1", "views-2", "views-3", "views-4")),),
         "fig:views"),
    Grid("fixed-view", "One fixed view (0, 90, 180, 270 degrees) against random views (MVR)",
         (_abl(variants=(None, "view-0", "view-90", "view-180", "view-270")),), "tab:multiview_comparison"),
    Grid("pooling", "Temporal mean (MVR) against attention pooling", (_abl(variants=(None, "attention")),),
         "tab:attention_pooling"),
    Grid("backbone", "TQC and MVR with ViCLIP-L (default), ViCLIP-B and S3D",
         (_abl(("task-only",)), _abl(axes=(("vlm.backbone", (None, "viclip-b", "s3d-howto100m")),))),
         "tab:vlm_comparison, tab:vlm_backbone"),
    Grid("weight", "MVR with w in {0.01, 0.1, 0.5}", (_abl(axes=(("mvr.weight", (0.01, 0.1, 0.5)),)),),
         "fig:hyperablation2"),
    Grid("algorithms", "TQC and SAC, with and without MVR", (_abl(("task-only", "mvr"),
                                                                  axes=(("agent.name", ("tqc", "sac")),)),),
         "tab:mvr_sac_tqc_comparison_booktabs"),
    Grid("simba", "Simba (SAC on SimBa networks, agent.name=simba-sac) and Simba+MVR on Stand, Run, Slide, "
         "Sit_Hard (3 seeds)", (_abl(("task-only", "mvr"), axes=(("agent.name", (SIMBA_AGENT,)),)),),
         "tab:simba_followup"),
    Grid("all-view", "TQC, MVR-ALL (four views per rollout) and MVR",
         (_abl(("task-only",)), _abl(variants=(None, "all-view"))), "tab:mvr_all_views_appendix"),
    Grid("reward-components", "Only r_VLM, full MVR and only r_task (TQC)",
         (_abl(("task-only",)), _abl(variants=(None, "vlm-only"))), "tab:rvlm_only"),
    Grid("hand-camera", "CW10: TQC, MVR and MVR-HandCamera (5 seeds)",
         (_cw10(("task-only",), (None,)), _cw10(("mvr",), (None, "hand-camera"))), "tab:metaworld_wrist_camera"),
    Grid("sparse", "CW10: TQC-Dense, MVR-Dense and MVR-Sparse (5 seeds)",
         (_cw10(("task-only",), (None,)), _cw10(("mvr",), (None, "sparse"))), "tab:metaworld_sparse"),
    Grid("furl", "MVR against FuRL on the 9 humanoid tasks (3 seeds)",
         (Block(suites=("humanoid",), tasks=HUMANOID_TABLE1_TASKS, methods=("mvr", "furl"), seeds=HUMANOID_SEEDS),),
         "tab:performance_furl_humanoid"),
    Grid("occlusion-pole", "TQC (task-only) and MVR on the occlusion-heavy humanoid Pole task (3 seeds)",
         (Block(suites=("humanoid",), tasks=("pole",), methods=("task-only", "mvr"), seeds=HUMANOID_SEEDS),),
         "tab:occlusion_pole"),
    Grid("pixels", "CW10 with pixel-conditioned agents: TQC (vision) and MVR (vision), the state plus R3M features "
         "of one rendered view (obs.visual=r3m-50:corner2), 5 seeds; MVR's reward reads the state part only",
         (_pixels(),), "tab:metaworld_pixel_followup"),
    Grid("oracle", "CW10 sparse reward through the whole pipeline with a known signal: TQC-Sparse, MVR-Sparse with "
         "the synthetic oracle and with a null VLM, MVR-no-reg-Sparse with the oracle (view bias 0.3 on az000, "
         "noise 0.05), window-close and handle-press-side, 3 seeds",
         (_oracle("task-only", "sparse"),
          _oracle("mvr", "sparse", axes=(("synthetic.progress", ("task", "null")),)),
          _oracle("mvr", "no-reg-sparse")),
         "no paper table: the harness's end-to-end check (benchmarks/oracle_study.py)", in_paper=False),
    Grid("oracle-ladder", "Where a known-good signal is lost: TQC-Dense (A), TQC-Sparse (B), sparse + w*progress "
         "straight from the oracle at w=0.1 and 1 (C), MVR-Sparse with the oracle (D) and the null VLM (E), MVR-Dense "
         "with the oracle (F); window-close (5 seeds; F and D at w=1: 3) and handle-press-side (3 seeds)", _ladder(),
         "no paper table: the harness's end-to-end check (benchmarks/oracle_ladder.py)", in_paper=False),
    Grid("oracle-ladder-code", "The oracle ladder at MVR's code calibration (tau 0.1, x100, clip 5, 10^4 minimum "
         "updates) and a real VLM's cosine units: A, B, C (w 0.1, 1), D (clean oracle), D-biased, D-paper (the first "
         "ladder's D, paper-literal), frozen (f fitted once on the probe set, kept from step 0), E (null), F (dense); "
         "window-close (10 seeds for B, D, frozen; 5 for the rest) and handle-press-side (A, B, C at w=1, D, frozen, "
         "E; 3 seeds)", _code_ladder(),
         "no paper table: the harness's end-to-end check (benchmarks/oracle_ladder.py --grid oracle-ladder-code)",
         in_paper=False),
)}
"""The paper's studies by name. ``--grid paper`` is their union (shared runs, e.g. MVR's, run once)."""
PAPER_GRID = "paper"

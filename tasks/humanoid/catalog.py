"""The humanoid suite's task table: names in the paper's order, prompts, success bars, observation sizes.

The first nine are the MVR paper's Table 1 tasks; ``pole`` (HumanoidBench ``h1-pole-v0``, the paper's
occlusion study, tab:occlusion_pole) is the tenth and comes last.
"""

from __future__ import annotations

from dataclasses import dataclass

from core.registry import UnknownNameError


@dataclass(frozen=True)
class HumanoidTask:
    """Facts about one task that need no MuJoCo model."""

    name: str
    prompt: str
    success_bar: float
    obs_dim: int
    description: str


TASK_TABLE: tuple[HumanoidTask, ...] = (
    HumanoidTask("stand", "a humanoid robot standing", 800.0, 51, "H1 stands still, head high, torso upright"),
    HumanoidTask("walk", "a humanoid robot walking", 700.0, 51, "H1 walks forward (+x) at 1 m/s or more"),
    HumanoidTask("run", "a humanoid robot running", 700.0, 51, "H1 runs forward (+x) at 5 m/s or more"),
    HumanoidTask("stair", "a humanoid robot walking", 700.0, 51, "H1 walks up and down 0.18 m stairs at 1 m/s"),
    HumanoidTask("slide", "a humanoid robot walking", 700.0, 51, "H1 walks over 19.3° slopes at 1 m/s"),
    HumanoidTask("sit_simple", "a humanoid robot sitting on a chair", 750.0, 51,
                 "H1 sits down on a fixed chair behind it"),
    HumanoidTask("sit_hard", "a humanoid robot sitting on a chair", 750.0, 64,
                 "H1 sits down on a free chair from a random position and heading"),
    HumanoidTask("balance_simple", "a humanoid robot balancing on the board", 800.0, 64,
                 "H1 balances on a board resting on a fixed sphere"),
    HumanoidTask("balance_hard", "a humanoid robot balancing on the board", 800.0, 77,
                 "H1 balances on a board resting on a rolling sphere"),
    HumanoidTask("pole", "a humanoid robot walking forward through a forest of poles", 700.0, 51,
                 "H1 walks forward (+x) at 1 m/s through 144 poles without touching them"),
)
TASK_NAMES: tuple[str, ...] = tuple(t.name for t in TASK_TABLE)
TABLE1_GROUPS: dict[str, tuple[str, ...]] = {
    "dynamic": ("walk", "run", "stair", "slide"),
    "static": ("stand", "sit_simple", "sit_hard", "balance_simple", "balance_hard"),
}
"""The paper's Table 1 groups (a rule between them); the table lists dynamic tasks first."""
TABLE1_TASKS: tuple[str, ...] = TABLE1_GROUPS["dynamic"] + TABLE1_GROUPS["static"]
"""The nine Table 1 tasks in the paper's row order."""
EXTRA_TASKS: tuple[str, ...] = ("pole",)
"""Tasks outside Table 1 (pole: the appendix's occlusion study); they sort after Table 1's rows."""
TASK_GROUPS: dict[str, tuple[str, ...]] = {
    "dynamic": TABLE1_GROUPS["dynamic"] + ("pole",), "static": TABLE1_GROUPS["static"]}
"""Every task's group: pole is a locomotion task, so dynamic."""
TABLE_ORDER: tuple[str, ...] = TABLE1_TASKS + EXTRA_TASKS
"""Task rows in the paper's Table 1 order, then the other tasks (reports sort by it)."""
_BY_NAME = {t.name: t for t in TASK_TABLE}

EPISODE_STEPS = 1000  # 20 s at 50 Hz
FRAME_SKIP = 10  # 10 x 2 ms physics steps per control step
ACTION_DIM = 19
MAX_RETURN = 1000.0  # per-step reward lies in [0, 1]
PAPER_BUDGET = 10_000_000


def check_task(task: str) -> HumanoidTask:
    """The task's facts; an unknown name raises an error that lists the valid ones."""
    try:
        return _BY_NAME[task]
    except (KeyError, TypeError):
        raise UnknownNameError("humanoid task", str(task), list(TASK_NAMES)) from None


def task_group(task: str) -> str:
    """``dynamic`` or ``static``: the task's group in the paper's Table 1."""
    name = check_task(task).name
    return next(g for g, names in TASK_GROUPS.items() if name in names)


def task_title(task: str) -> str:
    """The task's row title as the paper prints it: ``Walk``, ``Sit_Simple``."""
    return "_".join(part[:1].upper() + part[1:] for part in check_task(task).name.split("_"))

"""One run assembled from its config: the method, the visual observations, the envs, the scorer and the agent.

The one builder of a run's parts, for the three places that need them: training and resume (`TrainingSession`)
and every command that loads a trained run (`harness.trained.load_trained`: analyze, inspect, the probe of a
trained reward). Both build in the same order, the training order, so a run's RNG streams are consumed alike; what
differs for a loaded run (one env, a replay buffer of a few transitions, physics recorded on the evaluation env
rather than the training envs, the compiled model copied for renderers) is the ``loading`` flag's.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from stable_baselines3.common.vec_env import DummyVecEnv

from methods import RewardMethod
from runtime import agents as agent_lib
from runtime.config import RunConfig, check_views
from runtime.envs import SuccessReward, TrackedEnv
from runtime.observations import VisualEnv, VisualObservations, VisualVecEnv, build_visual
from runtime.video import VideoScorer
from tasks.base import TaskSpec


def build_method(cfg: RunConfig, task: TaskSpec) -> RewardMethod:
    """The run's reward method, from its registration (``cfg`` validated: its variant is one the method has)."""
    check_views(cfg, task)
    return cfg.method_info.cls(cfg, task)


def make_env_fn(task: TaskSpec, seed: int, record_physics: bool, sparse: bool,
                visual: VisualObservations | None = None) -> Any:
    """A factory of one tracked env (with a `FrameSource` below the tracking layer for visual observations)."""

    def _make() -> TrackedEnv:
        env = task.make_env(seed)
        if sparse:
            env = SuccessReward(env)
        if visual is not None:
            env = visual.wrap(env)
        return TrackedEnv(env, record_physics=record_physics, handles=task.handles)

    return _make


@dataclass
class RunParts:
    """What one run is made of, built but not trained or loaded."""

    method: RewardMethod
    visual: VisualObservations | None
    """Pixel observations (``obs.visual``): the agent sees concat(state, embedding); None for state observations."""
    vec: DummyVecEnv
    """The tracked training envs (one for a loaded run)."""
    env: DummyVecEnv | VisualVecEnv
    """What the agent steps: ``vec``, or its visual layer."""
    eval_env: TrackedEnv | VisualEnv
    eval_initial: dict[str, Any]
    """The evaluation env's snapshot as built, before anything touched it: every evaluation starts from it."""
    scorer: VideoScorer | None
    """The method's backbone behind a scorer (None: the method films nothing)."""
    agent: Any
    model: Any
    """The MjModel the scorer renders with (a loaded run's: a copy of the compiled model, taken before any reset)."""

    def close(self) -> None:
        """Close the envs and the scorer (the agent holds nothing else)."""
        self.env.close()
        self.eval_env.close()
        if self.scorer is not None:
            self.scorer.close()


def build_run_parts(cfg: RunConfig, task: TaskSpec, *, loading: bool = False, run_dir: Path | None = None,
                    record_physics: bool | None = None) -> RunParts:
    """The run's parts (see the module docstring). ``run_dir``: where the scorer records (training only);
    ``record_physics``: whether the evaluation env of a loaded run records physics (default: the method renders).
    A method that films builds its scorer here, so missing weights fail before anything trains or loads."""
    method = build_method(cfg, task)
    visual = build_visual(cfg.obs, task, cfg.render.visual)
    sparse = method.shape.sparse_task_reward
    if sparse and task.metric != "success":
        raise ValueError(f"variant {cfg.variant!r} trains on the sparse task reward and needs a task with a "
                         f"success flag; {task.key} has none")
    renders = method.needs_physics
    if loading:  # rollouts are read from the evaluation env; the training env only gives the agent its spaces
        fns = [make_env_fn(task, cfg.seed, False, False, visual)]
        eval_record = renders if record_physics is None else record_physics
    else:
        fns = [make_env_fn(task, cfg.seed + rank, renders, sparse, visual) for rank in range(cfg.env.n_envs)]
        eval_record = False
    vec = DummyVecEnv(fns)
    env: DummyVecEnv | VisualVecEnv = vec if visual is None else visual.vec_env(vec)
    tracked = make_env_fn(task, cfg.seed + cfg.eval.seed_offset, eval_record, False, visual)()
    eval_env: TrackedEnv | VisualEnv = tracked if visual is None else visual.single_env(tracked)
    eval_initial = eval_env.snapshot()
    # a loaded run renders on a copy of the compiled scene (MjModel copies are deep); training on env 0's model
    model = copy.copy(task.handles(tracked)[0]) if loading else task.handles(vec.envs[0])[0]
    scorer = None
    try:
        if method.filming is not None:
            scorer = (VideoScorer.filming(cfg, task, method.filming, model) if loading else
                      VideoScorer.filming(cfg, task, method.filming, model, run_dir=run_dir, record=cfg.render.record))
        # a loaded run's policy networks depend on neither the buffer nor the number of envs: a tiny buffer
        agent_cfg = replace(cfg.agent, buffer_size=min(cfg.agent.buffer_size, max(cfg.agent.batch_size, 16))) \
            if loading else cfg.agent
        agent = agent_lib.build_agent(agent_cfg, env, cfg.seed, cfg.steps or 0, cfg.env.n_envs,
                                      spec=agent_lib.agent_spec(cfg))
        method.setup(scorer.backbone.encode_text if scorer is not None else None)
    except BaseException:
        env.close()
        eval_env.close()
        if scorer is not None:
            scorer.close()
        raise
    return RunParts(method, visual, vec, env, eval_env, eval_initial, scorer, agent, model)

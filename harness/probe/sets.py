"""Probe sets: a fixed, graded set of episodes per task, made without training, with their ground truth.

Each episode is played in the harness's own env stack (`runtime.envs.TrackedEnv` recording physics states and
the reset's scene, exactly as a training run records what it films), so every method's views of a probe
episode are rendered as training would render them. Ground truth per episode: the success flag per step, the
dense task reward and the task's oracle progress per step (`TaskSpec.progress`). Sets are deterministic (seeded
envs, seeded noise, scripted experts) and cached under ``$MVR_HARNESS_CACHE/probe/`` by a key of the recipe, the
task and its env version.
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from core.fetch import cache_root
from harness.probe.policies import Behaviour, Policy, hold_policy, random_policy
from runtime.envs import TrackedEnv
from runtime.runs.io import atomic_write_bytes
from tasks import SUITES, get_suite
from tasks.base import TaskSpec
from tasks.suite import PROBE_FORMAT, ExpertFactory, ProbeKit, ProbeRecipe


@dataclass
class ProbeEpisode:
    """One probe episode: its behaviour, its seed, what happened, and what re-rendering it needs."""

    behaviour: str
    """`Behaviour.name` (``expert``, ``noisy-0.3``, ``stopped-0.50``, ``random``, ...)."""
    kind: str
    """`Behaviour.kind`."""
    seed: int
    """The env seed (``task.make_env(seed)``, reset once)."""
    observations: np.ndarray
    """float32[T, obs_dim]: s_0 ... s_{T-1}, the state each action was taken from."""
    final_observation: np.ndarray
    """float32[obs_dim]: the state after the last action."""
    task_rewards: np.ndarray
    """float32[T]: the env's dense reward of each transition."""
    successes: np.ndarray
    """float32[T]: the success flag after each transition (zeros where the task has none)."""
    progress: np.ndarray
    """float32[T]: the task's oracle progress of each observation (nan where the task has no oracle)."""
    physics: np.ndarray
    """float64[T, state_dim]: the physics state of each observation (`core.rendering.capture_state`)."""
    scene: dict[str, np.ndarray]
    """What the episode's reset wrote into the model (`core.rendering.capture_scene`)."""

    @property
    def length(self) -> int:
        return len(self.task_rewards)

    @property
    def success(self) -> bool:
        """The success flag at the final step (the harness's and the paper's success)."""
        return bool(self.successes[-1] > 0) if self.length else False

    @property
    def ever_succeeded(self) -> bool:
        return bool((self.successes > 0).any())

    @property
    def task_return(self) -> float:
        return float(np.sum(self.task_rewards, dtype=np.float64))

    @property
    def mean_progress(self) -> float:
        """The episode's progress: the mean over its steps of the oracle's (the return of a perfect progress
        reward); nan where the task has no oracle."""
        return float(np.mean(self.progress, dtype=np.float64)) if self.length else math.nan


def probe_kit(suite: str) -> ProbeKit:
    """The probe kit a suite registered (`tasks.suite.Suite.probe`); a suite without one fails saying so."""
    kit = get_suite(suite).probe
    if kit is None:
        with_kit = [n for n in SUITES.names() if SUITES.get(n).probe is not None]
        raise KeyError(f"suite {suite!r} registers no probe kit (Suite.probe); probe sets exist for: "
                       f"{', '.join(with_kit)}")
    return kit


def default_recipe(suite: str) -> ProbeRecipe:
    """The recipe a suite's probe plays by default (`ProbeKit.recipe`)."""
    return probe_kit(suite).recipe


@dataclass
class ProbeSet:
    """A task's probe episodes with the recipe and versions that made them."""

    task: str
    """``suite/name``."""
    recipe: ProbeRecipe
    episodes: list[ProbeEpisode]
    env_version: str = ""
    notes: list[str] = field(default_factory=list)
    """What a reader should know (seeds whose expert failed, a weaker set)."""

    def behaviours(self) -> list[str]:
        return list(dict.fromkeys(e.behaviour for e in self.episodes))


Wrap = Callable[[Any], Any]
"""``wrap(env) -> env``: a layer put below the tracking layer (tests: a live-frame recorder)."""


def play(task: TaskSpec, seed: int, policy: Policy, behaviour: Behaviour, *, max_steps: int | None = None,
         wrap: Wrap | None = None) -> ProbeEpisode:
    """One episode of ``policy`` on ``task.make_env(seed)`` through the training env stack, recorded."""
    from gymnasium.wrappers import TimeLimit

    env = task.make_env(seed)
    if max_steps is not None:
        env = TimeLimit(env, max_steps)
    if wrap is not None:
        env = wrap(env)
    tracked = TrackedEnv(env, record_physics=True, handles=task.handles)
    try:
        obs, _ = tracked.reset()
        succeeded, record = False, None
        while record is None:
            obs, _, terminated, truncated, info = tracked.step(policy(np.asarray(obs), succeeded))
            succeeded = bool(info.get("success", 0.0) > 0)
            record = info.get("episode_record") if (terminated or truncated) else None
            if (terminated or truncated) and record is None:
                raise RuntimeError(f"{task.key}: the episode ended without an episode record")
    finally:
        tracked.close()
    observations = np.asarray(record["observations"], np.float32)
    progress = (np.asarray(task.progress(observations), np.float32) if task.progress is not None
                else np.full(len(observations), np.nan, np.float32))
    return ProbeEpisode(behaviour.name, behaviour.kind, int(seed), observations, np.asarray(obs, np.float32),
                        np.asarray(record["task_rewards"], np.float32), np.asarray(record["successes"], np.float32),
                        progress, np.asarray(record["physics"], np.float64),
                        {k: np.asarray(v) for k, v in (record["scene"] or {}).items()})


def first_success(ep: ProbeEpisode) -> int | None:
    hits = np.flatnonzero(ep.successes > 0)
    return int(hits[0]) if len(hits) else None


def expert_set(task: TaskSpec, recipe: ProbeRecipe, expert: ExpertFactory, wrap: Wrap | None = None) -> ProbeSet:
    """An expert-led set (a suite with a scripted expert, CW10): experts (successes), the expert stopped early, the
    noisy expert, random actions."""
    steps = recipe.max_steps
    out: list[ProbeEpisode] = []
    notes: list[str] = []
    experts: list[ProbeEpisode] = []
    failed: list[int] = []
    for seed in range(recipe.seed, recipe.seed + recipe.expert_tries):
        if len(experts) >= recipe.experts:
            break
        ep = play(task, seed, expert(task, np.random.default_rng(seed)), Behaviour("expert"), max_steps=steps,
                  wrap=wrap)
        if ep.success:
            experts.append(ep)
        else:
            ep.behaviour = "expert-failed"
            out.append(ep)
            failed.append(seed)
    if failed:
        notes.append(f"the scripted expert failed on seed(s) {', '.join(map(str, failed))}: kept as expert-failed")
    if len(experts) < recipe.experts:
        notes.append(f"only {len(experts)} of {recipe.experts} expert episodes succeeded in "
                     f"{recipe.expert_tries} seeds")
    out = experts + out
    for ep in experts[: recipe.stopped_seeds]:
        hit = first_success(ep)
        assert hit is not None  # a kept expert succeeded
        for q in recipe.stops:
            b = Behaviour("stopped", stop=q)
            policy = expert(task, np.random.default_rng(ep.seed), stop_at=int(q * (hit + 1)))
            out.append(play(task, ep.seed, policy, b, max_steps=steps, wrap=wrap))
    base = recipe.seed + recipe.expert_tries
    for i, sigma in enumerate(recipe.noises):
        for k in range(recipe.noisy_seeds):
            seed = base + 100 * (i + 1) + k
            rng = np.random.default_rng([seed, 1])
            out.append(play(task, seed, expert(task, rng, noise=sigma), Behaviour("noisy", noise=sigma),
                            max_steps=steps, wrap=wrap))
    for k in range(recipe.random):
        seed = base + 1000 + k
        out.append(play(task, seed, random_policy(task.action_dim, np.random.default_rng([seed, 2])),
                        Behaviour("random"), max_steps=steps, wrap=wrap))
    return ProbeSet(task.key, recipe, out, task.env_version, notes)


def hold_set(task: TaskSpec, recipe: ProbeRecipe, hold: Callable[[TaskSpec, Any], np.ndarray],
             wrap: Wrap | None = None) -> ProbeSet:
    """A hold-led set (a suite without an expert, humanoid): zero action, the start pose held, the hold with noise,
    random actions."""
    env = task.make_env(recipe.seed)
    pose = hold(task, task.handles(env)[0])
    env.close()
    steps, out = recipe.max_steps, []
    plan: list[tuple[Behaviour, int, Callable[[np.random.Generator], Policy]]] = []
    seed = recipe.seed
    for _ in range(recipe.passive):
        plan.append((Behaviour("passive"), seed, lambda rng: hold_policy(np.zeros_like(pose), rng)))
        seed += 1
    for _ in range(recipe.holds):
        plan.append((Behaviour("hold"), seed, lambda rng: hold_policy(pose, rng)))
        seed += 1
    for sigma in recipe.noises:
        for _ in range(recipe.noisy_seeds):
            plan.append((Behaviour("hold-noisy", noise=sigma), seed,
                         lambda rng, s=sigma: hold_policy(pose, rng, s)))  # type: ignore[misc]
            seed += 1
    for _ in range(recipe.random):
        plan.append((Behaviour("random"), seed, lambda rng: random_policy(task.action_dim, rng)))
        seed += 1
    for behaviour, s, make in plan:
        out.append(play(task, s, make(np.random.default_rng([s, 3])), behaviour, max_steps=steps, wrap=wrap))
    return ProbeSet(task.key, recipe, out, task.env_version, [])


def generate(task: TaskSpec, recipe: ProbeRecipe | None = None, wrap: Wrap | None = None) -> ProbeSet:
    """Play ``task``'s probe set (no cache) from its suite's probe kit: expert-led where the suite has a scripted
    expert, else hold-led."""
    kit = probe_kit(task.suite)
    recipe = recipe or kit.recipe
    if kit.expert is not None:
        played = expert_set(task, recipe, kit.expert, wrap)
    elif kit.hold is not None:
        played = hold_set(task, recipe, kit.hold, wrap)
    else:
        raise KeyError(f"suite {task.suite!r}: its probe kit has neither an expert nor a pose hold to play")
    if kit.note:
        played.notes.append(kit.note)
    return played


# --- the cache: one .npz per set, arrays plus a JSON header, written atomically, loaded without pickle ----------

EPISODE_ARRAYS = ("observations", "final_observation", "task_rewards", "successes", "progress", "physics")


def cache_path(task: TaskSpec, recipe: ProbeRecipe, root: Path | None = None) -> Path:
    """Where ``task``'s set of ``recipe`` is cached: ``<root or $MVR_HARNESS_CACHE/probe>/<suite>/<task>/<key>.npz``."""
    base = Path(root) if root is not None else cache_root() / "probe"
    return base / task.suite / task.name / f"{recipe.key(task)}.npz"


def save_set(probe: ProbeSet, path: Path) -> None:
    arrays: dict[str, np.ndarray] = {}
    header: dict[str, Any] = {"format": PROBE_FORMAT, "task": probe.task, "env_version": probe.env_version,
                              "recipe": asdict(probe.recipe), "notes": probe.notes, "episodes": []}
    for i, ep in enumerate(probe.episodes):
        for name in EPISODE_ARRAYS:
            arrays[f"{i}/{name}"] = getattr(ep, name)
        for k, v in ep.scene.items():
            arrays[f"{i}/scene/{k}"] = v
        header["episodes"].append({"behaviour": ep.behaviour, "kind": ep.kind, "seed": ep.seed,
                                   "scene": sorted(ep.scene)})
    arrays["header"] = np.array(json.dumps(header))
    buf = io.BytesIO()
    np.savez(buf, **arrays)  # type: ignore[arg-type]  # (mypy matches ** to allow_pickle: bool)
    atomic_write_bytes(path, buf.getvalue())


def load_set(path: Path) -> ProbeSet:
    """A cached set; a file of another format or a damaged one raises ValueError naming it."""
    try:
        with np.load(path, allow_pickle=False) as z:
            header = json.loads(str(z["header"]))
            if header.get("format") != PROBE_FORMAT:
                raise ValueError(f"format {header.get('format')}, this harness writes {PROBE_FORMAT}")
            episodes = []
            for i, e in enumerate(header["episodes"]):
                a = {name: np.array(z[f"{i}/{name}"]) for name in EPISODE_ARRAYS}
                scene = {k: np.array(z[f"{i}/scene/{k}"]) for k in e["scene"]}
                episodes.append(ProbeEpisode(e["behaviour"], e["kind"], int(e["seed"]), scene=scene, **a))
    except (OSError, KeyError, ValueError, json.JSONDecodeError) as err:
        raise ValueError(f"probe set {path} does not load ({type(err).__name__}: {err}); "
                         "delete it to regenerate") from None
    r = dict(header["recipe"])
    recipe = ProbeRecipe(**{**r, "stops": tuple(r["stops"]), "noises": tuple(r["noises"])})
    return ProbeSet(header["task"], recipe, episodes, header["env_version"], list(header["notes"]))


def probe_set(task: TaskSpec, recipe: ProbeRecipe | None = None, *, root: Path | None = None, refresh: bool = False,
              log: Callable[[str], Any] = print) -> ProbeSet:
    """``task``'s probe set from the cache, played and cached first when absent (or ``refresh``)."""
    recipe = recipe or default_recipe(task.suite)
    path = cache_path(task, recipe, root)
    if path.is_file() and not refresh:
        try:
            return load_set(path)
        except ValueError as err:
            log(f"[probe] {err}: regenerating")
    log(f"[probe] {task.key}: playing its probe set (cached at {path})")
    probe = generate(task, recipe)
    save_set(probe, path)
    return probe

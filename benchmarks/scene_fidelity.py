"""Do re-rendered frames show what happened? Frames drawn from episode records vs live renders, per task.

Two envs, random actions, episodes cut to ``--steps`` steps (so each env auto-resets), every step of every
episode from one view at the paper's 224 x 224. Three renders of each recorded state:
- ``live``: the env at that instant (a copy of its data, kinematics on a copy of its model made after the reset);
- ``scene``: the harness's render: the recorded state drawn in the episode's recorded scene on a renderer's own
  model copy (`core.rendering.capture_scene`);
- ``before``: a render without the episode's scene: env 0's live model as it is when the episode is scored
  (DummyVecEnv has already auto-reset it; other envs' episodes drawn on env 0's model).
Prints, per task, the episodes whose frames all match live (max |diff| <= 2) and the worst max |diff|.

    .venv/bin/python benchmarks/scene_fidelity.py [--suite cw10] [--tasks a,b] [--steps 20] [--view az090]
"""

from __future__ import annotations

import argparse
import copy
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import core  # noqa: E402,F401,I001  (chooses MUJOCO_GL before mujoco is imported)
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from gymnasium.wrappers import TimeLimit  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

import tasks  # noqa: E402
from core.rendering import SceneRenderer  # noqa: E402
from runtime.envs import TrackedEnv  # noqa: E402

SIZE = 224
TOL = 2


def measure(task: object, steps: int, view: str, n_steps: int) -> dict[str, object]:
    """Episodes matching live and the worst difference, for the harness's renders and the scene-less ones."""
    envs = [TrackedEnv(TimeLimit(task.make_env(r), steps), record_physics=True, handles=task.handles)
            for r in (0, 1)]
    vec = DummyVecEnv([lambda e=e: e for e in envs])
    live_frames: dict[tuple[int, int], list[np.ndarray]] = {}
    counts = [0, 0]
    renderers: dict[int, SceneRenderer] = {}

    def draw_live(rank: int) -> None:  # a fresh copy of the live model after each reset: its scene as it is
        model, data = task.handles(envs[rank])
        if counts[rank] not in {k[1] for k in live_frames if k[0] == rank}:
            if rank in renderers:
                renderers[rank].close()
            renderers[rank] = SceneRenderer(model, task.camera_rig, SIZE, SIZE)
        d = copy.copy(data)
        mujoco.mj_forward(renderers[rank].model, d)
        live_frames.setdefault((rank, counts[rank]), []).append(renderers[rank].render(view, data=d))

    env0_model = task.handles(envs[0])[0]
    scorer = SceneRenderer(env0_model, task.camera_rig, SIZE, SIZE)  # the harness: its own copy, scenes applied
    rng = np.random.default_rng(0)
    vec.seed(0)
    vec.reset()
    for r in (0, 1):
        draw_live(r)
    out = {"episodes": 0, "scene_ok": 0, "before_ok": 0, "scene_max": 0, "before_max": 0}
    for _ in range(n_steps):
        _, _, dones, infos = vec.step(rng.uniform(-1, 1, (2, *vec.action_space.shape)).astype(np.float32))
        for rank, info in enumerate(infos):
            rec = info.get("episode_record")
            if rec is not None:
                live = np.stack(live_frames.pop((rank, counts[rank]))[: len(rec["physics"])])
                now = scorer.render_states(rec["physics"], view, rec["scene"])
                old = []
                with SceneRenderer(env0_model, task.camera_rig, SIZE, SIZE) as before:  # env 0's model now
                    for s in rec["physics"]:
                        before.set_state(s)
                        old.append(before.render(view))
                d_now = int(np.abs(now.astype(int) - live.astype(int)).max())
                d_old = int(np.abs(np.stack(old).astype(int) - live.astype(int)).max())
                out["episodes"] += 1
                out["scene_ok"] += d_now <= TOL
                out["before_ok"] += d_old <= TOL
                out["scene_max"] = max(out["scene_max"], d_now)
                out["before_max"] = max(out["before_max"], d_old)
                counts[rank] += 1
            draw_live(rank)
    scorer.close()
    for r in renderers.values():
        r.close()
    vec.close()
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--suite", default="cw10")
    p.add_argument("--tasks", default="", help="comma-separated; default: the suite's tasks")
    p.add_argument("--steps", type=int, default=20, help="steps per episode")
    p.add_argument("--episodes", type=int, default=2, help="episodes per env")
    p.add_argument("--view", default="az090")
    args = p.parse_args()
    names = args.tasks.split(",") if args.tasks else [t.name for t in tasks.suite_tasks(args.suite)]
    print("| task | episodes | harness: match live | harness: worst max diff | before: match live | "
          "before: worst max diff |\n|---|---:|---:|---:|---:|---:|")
    t0 = time.time()
    for name in names:
        task = tasks.get_task(args.suite, name).configured()
        m = measure(task, args.steps, args.view, args.steps * args.episodes)
        print(f"| {name} | {m['episodes']} | {m['scene_ok']} | {m['scene_max']} | {m['before_ok']} | "
              f"{m['before_max']} |", flush=True)
    print(f"({time.time() - t0:.0f} s; {SIZE}x{SIZE}, view {args.view}, {args.steps}-step episodes, 2 envs)")


if __name__ == "__main__":
    main()

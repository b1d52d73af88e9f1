"""HumanoidBench physics: passive and random-policy returns, and env speed, for both H1 models.

For ``h1_model`` in (humanoidbench, menagerie) and each of the nine Table 1 tasks:
- passive returns: mean episode return over ``--passive-seeds`` seeded resets with the zero action (ctrl = the
  middle of each servo's range) and with the hold-keyframe action (ctrl = the keyframe's joint positions);
- random policy: mean ± std episode return over ``--episodes`` episodes (reset(seed=s), s = 0..N-1; actions
  uniform(-1, 1) from ``numpy.random.default_rng(1000 + s)``), episodes until termination or 1000 steps;
- speed: control steps/s of the same random actions, resets included, measured in the same loop.

The ankle mesh resolves as for training (``MVR_HARNESS_ASSETS`` or the cache). Prints markdown tables.

    .venv/bin/python benchmarks/humanoid_fidelity.py [--episodes 100]
"""

from __future__ import annotations

import argparse
import datetime
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tasks.humanoid.env import H1Env  # noqa: E402
from tasks.humanoid.robot import H1_MODELS, STAND_JOINTS  # noqa: E402

NINE = ("walk", "run", "stair", "slide", "stand", "sit_simple", "sit_hard", "balance_simple", "balance_hard")
# HumanoidBench's own envs (commit 791405f) on mujoco 3.3.0, 5 seeded resets (measured with that repository's code):
# zero action / hold-keyframe action.
HB_PASSIVE = {"stand": (34.3, 54.9), "walk": (6.3, 9.7), "run": (6.2, 9.6), "stair": (8.3, 11.5),
              "slide": (8.3, 11.5), "sit_simple": (617.1, 647.2), "sit_hard": (6.6, 6.4),
              "balance_simple": (34.9, 48.2), "balance_hard": (27.8, 42.4)}


def episode(env: H1Env, seed: int, actions: np.ndarray | None, fixed: np.ndarray | None) -> tuple[float, int]:
    """(return, steps) of one episode from ``reset(seed=seed)`` with per-step ``actions`` or a ``fixed`` one."""
    env.reset(seed=seed)
    total, steps = 0.0, 0
    while True:
        a = fixed if actions is None else actions[steps]
        _, r, terminated, truncated, _ = env.step(a)
        total += r
        steps += 1
        if terminated or truncated:
            return total, steps


def hold_action(env: H1Env) -> np.ndarray:
    """The action whose ctrl equals the keyframe's joint positions."""
    return ((np.asarray(STAND_JOINTS) - env._ctrl_mid) / env._ctrl_half).astype(np.float32)


def measure(model: str, task: str, episodes: int, passive_seeds: int) -> dict[str, float]:
    env = H1Env(task, seed=0, h1_model=model)
    zero = np.zeros(19, np.float32)
    hold = hold_action(env)
    out = {"zero": float(np.mean([episode(env, s, None, zero)[0] for s in range(passive_seeds)])),
           "hold": float(np.mean([episode(env, s, None, hold)[0] for s in range(passive_seeds)]))}
    returns, steps = [], 0
    start = time.perf_counter()
    for s in range(episodes):
        actions = np.random.default_rng(1000 + s).uniform(-1, 1, (1000, 19)).astype(np.float32)
        ret, n = episode(env, s, actions, None)
        returns.append(ret)
        steps += n
    elapsed = time.perf_counter() - start
    out.update(random_mean=float(np.mean(returns)), random_std=float(np.std(returns)), steps=steps,
               steps_per_s=steps / elapsed)
    env.close()
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--episodes", type=int, default=100, help="random-policy episodes per task and model")
    p.add_argument("--passive-seeds", type=int, default=5, help="seeded resets per passive baseline")
    p.add_argument("--tasks", nargs="*", default=list(NINE))
    args = p.parse_args()
    import mujoco

    print(f"date {datetime.date.today()}, mujoco {mujoco.__version__}, episodes {args.episodes}, "
          f"passive seeds {args.passive_seeds}", flush=True)
    res: dict[tuple[str, str], dict[str, float]] = {}
    for task in args.tasks:
        for model in H1_MODELS:
            res[model, task] = r = measure(model, task, args.episodes, args.passive_seeds)
            print(f"  {task:15s} {model:13s} {r}", file=sys.stderr, flush=True)

    print("\n| task | zero: humanoidbench model | zero: menagerie | zero: HumanoidBench | hold: humanoidbench model "
          "| hold: menagerie | hold: HumanoidBench |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for task in args.tasks:
        hb, me = res["humanoidbench", task], res["menagerie", task]
        ref = HB_PASSIVE.get(task, (float("nan"),) * 2)
        print(f"| {task} | {hb['zero']:.1f} | {me['zero']:.1f} | {ref[0]:.1f} | {hb['hold']:.1f} | {me['hold']:.1f} "
              f"| {ref[1]:.1f} |")
    print(f"\n| task | random return, humanoidbench model ({args.episodes} ep.) | random return, menagerie "
          "| steps/s, humanoidbench model | steps/s, menagerie | mesh-contact cost |")
    print("|---|---:|---:|---:|---:|---:|")
    for task in args.tasks:
        hb, me = res["humanoidbench", task], res["menagerie", task]
        print(f"| {task} | {hb['random_mean']:.2f} ± {hb['random_std']:.2f} | {me['random_mean']:.2f} ± "
              f"{me['random_std']:.2f} | {hb['steps_per_s']:.0f} | {me['steps_per_s']:.0f} | "
              f"{me['steps_per_s'] / hb['steps_per_s']:.2f}x |")
    hb_all = sum(res["humanoidbench", t]["steps"] for t in args.tasks) / sum(
        res["humanoidbench", t]["steps"] / res["humanoidbench", t]["steps_per_s"] for t in args.tasks)
    me_all = sum(res["menagerie", t]["steps"] for t in args.tasks) / sum(
        res["menagerie", t]["steps"] / res["menagerie", t]["steps_per_s"] for t in args.tasks)
    print(f"\nall tasks: {hb_all:.0f} steps/s (humanoidbench model) vs {me_all:.0f} (menagerie): "
          f"mesh contacts cost {me_all / hb_all:.2f}x")


if __name__ == "__main__":
    main()

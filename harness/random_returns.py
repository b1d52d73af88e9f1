"""Measure the returns of a uniform random policy per task, the R_random of HumanoidBench's normalisation.

    python -m harness.random_returns --suite humanoid --episodes 20      # writes reports/baselines/random-policy.json

Each task's env (default env options, as a run builds it) is reset with seeds ``seed, seed + 1, ...``; every
action is drawn uniformly from the action space by a generator seeded once per task. The table keeps the
mean, std and count of the episode returns with the env version, command, date and git commit, and merges
into an existing file (other suites and tasks are kept), so one suite can be remeasured alone.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from reports.normalisation import RANDOM_RETURNS
from runtime.runs import atomic_write_json, git_commit
from tasks import get_task, suite_tasks


def random_episode_returns(suite: str, task: str, episodes: int, seed: int = 0) -> list[float]:
    """Returns of ``episodes`` uniform-random episodes of ``suite/task`` (env seeds seed, seed + 1, ...)."""
    spec = get_task(suite, task).configured()
    env = spec.make_env(seed)
    rng = np.random.default_rng([seed, 0x52414E44])
    low, high = env.action_space.low, env.action_space.high
    out = []
    try:
        for ep in range(episodes):
            env.reset(seed=seed + ep)
            total, done = 0.0, False
            while not done:
                _, reward, terminated, truncated, _ = env.step(rng.uniform(low, high).astype(np.float32))
                total += float(reward)
                done = bool(terminated or truncated)
            out.append(total)
    finally:
        env.close()
    return out


def measure(suite: str, tasks: Sequence[str], episodes: int, seed: int = 0, log: Any = print) -> dict[str, Any]:
    """``{"suite/task": {"mean", "std", "episodes", "env_version"}}`` for each task."""
    table = {}
    for task in tasks:
        t0 = time.time()
        returns = random_episode_returns(suite, task, episodes, seed)
        spec = get_task(suite, task).configured()
        table[f"{suite}/{task}"] = {"mean": round(float(np.mean(returns)), 3), "std": round(float(np.std(returns)), 3),
                                    "episodes": len(returns), "env_version": spec.env_version}
        log(f"{suite}/{task}: random return {np.mean(returns):.1f} ± {np.std(returns):.1f} "
            f"({len(returns)} episodes, {time.time() - t0:.0f} s)")
    return table


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--suite", default="humanoid")
    p.add_argument("--tasks", default="", help="comma-separated (default: every task of the suite)")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=str(RANDOM_RETURNS))
    a = p.parse_args(argv)
    if a.episodes < 1:
        p.error(f"--episodes must be >= 1, got {a.episodes}")
    tasks = [t for t in a.tasks.split(",") if t] or [t.name for t in suite_tasks(a.suite)]
    table = measure(a.suite, tasks, a.episodes, a.seed)
    out = Path(a.out)
    data = json.loads(out.read_text()) if out.is_file() else {}
    data.setdefault("tasks", {}).update(table)
    data.update({
        "what": "mean return of a uniform random policy per task (R_random of (R - R_random) / (bar - R_random))",
        "command": "python -m harness.random_returns " + " ".join(argv if argv is not None else sys.argv[1:]),
        "date": dt.date.today().isoformat(), "git_commit": git_commit().get("commit"), "seed": a.seed,
    })
    data["tasks"] = dict(sorted(data["tasks"].items()))
    atomic_write_json(out, data)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

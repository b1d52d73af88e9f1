"""The default H1 model against HumanoidBench's own recorded transitions (spec section 3b), the menagerie
option, and the missing ankle-mesh asset failing a humanoid run at once."""

from __future__ import annotations

import time
from pathlib import Path

import mujoco
import numpy as np
import pytest

import core.assets as assets
import tasks
from harness.cli import main
from tasks.humanoid import HumanoidConfig
from tasks.humanoid.catalog import TASK_TABLE
from tasks.humanoid.env import H1Env

# HumanoidBench's recorded transitions ship with the tests (tests/data/humanoidbench/README.md), the ankle mesh with
# the package (core/data/humanoidbench/): these tests run in any clone, offline.
FIXTURE = Path(__file__).resolve().parents[1] / "data" / "humanoidbench" / "h1_transitions.npz"
NINE = ("stand", "walk", "run", "stair", "slide", "sit_simple", "sit_hard", "balance_simple", "balance_hard")
MAX_DQPOS, MAX_DREWARD = 1e-4, 5e-5

@pytest.fixture(scope="module")
def transitions() -> dict[str, np.ndarray]:
    with np.load(FIXTURE) as z:
        return {k: z[k] for k in z.files}


def replay(env: H1Env, rows: dict[str, np.ndarray], task: str) -> tuple[float, float, int]:
    """(max |dqpos|, max |dreward|, termination mismatches) of stepping each recorded state once."""
    m, d = env.model, env.data
    dq = dr = 0.0
    mismatches = 0
    for i in range(len(rows[f"{task}/reward"])):
        d.qpos[:], d.qvel[:] = rows[f"{task}/qpos"][i], rows[f"{task}/qvel"][i]
        d.qacc_warmstart[:] = rows[f"{task}/qacc_warmstart"][i]
        mujoco.mj_forward(m, d)
        _, reward, terminated, _, _ = env.step(rows[f"{task}/action"][i])
        dq = max(dq, float(np.abs(d.qpos - rows[f"{task}/qpos_next"][i]).max()))
        dr = max(dr, abs(reward - float(rows[f"{task}/reward"][i])))
        mismatches += int(terminated != bool(rows[f"{task}/terminated"][i]))
    return dq, dr, mismatches


@pytest.mark.parametrize("task", NINE)
def test_matches_humanoidbench_transitions(task: str, transitions: dict[str, np.ndarray]) -> None:
    env = H1Env(task, seed=0)
    assert env.model.nq == transitions[f"{task}/qpos"].shape[1]
    dq, dr, mismatches = replay(env, transitions, task)
    assert dq <= MAX_DQPOS and dr <= MAX_DREWARD and mismatches == 0, (task, dq, dr, mismatches)


def test_fixture_covers_the_nine_tasks(transitions: dict[str, np.ndarray]) -> None:
    assert set(NINE) <= {t.name for t in TASK_TABLE}
    assert all(len(transitions[f"{task}/reward"]) > 100 for task in NINE)


def test_humanoidbench_contacts_and_inertia() -> None:
    m = H1Env("stand", seed=0).model
    robot = [i for i in range(m.ngeom) if m.geom_bodyid[i] != 0]
    colliding = [i for i in robot if m.geom_contype[i] or m.geom_conaffinity[i]]
    kinds = {m.body(m.geom_bodyid[i]).name: int(m.geom_type[i]) for i in colliding}
    assert len(colliding) == 20 and len(kinds) == 20  # one collision geom on each of the 20 links
    assert all(t == mujoco.mjtGeom.mjGEOM_CYLINDER for b, t in kinds.items() if b.endswith("hip_yaw_link"))
    assert all(t == mujoco.mjtGeom.mjGEOM_MESH for b, t in kinds.items() if not b.endswith("hip_yaw_link"))
    assert all(m.geom_group[i] == 3 for i in colliding) and m.nexclude == 0
    ankle = m.body("left_ankle_link").id
    assert m.body_mass[ankle] == pytest.approx(0.552448)
    assert tuple(m.body_ipos[ankle]) == pytest.approx((0.048568, 0.0, -0.045609))
    assert float(m.body_subtreemass[1]) == pytest.approx(51.650, abs=1e-3)


def test_menagerie_option_builds_and_is_recorded(transitions: dict[str, np.ndarray]) -> None:
    spec = tasks.get_task("humanoid", "stand")
    default = spec.configured(HumanoidConfig())
    menagerie = spec.configured(HumanoidConfig(h1_model="menagerie"))
    assert "humanoidbench" in default.env_version and "menagerie" in menagerie.env_version
    assert default.env_version != menagerie.env_version and default.env_version == spec.env_version
    env = menagerie.make_env(0)
    assert env.unwrapped.h1_model == "menagerie" and env.unwrapped.model.nexclude == 2
    dq, _, _ = replay(env.unwrapped, transitions, "stand")
    assert dq > 100 * MAX_DQPOS  # a different physics: far from HumanoidBench's transitions
    cw10 = tasks.get_task("cw10", "window-close")
    assert cw10.configured(HumanoidConfig(h1_model="menagerie")) is cw10  # other suites ignore the H1 fields


def test_missing_ankle_mesh_fails_the_run_at_once(monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.delenv(assets.ASSETS_ENV, raising=False)
    monkeypatch.setenv(assets.CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.setattr(assets, "PACKAGE_DATA", tmp_path / "no-package-data")  # as if the shipped copy were lost
    out = tmp_path / "runs"
    start = time.monotonic()
    rc = main(["run", "--suite", "humanoid", "--task", "stand", "--steps", "2000", "--out", str(out)])
    elapsed = time.monotonic() - start
    err = capsys.readouterr().err
    assert rc == 2 and elapsed < 5.0
    assert err.count("\n") == 1 and "harness assets fetch humanoidbench/h1_ankle_link.stl" in err
    assert str(tmp_path / "cache" / "assets" / "humanoidbench" / "h1_ankle_link.stl") in err
    assert not out.exists()
    # the menagerie option needs no asset: it gets past resolution (checked without training)
    spec = tasks.get_task("humanoid", "stand").configured(HumanoidConfig(h1_model="menagerie"))
    assert "menagerie" in spec.env_version


def test_meta_records_the_model_and_check_refuses_mixing(tmp_path: Path) -> None:
    import json

    from reports.report import check_runs
    from runtime.config import resolve_config
    from runtime.runs import RunDir, run_dir

    versions = {}
    for seed, model in ((0, "humanoidbench"), (1, "menagerie")):
        cfg = resolve_config({"steps": 1000, "out": str(tmp_path), "suite": "humanoid", "task": "stand",
                              "seed": seed, "env.h1_model": model})
        run = RunDir(run_dir(cfg))
        run.create(cfg, tasks.get_task(cfg.suite, cfg.task).configured(cfg.suite_config))
        (run.path / "eval.csv").write_text("step,return_mean,return_std,success_rate,episodes\n1000,5.0,1.0,0.0,2\n")
        versions[model] = json.loads((run.path / "meta.json").read_text())["env_version"]
    assert "humanoidbench-h1_pos" in versions["humanoidbench"] and "menagerie" in versions["menagerie"]
    problems = check_runs(tmp_path, require_complete=False)
    assert any("humanoid/stand/task-only mixes env versions" in p for p in problems), problems

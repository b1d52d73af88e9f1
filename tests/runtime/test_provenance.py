"""meta.json (schema 2): the task and method entries the harness writes are what reports read; old runs migrate."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import pytest

from harness.migrate import backfill_meta, main
from methods import METHODS
from reports import MetaError, build_report, load_runs
from runtime.config import resolve_config
from runtime.runs import META_SCHEMA, RunDir, run_dir
from tasks import get_task


def _run(tmp_path: Path, **settings: object) -> tuple[RunDir, object]:
    cfg = resolve_config({"steps": 1000, "out": str(tmp_path), **settings})
    run = RunDir(run_dir(cfg))
    run.create(cfg, get_task(cfg.suite, cfg.task))
    (run.path / "eval.csv").write_text("step,return_mean,return_std,success_rate,episodes\n1000,640.0,1.0,0.0,2\n")
    return run, cfg


def test_meta_json_carries_task_and_method_facts(tmp_path: Path) -> None:
    run, cfg = _run(tmp_path, method="mvr", suite="humanoid", task="sit_simple", variant="views-2", label="w=0.5")
    meta = json.loads((run.path / "meta.json").read_text())
    spec = get_task("humanoid", "sit_simple")
    assert meta["schema"] == META_SCHEMA and meta["env_version"] == spec.env_version
    task = meta["task"]
    assert {k: task[k] for k in ("suite", "name", "key", "title", "domain", "group", "metric", "max_return",
                                 "success_bar", "paper_budget", "episode_steps", "env_version")} == {
        "suite": "humanoid", "name": "sit_simple", "key": "humanoid/sit_simple", "title": "Sit_Simple",
        "domain": "humanoid", "group": "static", "metric": "return", "max_return": 1000.0, "success_bar": 750.0,
        "paper_budget": spec.paper_budget, "episode_steps": spec.episode_steps, "env_version": spec.env_version}
    assert task["suite_tasks"] == ["walk", "run", "stair", "slide", "stand", "sit_simple", "sit_hard",
                                   "balance_simple", "balance_hard", "pole"]  # Table 1's order, then pole
    assert task["order"] == 5
    info = METHODS.info("mvr")
    assert meta["method"] == {"name": "mvr", "title": info.title, "order": info.order, "variant": "views-2",
                              "label": "w=0.5", "column": "views-2+w=0.5"}
    assert run.path.parent.name == "views-2+w=0.5"
    if hasattr(os, "sched_getaffinity"):
        assert meta["machine"]["cpu_affinity"] == sorted(os.sched_getaffinity(0))
    (rec,) = load_runs(tmp_path)  # what reports read
    assert (rec.variant, rec.label, rec.method_title) == ("views-2+w=0.5", "mvr/views-2+w=0.5", info.title)
    assert rec.info == {"metric": "return", "max_return": 1000.0, "success_bar": 750.0}


def test_cw10_facts_and_a_resume_keeps_the_creation_record(tmp_path: Path) -> None:
    run, cfg = _run(tmp_path, method="task-only", suite="cw10", task="push")
    first = json.loads((run.path / "meta.json").read_text())
    assert first["task"]["metric"] == "success" and first["task"]["max_return"] is None
    assert first["task"]["domain"] == "metaworld" and first["task"]["suite_tasks"][6] == "push"
    assert first["method"]["column"] is None and first["method"]["title"] == METHODS.info("task-only").title
    run.create(cfg, get_task("cw10", "push"))
    meta = json.loads((run.path / "meta.json").read_text())
    assert meta["created"] == first["created"] and meta["task"] == first["task"]
    (resume,) = meta["resumed"]
    assert "task" not in resume and "method" not in resume and resume["env_version"] == first["env_version"]


def _old_style(run: RunDir, variant: str | None = None) -> None:
    """Make the run look written before schema 2: no task/method entries, variant and label joined."""
    meta = json.loads((run.path / "meta.json").read_text())
    for key in ("schema", "task", "method"):
        del meta[key]
    (run.path / "meta.json").write_text(json.dumps(meta))
    cfg = json.loads(run.config_path.read_text())
    cfg.pop("label", None)
    cfg["variant"] = variant
    run.config_path.write_text(json.dumps(cfg))


def test_runs_before_schema_2_fail_clearly_and_migrate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run, _ = _run(tmp_path, method="task-only", suite="humanoid", task="walk", label="agent=sac")
    _old_style(run, variant="default+agent=sac")
    with pytest.raises(MetaError, match=re.escape(f"{run.path / 'meta.json'}: no 'task' entry (written before ")
                       + f".*python -m harness.migrate {re.escape(str(tmp_path))}`"):
        build_report(tmp_path, None)
    assert main([str(tmp_path), "--dry-run"]) == 0 and "would add task/method facts" in capsys.readouterr().out
    assert "task" not in json.loads((run.path / "meta.json").read_text())
    assert main([str(tmp_path)]) == 0
    meta = json.loads((run.path / "meta.json").read_text())
    assert meta["schema"] == META_SCHEMA and meta["migrated"]["added"] == ["method", "task"]
    assert meta["method"]["variant"] is None and meta["method"]["label"] == "agent=sac"
    assert meta["method"]["column"] == "default+agent=sac" == run.path.parent.name
    assert not backfill_meta(run.path)  # nothing left to add
    res = build_report(tmp_path, None, reps=50)
    assert res.suites["humanoid"].table.cells[("walk", "task-only/default+agent=sac")].mean == 640.0


def test_a_resume_adds_the_entries_to_an_old_run(tmp_path: Path) -> None:
    run, cfg = _run(tmp_path, method="mvr", suite="cw10", task="push")
    _old_style(run)
    run.create(cfg, get_task("cw10", "push"))
    meta = json.loads((run.path / "meta.json").read_text())
    assert meta["schema"] == META_SCHEMA and meta["task"]["key"] == "cw10/push" and meta["method"]["name"] == "mvr"

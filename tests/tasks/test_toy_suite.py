"""A suite is one registration (issue 33): the toy suite of `tests/tasks/toy_suite.py` (its own env, config section,
metric, baseline prompt, oracle progress and probe expert) is trained by ``harness run``, probed by ``harness probe``
and reported from a sweep, with no other file knowing it."""

from __future__ import annotations

import csv
import importlib
import json
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

import tasks
from harness.cli import main

PLUGIN = "tests.tasks.toy_suite"
SMALL = ["--set", "env.n_envs=2", "--set", "agent.learning_starts=100", "--set", "agent.net_arch=16,16",
         "--set", "agent.batch_size=16", "--set", "agent.gradient_steps=1", "--set", "agent.buffer_size=2000",
         "--set", "eval.episodes=2", "--set", "eval.every=240", "--set", "log.progress=false",
         "--set", "log.tensorboard=false", "--steps", "240"]

MVR_SMALL = [f"--set=mvr.{k}" for k in ("min_updates=0", "update_every=120", "render_every=1", "segment_length=20",
                                        "segment_stride=20", "min_segments=4", "max_epochs=3", "pairs_per_epoch=64",
                                        "batch_pairs=16", "hidden=16", "embed_dim=8")]


@pytest.fixture
def toy(monkeypatch: pytest.MonkeyPatch) -> Iterator[tasks.Suite]:
    """The toy suite registered here and, through ``MVR_HARNESS_PLUGINS``, in every worker the harness spawns."""
    monkeypatch.setenv(tasks.PLUGINS_ENV, PLUGIN)
    sys.modules.pop(PLUGIN, None)
    module = importlib.import_module(PLUGIN)
    try:
        yield module.SUITE
    finally:
        tasks.unregister_suite("toy")
        sys.modules.pop(PLUGIN, None)


def _eval_rows(run: Path) -> list[dict[str, str]]:
    with (run / "eval.csv").open() as f:
        return list(csv.DictReader(f))


def test_the_registration_brings_every_fact(toy: tasks.Suite) -> None:
    from methods.vlm_rm.method import suite_baseline_prompt
    from runtime.config import all_keys, resolve_config
    from runtime.runs import config_digest

    assert tasks.get_task("toy", "reach").prompt == "a red puck slides onto the green goal"
    assert "toy.push" in {k for k, *_ in all_keys()}
    cfg = resolve_config({"suite": "toy", "task": "reach", "toy.push": "2"})
    assert cfg.suite_config.push == 2.0
    assert tasks.get_task("toy", "reach").configured(cfg.suite_config).env_version == "toy puck v1 push 2"
    assert suite_baseline_prompt("toy") == "a red puck"  # VLM-RM's baseline prompt b
    # the toy's section leaves every existing run id as it was (tests/runtime/test_identity_fields.py's golden)
    assert config_digest(resolve_config({})) == "42742f6d29d7ab6008f79740bee48e606886a48099a390a2278ae8d4bdcb81f0"


def test_an_unknown_plugin_fails_naming_it(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(tasks.PLUGINS_ENV, "no_such_plugin_module")
    with pytest.raises(tasks.PluginError, match="MVR_HARNESS_PLUGINS='no_such_plugin_module': module "
                                                "'no_such_plugin_module' does not import"):
        tasks.load_plugins()


@pytest.mark.slow
def test_harness_run_trains_mvr_on_the_toy_suite(toy: tasks.Suite, tmp_path: Path) -> None:
    rc = main(["run", "--suite", "toy", "--task", "reach", "--method", "mvr", "--backbone", "synthetic",
               "--out", str(tmp_path), "--set", "toy.push=2", *MVR_SMALL, *SMALL])
    assert rc == 0
    run = tmp_path / "toy/reach/mvr/seed0"
    config = json.loads((run / "config.json").read_text())
    assert config["toy"] == {"push": 2.0}
    meta = json.loads((run / "meta.json").read_text())
    assert meta["env_version"] == "toy puck v1 push 2" and meta["task"]["metric"] == "success"
    rows = _eval_rows(run)
    assert int(rows[-1]["step"]) == 240 and 0.0 <= float(rows[-1]["success_rate"]) <= 1.0
    summary = json.loads((run / "summary.json").read_text())
    assert summary["method_diagnostics"]["updates"] >= 1  # MVR filmed toy episodes and fitted its f


@pytest.mark.slow
def test_harness_probe_plays_the_toy_expert(toy: tasks.Suite, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "out"
    assert main(["probe", "--suite", "toy", "--method", "mvr", "--backbone", "synthetic", "--cache",
                 str(tmp_path / "cache"), "--out", str(out), "--workers", "1", *MVR_SMALL]) == 0
    text = capsys.readouterr().out
    assert "toy/reach" in text and "AUROC(success) 1.000" in text, text  # the oracle progress separates success
    sets = (out / "probe_sets.md").read_text()
    assert "expert" in sets and "stopped-0.50" in sets and "noisy-1" in sets


@pytest.mark.slow
def test_a_sweep_of_the_toy_suite_is_reported_by_its_metric(toy: tasks.Suite, tmp_path: Path,
                                                             capsys: pytest.CaptureFixture) -> None:
    runs, report = tmp_path / "runs", tmp_path / "report"
    assert main(["sweep", "--tasks", "toy/reach", "--methods", "task-only", "--seeds", "0,1", "--workers", "2",
                 "--out", str(runs), *SMALL]) == 0  # spawned workers register the suite from MVR_HARNESS_PLUGINS
    assert all(_eval_rows(runs / f"toy/reach/task-only/seed{s}") for s in (0, 1))
    capsys.readouterr()
    assert main(["report", str(runs), "--out", str(report)]) == 0
    text = capsys.readouterr().out
    assert "reach" in text and "success" in text.lower(), text

"""``harness report --wandb``: the report's figures and tables in one offline W&B run; clear errors without --out."""

import json

import pytest

from harness.cli import main
from tests.reports.test_report import make_run
from tests.runtime.test_scalars import _wandb_records


def test_report_logs_its_figures_and_tables_to_an_offline_wandb_run(tmp_path, capsys):
    pytest.importorskip("wandb")
    runs, out = tmp_path / "runs", tmp_path / "out"
    for seed in range(2):
        make_run(runs, "cw10", "window-close", "mvr", seed, [1200.0, 900.0][seed], success=[1, 0][seed])
        make_run(runs, "cw10", "window-close", "task-only", seed, [300.0, 400.0][seed])
    assert main(["report", str(runs), "--out", str(out), "--wandb", "--metric", "return"]) == 0
    err = capsys.readouterr().err
    assert "W&B (offline): " in err
    (file,) = out.glob("wandb/offline-run-*/*.wandb")
    records = _wandb_records(file)
    (run,) = [r.run for r in records if r.WhichOneof("record_type") == "run"]
    config = {u.key: json.loads(u.value_json) for u in run.config.update}
    assert config["metric"] == "return" and config["runs_dir"] == str(runs.resolve())
    assert run.job_type == "report"
    types = {"/".join(i.nested_key[:-1]): json.loads(i.value_json) for r in records
             if r.WhichOneof("record_type") == "history" for i in r.history.item if i.nested_key[-1:] == ["_type"]}
    pngs = {p.stem for p in out.rglob("*.png") if "wandb" not in p.parts}
    csvs = {p.stem for p in out.rglob("*.csv") if "wandb" not in p.parts}
    assert pngs and csvs  # --wandb adds png and csv to the formats
    assert {types[f"figures/{n}"] for n in pngs} == {"image-file"}
    assert {types[f"tables/{n}"] for n in csvs} == {"table-file"} and types["report"] == "html-file"


def test_report_wandb_needs_out(tmp_path, capsys):
    make_run(tmp_path, "cw10", "window-close", "mvr", 0, 100.0)
    assert main(["report", str(tmp_path), "--wandb"]) == 2
    assert "--wandb logs the report's files and needs --out DIR" in capsys.readouterr().err


def test_csv_columns_get_one_type_each():
    from harness.report_wandb import typed_rows

    assert typed_rows([["a", "1", "", "x"], ["b", "2.5", "3"]]) == [["a", 1.0, None, "x"], ["b", 2.5, 3.0, None]]

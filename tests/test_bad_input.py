"""Bad input on the command line: each case is one line on stderr, exit status 2, no traceback, nothing written.

One table (`ROWS`) of (argv, message fragment) rows run through `harness.cli.main`: weights names and paths,
``report`` step and seed flags, ``sweep`` options that contradict each other, unknown backbones, and NaN/inf
config values (which must fail before a run directory exists). Placeholders in argv: ``{tmp}`` (an empty
folder), ``{out}`` (the ``--out`` root, which must stay absent), ``{dir}`` (an empty directory given as a
weights file), ``{full}`` (a directory that holds the expected weight file). The end of the file tests that
a sweep interrupted right after a run completed reports that run complete, not interrupted.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import pytest

from harness.backbones.weights import KNOWN_WEIGHTS
from harness.cli import main
from harness.sweep import Outcome, StateStore, add_sweep_arguments, expand, run_local, spec_from_args
from harness.sweep.backends import settle_interrupted

RUN = ["run", "--task", "hammer", "--steps", "1000", "--out", "{out}"]
"""A ``harness run`` prefix: a short budget, so a row whose bad value were accepted would not train for long."""
SWEEP = ["sweep", "--tasks", "push", "--dry-run", "--out", "{out}"]
VALID_BACKBONES = "valid backbones: viclip-l, viclip-b, clip:ViT-H-14/laion2b_s32b_b79k, s3d-howto100m, synthetic, " \
                  "clip:<model>/<tag>"


def row(argv: list[str], fragment: str, env: dict[str, str] | None = None, **kw):  # noqa: ANN003, ANN201
    return pytest.param(argv, fragment, env or {}, id=" ".join(argv).replace("{out}", "OUT")[:80], **kw)


ROWS = [
    # --- weights: exit 2 (was 1); a directory is named a directory, with the file expected
    row(["weights", "path", "bogus"], "unknown weights 'bogus'; valid weights: viclip-l, viclip-l-hf"),
    row(["weights", "fetch", "bogus"], "fetch bogus failed: unknown weights 'bogus'"),
    row(["weights", "fetch", "clip:ViT-B-32"], "clip backbone names look like clip:<open_clip model>/<pretrained tag>"),
    row(["weights", "path", "viclip-b"], "weights for 'viclip-b' not found. Tried: $MVR_HARNESS_VICLIP_B (not set)"),
    row(["weights", "path", "viclip-b", "--weights", "{tmp}/nope.safetensors"], "(explicit path: no such file)"),
    row(["weights", "path", "viclip-b", "--weights", "{dir}"],
        "(explicit path: is a directory; expected the weight file itself, e.g. model.safetensors)"),
    row(["weights", "path", "viclip-b", "--weights", "{full}"], "/model.safetensors: give that path"),
    row(["weights", "path", "viclip-b"], "(from $MVR_HARNESS_VICLIP_B: is a directory; expected the weight file",
        env={"MVR_HARNESS_VICLIP_B": "{dir}"}),
    row(["weights", "path", "viclip-l"], "(from $MVR_HARNESS_VICLIP_L: is a directory; expected the weight file",
        env={"MVR_HARNESS_VICLIP_L": "{dir}"}),
    # --- report: steps and seed counts in range
    row(["report", "{tmp}", "--at-step", "-1"], "argument --at-step: must be an integer >= 0 (an environment step)"),
    row(["report", "{tmp}", "--at-step", "1.5"], "argument --at-step: must be an integer >= 0"),
    row(["report", "{tmp}", "--at-step", "many"], "argument --at-step: must be an integer >= 0"),
    row(["report", "{tmp}", "--min-seeds", "0"], "argument --min-seeds: must be an integer >= 1 (seeds per cell)"),
    # --- sweep: a --set that contradicts a dedicated flag names both; identity keys have their flags
    row([*SWEEP, "--budget", "paper", "--set", "budget=smoke"], "--set budget=smoke contradicts --budget paper"),
    row([*SWEEP, "--steps", "1000", "--set", "steps=2000"], "--set steps=2000 contradicts --steps 1000"),
    row([*SWEEP, "--agents", "sac", "--set", "agent.name=tqc"], "--set agent.name=tqc contradicts --agents sac"),
    row([*SWEEP, "--agents", "sac,tqc", "--set", "agent.name=sac"],
        "--set agent.name=sac contradicts --agents sac,tqc"),
    row([*SWEEP, "--methods", "vlm-rm", "--backbones", "synthetic", "--set", "vlm.backbone=viclip-b"],
        "--set vlm.backbone=viclip-b contradicts --backbones synthetic"),
    row([*SWEEP, "--set", "out=elsewhere"], "out is part of a run's identity; use --out instead"),
    row([*SWEEP, "--set", "seed=3"], "seed is part of a run's identity; use --seeds instead"),
    # --- sweep: one inspection mode at a time
    row(["sweep", "--status", "--dry-run"], "argument --dry-run: not allowed with argument --status"),
    row(["sweep", "--list-grids", "--dry-run"], "argument --dry-run: not allowed with argument --list-grids"),
    row(["sweep", "--status", "--list-grids"], "argument --list-grids: not allowed with argument --status"),
    # --- sweep: unknown backbones fail whether or not a method of the grid uses one
    row([*SWEEP, "--backbones", "bogus"], f"--backbones: unknown backbone 'bogus'; {VALID_BACKBONES}"),
    row([*SWEEP, "--backbones", "synthetic,bogus", "--methods", "vlm-rm"], "unknown backbone 'bogus'"),
    row([*SWEEP, "--set", "vlm.backbone=bogus"], f"--set vlm.backbone: unknown backbone 'bogus'; {VALID_BACKBONES}"),
    row([*SWEEP, "--backbones", "clip:ViT-B-32"], "clip backbone names look like clip:<open_clip model>/<pretrained"),
    row(["sweep", "--grid", "main", "--backbones", "bogus", "--dry-run", "--out", "{out}"],
        "--backbones: unknown backbone 'bogus'"),
    # --- run: the same contradictions
    row([*RUN, "--set", "steps=2000"], "--set steps=2000 contradicts --steps 1000"),
    row([*RUN, "--budget", "smoke", "--set", "budget=paper"], "--set budget=paper contradicts --budget smoke"),
    # --- NaN/inf config values: refused before the run directory exists
    row([*RUN, "--set", "agent.ent_coef=nan"], "agent.ent_coef must be a positive finite float, got 'nan'"),
    row([*RUN, "--set", "agent.ent_coef=inf"], "agent.ent_coef must be a positive finite float, got 'inf'"),
    row([*RUN, "--set", "agent.tau=inf"], "agent.tau must be a finite number, got inf"),
    row([*RUN, "--set", "agent.gamma=nan"], "agent.gamma must be a finite number, got nan"),
    row([*RUN, "--method", "mvr", "--set", "mvr.weight=nan"], "mvr.weight must be a finite number, got nan"),
    row([*RUN, "--method", "mvr", "--set", "mvr.lr=-inf"], "mvr.lr must be a finite number, got -inf"),
    row([*RUN, "--set", "eval.every=inf"], "eval.every='inf' is not valid; expected an integer"),
    row([*RUN, "--set", "env.n_envs=nan"], "env.n_envs='nan' is not valid; expected an integer"),
    row(["config", "--resolved", "--set", "steps=1e30"], "steps must be at most 1e+12 in magnitude"),
    row([*RUN, "--set", "agent.batch_size=1e15"], "agent.batch_size must be at most 1e+12"),
]


@pytest.fixture
def places(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    """The argv placeholders, and an empty weights cache with no weights env var set."""
    monkeypatch.setenv("MVR_HARNESS_CACHE", str(tmp_path / "cache"))
    for spec in KNOWN_WEIGHTS.values():
        monkeypatch.delenv(spec.env_var, raising=False)
    (tmp_path / "tmp").mkdir()
    (tmp_path / "dir").mkdir()
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "model.safetensors").write_bytes(b"w")
    return {"{tmp}": str(tmp_path / "tmp"), "{out}": str(tmp_path / "out"), "{dir}": str(tmp_path / "dir"),
            "{full}": str(tmp_path / "full")}


def _fill(text: str, places: dict[str, str]) -> str:
    for k, v in places.items():
        text = text.replace(k, v)
    return text


def run_main(capsys: pytest.CaptureFixture[str], argv: list[str]) -> tuple[int, str, str]:
    """``main(argv)``'s exit status (argparse's errors exit through SystemExit), stdout and stderr."""
    try:
        rc = main(argv)
    except SystemExit as exc:
        rc = exc.code if isinstance(exc.code, int) else 1
    out = capsys.readouterr()
    return rc, out.out, out.err


@pytest.mark.parametrize("argv, fragment, env", ROWS)
def test_bad_input_is_one_line_with_exit_2(capsys, monkeypatch, places, argv, fragment, env) -> None:
    for k, v in env.items():
        monkeypatch.setenv(k, _fill(v, places))
    monkeypatch.delenv("MVR_HARNESS_DEBUG", raising=False)
    rc, _, err = run_main(capsys, [_fill(a, places) for a in argv])
    assert rc == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("harness"), err
    assert _fill(fragment, places) in lines[0], err
    out = Path(places["{out}"])
    assert not out.exists() or not any(out.iterdir()), f"{out} was written: {sorted(out.rglob('*'))}"


def test_same_value_twice_is_not_a_contradiction(capsys, places) -> None:
    """A ``--set`` that repeats its flag's value (spelled differently) is accepted."""
    rc, out, err = run_main(capsys, ["sweep", "--tasks", "push", "--steps", "1000", "--set", "steps=1_000",
                                     "--budget", "smoke", "--set", "budget=smoke", "--dry-run",
                                     "--out", places["{out}"]])
    assert rc == 0, err
    assert "1 runs in" in out and " 1008 " in out  # 1000 steps, rounded up to whole vector-env steps


def test_any_clip_name_and_default_are_valid_backbones(capsys, places) -> None:
    for backbones in ("clip:ViT-B-32/laion2b_s34b_b79k", "default", "synthetic,clip"):
        rc, _, err = run_main(capsys, ["sweep", "--tasks", "push", "--backbones", backbones, "--dry-run",
                                       "--out", places["{out}"]])
        assert rc == 0, (backbones, err)


def test_one_inspection_mode_alone_still_works(capsys, places) -> None:
    rc, out, _ = run_main(capsys, ["sweep", "--list-grids"])
    assert rc == 0 and "main" in out
    rc, out, _ = run_main(capsys, ["sweep", "--tasks", "push", "--dry-run", "--out", places["{out}"]])
    assert rc == 0 and "nothing was run" in out


# ------------------------------------------------------------------- a sweep interrupted after a run completed


def _plan(out: Path, *argv: str) -> list:
    p = argparse.ArgumentParser()
    add_sweep_arguments(p)
    return expand(spec_from_args(p.parse_args(["--tasks", "push", "--out", str(out), *argv])))


def _completes_or_hangs(payload: dict) -> None:
    """A worker that records seed 0 complete at once and leaves any other seed running until it is stopped."""
    store = StateStore(payload["state_root"])
    store.update(payload["id"], state="running", pid=os.getpid(), attempt=payload["attempt"])
    if payload["config"]["seed"] == 0:
        store.update(payload["id"], state="complete", steps=1008, final={"success_rate": 1.0}, status="complete",
                     wall_s=0.1)
        return
    time.sleep(120)


def test_interrupt_right_after_a_run_completed_reports_it_complete(tmp_path) -> None:
    """Ctrl-C while a finished worker is not collected yet: that run is complete, the other one interrupted."""
    done, busy = _plan(tmp_path, "--seeds", "0-1")
    store = StateStore.for_out(tmp_path)
    events: list[tuple[str, str]] = []

    def progress(run, state: str, detail: str = "") -> None:  # noqa: ANN001
        events.append((run.cfg.seed, state))
        if state == "running" and run is busy:  # both workers started: Ctrl-C once seed 0 has finished
            deadline = time.time() + 60
            while store.read(done.id).get("state") != "complete":
                assert time.time() < deadline, "the first worker did not record its run"
                time.sleep(0.05)
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_local([done, busy], store, workers=2, progress=progress, target=_completes_or_hangs)
    assert events[2:] == [(0, "complete"), (1, "interrupted")] or events[2:] == [(1, "interrupted"), (0, "complete")]
    assert store.read(done.id)["state"] == "complete"
    assert store.read(busy.id)["state"] == "interrupted"


def test_settle_interrupted_keeps_complete_and_marks_the_rest(tmp_path) -> None:
    (run,) = _plan(tmp_path)
    store = StateStore.for_out(tmp_path)
    seen: list[str] = []
    store.update(run.id, state="complete", attempt=1, steps=1008, final={"success_rate": 0.5}, status="complete")
    outcome = settle_interrupted(run, 1, store, lambda r, s, d="": seen.append(f"{s}: {d}"))
    assert outcome == Outcome("complete", 1, status="complete") and seen == ["complete: steps=1008 success=0.500"]
    store.update(run.id, state="complete", attempt=1)  # an earlier attempt's completion is not this one's
    assert settle_interrupted(run, 2, store, lambda *a: None).state == "interrupted"
    store.update(run.id, state="running", attempt=2)
    assert settle_interrupted(run, 2, store, lambda *a: None).state == "interrupted"
    assert store.read(run.id)["state"] == "interrupted"

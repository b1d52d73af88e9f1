"""``harness show``: a readable summary of one run directory, or a table of all runs under a folder."""

from __future__ import annotations

from pathlib import Path

from core.config import ConfigError
from core.registry import UnknownNameError
from core.run_format import CHECKPOINT_STATE, SUMMARY_NO_OP
from runtime.agents import agent_kind
from runtime.config import from_dict
from runtime.runs import RunDir, RunDirError, column_name, latest_checkpoint, lock_holder, read_json


def _status(run: RunDir) -> tuple[str, int, int]:
    cfg = read_json(run.config_path)
    total = int(cfg.get("steps") or 0)
    if run.is_complete():
        return "complete", int(read_json(run.summary_path).get("steps", total)), total
    ckpt = latest_checkpoint(run)
    done = int(read_json(ckpt / CHECKPOINT_STATE)["step"]) if ckpt else 0
    if holder := lock_holder(run.path):
        return f"training now ({holder})", done, total
    return ("incomplete (resumable)" if ckpt else "incomplete (no checkpoint yet)"), done, total


def show_one(path: Path) -> str:
    run = RunDir(path)
    cfg = read_json(run.config_path)
    meta = read_json(path / "meta.json") if (path / "meta.json").is_file() else {}
    status, done, total = _status(run)
    agent = f"{cfg['agent']['name']} ({cfg['agent']['backend']})"
    try:
        kind = agent_kind(from_dict(cfg))  # a method variant may train another agent than agent.name (PPO: SB3)
    except (ConfigError, UnknownNameError):
        kind = cfg["agent"]["name"]
    if kind != cfg["agent"]["name"]:
        agent = f"{kind} (sb3)"
    column = column_name(cfg.get("variant"), cfg.get("label"))
    lines = [
        f"run        {path}",
        f"task       {cfg['suite']}/{cfg['task']}",
        f"method     {cfg['method']}{' / ' + column if column else ''}"
        f"{'  backbone ' + cfg['vlm']['backbone'] if cfg.get('vlm', {}).get('backbone') else ''}",
        f"agent      {agent}   seed {cfg['seed']}   budget {cfg['budget']}",
        f"status     {status}",
        f"progress   {done:,} / {total:,} steps ({100.0 * done / max(total, 1):.1f}%)",
    ]
    if meta:
        lines.append(f"env        {meta.get('env_version', '?')}")
        obs = meta.get("observation") or {}
        if obs.get("visual"):
            v = obs["visual"]
            lines.append(f"obs        {obs['width']} wide: state {obs['state_width']} + {v['encoder']} "
                         f"{v['embed_dim']} ({v['view']}, {v['frame'][1]}x{v['frame'][0]}); reward models read the "
                         "state")
        lines.append(f"commit     {meta.get('git_commit') or '?'}{' (dirty)' if meta.get('git_dirty') else ''}")
    rows = run.read_eval()
    if rows:
        last = rows[-1]
        lines.append(
            f"last eval  step {int(last['step']):,}: return {last['return_mean']:.2f} ± {last['return_std']:.2f}, "
            f"success {last['success_rate']:.2f} over {int(last['episodes'])} episodes ({len(rows)} evaluations)"
        )
    else:
        lines.append("last eval  none yet")
    if run.is_complete() and (no_op := read_json(run.summary_path).get(SUMMARY_NO_OP)):
        lines.append(f"no-op      {no_op}")
    recordings = sorted((path / "recordings").glob("*.mcap")) if (path / "recordings").is_dir() else []
    if recordings:
        lines.append(f"recordings {len(recordings)} MCAP files in {path / 'recordings'}")
        lines.extend(f"           {r.name}" for r in recordings[-5:])
    return "\n".join(lines)


def show(path: Path) -> str:
    """One run's details, or one line per run found below ``path``."""
    if not path.exists():
        raise RunDirError(f"{path} does not exist")
    if (path / "config.json").is_file():
        return show_one(path)
    runs = sorted(p.parent for p in path.rglob("config.json"))
    if not runs:
        raise RunDirError(f"no run directories (folders with config.json) under {path}")
    out = []
    for r in runs:
        status, done, total = _status(RunDir(r))
        try:
            rows = RunDir(r).read_eval()
            last = f"success {rows[-1]['success_rate']:.2f} return {rows[-1]['return_mean']:.1f}" if rows else "-"
        except RunDirError:
            last = "eval.csv is damaged"
        if RunDir(r).is_complete() and read_json(RunDir(r).summary_path).get(SUMMARY_NO_OP):
            last += "  (VLM reward never acted: harness show RUN_DIR says why)"
        out.append(f"{str(r.relative_to(path)):<60} {status:<28} {done:>10,}/{total:<10,} {last}")
    return "\n".join(out)

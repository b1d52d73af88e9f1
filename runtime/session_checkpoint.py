"""A run's checkpoint: what `TrainingSession` writes at a rollout boundary and loads back on resume.

One folder (`runtime.runs.CheckpointWriter`, swapped into place complete): the agent (``agent.bin``, no pickle),
the replay buffer, the envs' action replays, the method's state tree, the relay agent, and ``state.json`` with
the loop counters, every RNG and the rows of eval.csv/updates.csv it followed. ``s`` is the session.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from core.run_format import (
    CHECKPOINT_AGENT,
    CHECKPOINT_BUFFER,
    CHECKPOINT_ENVS,
    CHECKPOINT_METHOD,
    CHECKPOINT_RELAY,
)
from core.state_io import load_tree, save_tree
from runtime import agents as agent_lib
from runtime.activity import Activity
from runtime.observations import VisualVecEnv
from runtime.rng_state import global_rng_state, set_global_rng_state
from runtime.runs import CheckpointWriter, RunDirError, config_digest, write_failure

CHECKPOINT_VERSION = 2  # 2: agent loop state in one entry, relay agent in relay.bin


def write_checkpoint(s: Any, step: int) -> None:
    """Write the checkpoint of ``step``; a full disk or a read-only folder is a one-line RunWriteError."""
    writer: CheckpointWriter | None = None
    try:
        writer = CheckpointWriter(s.run, s.log)
        agent_lib.save_agent_state(s.agent, writer.file(CHECKPOINT_AGENT), s.policy_keys)
        if s.cfg.checkpoint.save_buffer and s.buffer is not None:
            np.savez(writer.file(CHECKPOINT_BUFFER), **s.buffer.state_arrays())
        snaps = [e.snapshot() for e in s.vec.envs]
        np.savez(writer.file(CHECKPOINT_ENVS), **{f"actions_{i}": s["actions"] for i, s in enumerate(snaps)})
        save_tree(s.method.state_dict(), writer.file(CHECKPOINT_METHOD))
        relay_state = None
        if s.relay is not None:
            blob, relay_state = s.relay.state()
            writer.file(CHECKPOINT_RELAY).write_bytes(blob)
        state = {
            "version": CHECKPOINT_VERSION,
            "step": step,
            "config_digest": config_digest(s.cfg),
            "agent_loop": agent_lib.loop_state(s.agent),
            "episodes_seen": s.episodes_seen,
            "last_eval_step": s.last_eval_step,
            "wall_s": s.wall_elapsed(),
            "buffer_rng": s.buffer.rng.bit_generator.state if s.buffer is not None else None,
            "global_rng": global_rng_state(),
            "envs": [{"rng": s["rng"], "seed": s["seed"]} for s in snaps],
            "buffer_saved": s.cfg.checkpoint.save_buffer and s.buffer is not None,
            "relay": relay_state,
            "scorer": s.scorer.state_dict() if s.scorer is not None else None,
            "activity": s.activity.state_dict(),
            "scalars": s.scalars.state_dict(),  # the rollout/* windows: a resumed run logs what it would have
            "eval_rows": len(s.run.read_eval()),  # what a resume checks eval.csv and updates.csv against
            "update_rows": len(s.run.read_updates()),
        }
        writer.commit(json.loads(json.dumps(state, default=_json_num)))
    except BaseException as err:
        if writer is not None:
            writer.abort()  # what it wrote, unless complete; the last intact checkpoint was not touched
        if isinstance(err, OSError) and (failure := write_failure(s.run, err, step)) is not None:
            raise failure from None
        raise
    s.last_ckpt_step = step


def restore_checkpoint(s: Any, ckpt: Path, state: dict[str, Any]) -> None:
    """Load a checkpoint written by `write_checkpoint` (verified by `select_checkpoint`) into this fresh session."""
    if state.get("version") != CHECKPOINT_VERSION:
        raise RunDirError(f"checkpoint {ckpt} has version {state.get('version')}, expected {CHECKPOINT_VERSION}; "
                          "it was written by another harness version. Rerun with --force to start over.")
    try:
        load_agent_and_method(s.agent, s.method, ckpt)
        if s.buffer is not None:
            if state["buffer_saved"]:
                with np.load(ckpt / CHECKPOINT_BUFFER) as z:
                    s.buffer.load_state_arrays(dict(z))
            s.buffer.rng.bit_generator.state = state["buffer_rng"]
        with np.load(ckpt / CHECKPOINT_ENVS) as z:
            actions = [z[f"actions_{i}"] for i in range(len(s.vec.envs))]
        if s.relay is not None:
            s.relay.load_state((ckpt / CHECKPOINT_RELAY).read_bytes(), state["relay"], str(ckpt / CHECKPOINT_RELAY))
        if s.scorer is not None and state.get("scorer"):  # a checkpoint may hold no scorer state
            s.scorer.load_state_dict(state["scorer"])
    except agent_lib.UnsafeCheckpointError as err:  # never loaded, and no advice to load it trustingly
        raise RunDirError(f"{err}; it was not loaded. Restore the run directory from a trusted copy, or rerun "
                          "with --force to start the run over.") from None
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as err:
        raise RunDirError(
            f"checkpoint {ckpt} is unreadable or from another config ({type(err).__name__}: {err}). "
            "Rerun with --force to start the run over."
        ) from None
    obs = np.stack([env.restore({"rng": e["rng"], "seed": e["seed"], "actions": a})
                    for env, e, a in zip(s.vec.envs, state["envs"], actions, strict=True)])
    if isinstance(s.env, VisualVecEnv):  # the restored instants' frames, encoded: the observations again
        obs = s.env.observe(obs)
    agent_lib.set_loop_state(s.agent, state["agent_loop"], int(state["step"]), obs)
    set_global_rng_state(state["global_rng"])
    s.policy_keys = agent_lib.policy_key_snapshot(s.agent)
    s.episodes_seen = int(state["episodes_seen"])
    s.activity = Activity.from_state(state.get("activity"))
    if state.get("scalars") is not None:  # (absent from checkpoints written before the interval scalars)
        s.scalars.load_state_dict(state["scalars"])
    s.last_eval_step = int(state["last_eval_step"])
    s.last_ckpt_step = int(state["step"])
    s.started_at_step = int(state["step"])
    s.wall_before = float(state.get("wall_s", 0.0))


def load_agent_and_method(agent: Any, method: Any, ckpt: Path) -> None:
    """The agent's parameters and the method's state from checkpoint folder ``ckpt``: what a resume restores first
    and all a loaded run (`harness.trained`) reads. The caller words the errors (a resume's and a reader's differ)."""
    agent_lib.load_agent_state(agent, ckpt / CHECKPOINT_AGENT)
    method.load_state_dict(load_tree(ckpt / CHECKPOINT_METHOD))


def load_reward(method: Any, path: Path) -> None:
    """Load a saved method state (``harness probe --save-reward``) into a fresh method: the run's ``reward_from``.
    A missing file, one that is not a saved state, or one from another method or config, is a one-line RunDirError
    naming it and the command that writes one."""
    if not path.with_suffix(".json").is_file():  # (a state tree: PATH.json + PATH.npz)
        raise RunDirError(f"reward_from={str(path)!r} does not exist; write one with harness probe --method "
                          f"{method.name} --save-reward DIR (then reward_from=DIR/<suite>/<task>)")
    try:
        method.load_state_dict(load_tree(path))
    except (OSError, KeyError, ValueError, EOFError, RuntimeError, zipfile.BadZipFile) as err:
        raise RunDirError(f"reward_from={str(path)!r} is not a saved {method.name} reward of this config "
                          f"({type(err).__name__}: {str(err).splitlines()[0][:200] if str(err) else ''}); write it "
                          f"again with harness probe --method {method.name} --save-reward DIR and the run's --set "
                          "values") from None


def _json_num(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")

"""Bad input on the command line: each case is one line on stderr, exit status 2, no traceback, nothing written.

One table (`ROWS`) of (argv, message fragment) rows run through `harness.cli.main`: weights names and paths,
``report`` step and seed flags, ``sweep`` options that contradict each other, unknown backbones, and NaN/inf
config values (which must fail before a run directory exists), every config value out of its type, range or
relation, bad config files and grid specs, ``--out`` that cannot hold run directories, CUDA asked for where
there is none. Placeholders in argv: ``{tmp}`` (an empty folder), ``{out}`` (the ``--out`` root, which must
stay absent or empty), ``{dir}`` (an empty directory given as a weights file), ``{full}`` (a directory that
holds the expected weight file), ``{files}`` (the bad files of `FILES`). The end of the file tests that a
sweep interrupted right after a run completed reports that run complete, not interrupted, and that an
unforeseen exception is still one line (exit 1).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import pytest
import torch

from harness.cli import main
from harness.sweep import Outcome, StateStore, add_sweep_arguments, expand, run_local, spec_from_args
from harness.sweep.backends import settle_interrupted
from vlm.backbones.weights import KNOWN_WEIGHTS

RUN = ["run", "--task", "hammer", "--steps", "1000", "--out", "{out}"]
"""A ``harness run`` prefix: a short budget, so a row whose bad value were accepted would not train for long."""
RUN0 = ["run", "--task", "hammer", "--out", "{out}"]
"""A ``harness run`` prefix without a budget, for rows about steps."""
MVR = [*RUN, "--method", "mvr", "--backbone", "synthetic"]


def METHOD(name: str) -> list[str]:  # noqa: N802 (reads like the RUN and MVR prefixes)
    """A ``harness run`` prefix for method ``name`` on the synthetic backbone."""
    return [*RUN, "--method", name, "--backbone", "synthetic"]


SWEEP = ["sweep", "--tasks", "push", "--dry-run", "--out", "{out}"]
VALID_BACKBONES = "valid backbones: viclip-l, viclip-b, clip:ViT-H-14/laion2b_s32b_b79k, s3d-howto100m, synthetic, " \
                  "clip:<model>/<tag>"


NO_CUDA = pytest.mark.skipif(torch.cuda.is_available(), reason="the message of a machine without CUDA")


def row(argv: list[str], fragment: str, env: dict[str, str] | None = None, **kw):  # noqa: ANN003, ANN201
    return pytest.param(argv, fragment, env or {}, id=" ".join(argv).replace("{out}", "OUT")[:150], **kw)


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
    row([*SWEEP, "--gpus-per-run", "0.5"], "--gpus-per-run 0.5: only the ray backend places runs on a cluster or GPUs"),
    row([*SWEEP, "--address", "auto"], "--address auto: only the ray backend places runs on a cluster or GPUs; add "
        "--backend ray"),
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

    # --- steps: positive integers within a sane bound (no run that never ends), by --steps, --set and file
    row([*RUN0, "--set", "steps=1e99"], "steps must be at most 1e+12 in magnitude, got 1e+99"),
    row([*RUN0, "--set", "steps=5e9"], "steps must be at most 1,000,000,000 (100x the largest paper budget)"),
    row([*RUN0, "--steps", "2000000000"], "steps must be at most 1,000,000,000"),
    row([*RUN0, "--set", "steps=inf"], "steps='inf' is not valid; expected an integer"),
    row([*RUN0, "--set", "steps=1.5"], "steps='1.5' is not valid; expected an integer"),
    row([*RUN0, "--steps", "0"], "steps must be a positive number of environment steps, got 0"),
    row([*RUN0, "--set", "steps=-1"], "steps must be a positive number of environment steps, got -1"),
    row([*RUN0, "--budget", "custom"], "budget=custom needs steps (e.g. --steps 100000)"),
    row([*RUN, "--set", "budget=huge"], "budget='huge' is not valid; choose one of: paper, smoke, custom"),
    row(["run", "--steps", "1e99"], "argument --steps: invalid int value: '1e99'"),
    row(["run", "--steps", "many"], "argument --steps: invalid int value: 'many'"),
    # --- seeds: non-negative and within numpy's seed range, the eval env's seed too
    row([*RUN, "--seed", "-1"], "seed must be >= 0, got -1"),
    row([*RUN, "--seed", "5000000000"], "seed must be at most 2,147,483,647 (2**31 - 1), got 5,000,000,000"),
    row(["run", "--seed", "abc"], "argument --seed: invalid int value: 'abc'"),
    row([*RUN, "--set", "eval.seed_offset=-1"], "eval.seed_offset must be >= 0, got -1"),
    row([*RUN, "--set", "eval.seed_offset=3e9"], "eval.seed_offset must be at most 2,147,483,647"),
    # --- agent: types, ranges and relations
    row([*RUN, "--set", "agent.batch_size=inf"], "agent.batch_size='inf' is not valid; expected an integer"),
    row([*RUN, "--set", "agent.batch_size=abc"], "agent.batch_size='abc' is not valid; expected an integer"),
    row([*RUN, "--set", "agent.batch_size=true"], "agent.batch_size='true' is not valid; expected an integer"),
    row([*RUN, "--set", "agent.batch_size=[64]"], "agent.batch_size='[64]' is not valid; expected an integer"),
    row([*RUN, "--set", "agent.batch_size=0"], "agent.batch_size must be a positive integer, got 0"),
    row([*RUN, "--set", "agent.batch_size=2000000"], "agent.batch_size must be at most 1,048,576, got 2,000,000"),
    row([*RUN, "--set", "agent.buffer_size=1"],
        "agent.buffer_size (1) must be >= agent.batch_size (256): a batch is drawn from the buffer"),
    row([*RUN, "--set", "agent.buffer_size=8", "--set", "agent.batch_size=4"],
        "agent.buffer_size (8) must hold at least two steps of every env (2 x env.n_envs = 16)"),
    row([*RUN, "--set", "agent.buffer_size=1e9"], "agent.buffer_size must be at most 100,000,000"),
    row([*RUN, "--set", "agent.learning_rate_end=0.01"],
        "agent.learning_rate_end (0.01) must be <= agent.learning_rate_start (0.0006)"),
    row([*RUN, "--set", "agent.learning_rate_start=0"], "agent.learning_rate_start must be in (0.0, 1.0], got 0.0"),
    row([*RUN, "--set", "agent.learning_rate_end=-0.1"], "agent.learning_rate_end must be in [0.0, 1.0], got -0.1"),
    row([*RUN, "--set", "agent.learning_rate_start=nan"], "agent.learning_rate_start must be a finite number"),
    row([*RUN, "--set", "agent.tau=0"], "agent.tau must be in (0.0, 1.0], got 0.0"),
    row([*RUN, "--set", "agent.gamma=1.5"], "agent.gamma must be in [0.0, 1.0], got 1.5"),
    row([*RUN, "--set", "agent.gamma=[0.9]"], "agent.gamma='[0.9]' is not valid; expected a number"),
    row([*RUN, "--set", "agent.ent_coef=abc"], "agent.ent_coef must be 'auto' or a positive float, got 'abc'"),
    row([*RUN, "--set", "agent.ent_coef=-1"], "agent.ent_coef must be a positive finite float, got '-1'"),
    row([*RUN, "--set", "agent.ent_coef=auto_-1"], "agent.ent_coef must be a positive finite float, got 'auto_-1'"),
    row([*RUN, "--set", "agent.gradient_steps=0"], "agent.gradient_steps must be a positive integer, got 0"),
    row([*RUN, "--set", "agent.gradient_steps=1e9"], "agent.gradient_steps must be at most 10,000"),
    row([*RUN, "--set", "agent.train_every=12"], "agent.train_every (12) must be a multiple of env.n_envs (8)"),
    row([*RUN, "--set", "agent.n_quantiles=0"], "agent.n_quantiles must be a positive integer, got 0"),
    row([*RUN, "--set", "agent.n_quantiles=5000"], "agent.n_quantiles must be at most 1,000"),
    row([*RUN, "--set", "agent.top_quantiles_to_drop_per_net=50"], "must be in [0, agent.n_quantiles=50), got 50"),
    row([*RUN, "--set", "agent.net_arch=0"], "agent.net_arch must be positive layer widths, e.g. 256,256,256"),
    row([*RUN, "--set", "agent.net_arch="], "agent.net_arch must be positive layer widths, e.g. 256,256,256; got ()"),
    row([*RUN, "--set", "agent.net_arch=64.5,64"], "agent.net_arch='64.5,64' is not valid; expected comma-separated"),
    row([*RUN, "--set", "agent.net_arch=1000000000"], "agent.net_arch must be at most 16 layers of at most 16,384"),
    row([*RUN, "--set", "agent.learning_starts=-1"], "agent.learning_starts must be >= 0, got -1"),
    row([*RUN, "--set", "agent.learning_starts=1e10"], "agent.learning_starts must be at most 1,000,000,000"),
    row([*RUN, "--set", "agent.sde_sample_freq=-5"], "agent.sde_sample_freq must be >= 1, or 0 or -1"),
    row([*RUN, "--set", "agent.use_sde=maybe"], "agent.use_sde='maybe' is not valid; expected true or false"),
    row([*RUN, "--set", "agent.name=ppo"], "agent.name='ppo' is not valid; choose one of: tqc, sac"),
    row([*RUN, "--agent", "ppo"], "argument --agent: invalid choice: 'ppo'"),
    row([*RUN, "--backend", "jax"], "argument --backend: invalid choice: 'jax'"),
    # --- env, eval, checkpoint, render, log
    row([*RUN, "--set", "env.n_envs=0"], "env.n_envs must be a positive integer, got 0"),
    row([*RUN, "--set", "env.n_envs=100000"], "env.n_envs must be at most 256, got 100,000"),
    row([*RUN, "--set", "humanoid.h1_model=bogus"],
        "humanoid.h1_model='bogus' is not valid; choose one of: humanoidbench"),
    row([*RUN, "--set", "env.h1_model=bogus"],  # the key before it moved is read as the field
        "humanoid.h1_model='bogus' is not valid; choose one of: humanoidbench"),
    row(["run", "--suite", "humanoid", "--task", "walk", "--steps", "1000", "--out", "{out}",
         "--set", "humanoid.h1_ankle_mesh={tmp}/nope.stl"],
        "explicit path for asset 'humanoidbench/h1_ankle_link.stl' is not a file: {tmp}/nope.stl"),
    row(["run", "--suite", "humanoid", "--task", "walk", "--steps", "1000", "--out", "{out}",
         "--set", "env.h1_ankle_mesh={files}/text.txt"],
        "{files}/text.txt is not asset 'humanoidbench/h1_ankle_link.stl': sha256"),
    row([*RUN, "--set", "eval.every=0"], "eval.every must be a positive integer, got 0"),
    row([*RUN, "--set", "eval.every=1e10"], "eval.every must be at most 1,000,000,000"),
    row([*RUN, "--set", "eval.episodes=0"], "eval.episodes must be a positive integer, got 0"),
    row([*RUN, "--set", "eval.episodes=1e9"], "eval.episodes must be at most 10,000"),
    row([*RUN, "--set", "eval.deterministic=maybe"], "eval.deterministic='maybe' is not valid; expected true or false"),
    row([*RUN, "--set", "checkpoint.every=-1"], "checkpoint.every must be a positive integer, got -1"),
    row([*RUN, "--set", "checkpoint.every=1e10"], "checkpoint.every must be at most 1,000,000,000"),
    row([*RUN, "--set", "checkpoint.save_buffer=2"], "checkpoint.save_buffer='2' is not valid; expected true or false"),
    row([*RUN, "--set", "render.width=0"], "render.width must be a positive integer, got 0"),
    row([*RUN, "--set", "render.height=100000"], "render.height must be at most 4,096, got 100,000"),
    row([*RUN, "--set", "render.visual=bogus"], "render.visual='bogus' is not valid; choose one of: fast, default"),
    row([*RUN, "--set", "log.progress=maybe"], "log.progress='maybe' is not valid; expected true or false"),
    # --- vlm: sizes, the synthetic backbone's options, backbone names, devices (CUDA checked before a run dir)
    row([*RUN, "--set", "vlm.batch_size=0"], "vlm.batch_size must be a positive integer, got 0"),
    row([*RUN, "--set", "vlm.batch_size=100000"], "vlm.batch_size must be at most 4,096"),
    row([*MVR, "--set", "synthetic.bias=garbage"], "synthetic.bias expects view=value pairs with finite "
                                                   "values, e.g. az180=0.3,az000=-0.1; got 'garbage'"),
    row([*MVR, "--set", "vlm.synthetic_bias=az180=high"], "synthetic.bias expects view=value pairs with finite "  # old
                                                          "values, e.g. az180=0.3,az000=-0.1; got 'az180=high'"),
    row([*MVR, "--set", "synthetic.bias=az180=inf"], "got 'az180=inf'"),
    row([*MVR, "--set", "synthetic.bias==0.3"], "got '=0.3'"),
    row([*MVR, "--set", "synthetic.noise=-1"], "synthetic.noise must be >= 0, got -1.0"),
    row([*MVR, "--set", "vlm.synthetic_noise=nan"], "synthetic.noise must be a finite number, got nan"),  # old key
    row([*RUN, "--backbone", "bogus"], f"vlm.backbone: unknown backbone 'bogus'; {VALID_BACKBONES}"),
    row([*RUN, "--method", "mvr", "--backbone", "clip:ViT-B-32"], "clip backbone names look like clip:<open_clip "),
    row([*RUN, "--set", "vlm.device=tpu"], "vlm.device must be auto, cpu, cuda or cuda:N; got 'tpu'"),
    row([*RUN, "--set", "vlm.device=cuda:x"], "vlm.device must be auto, cpu, cuda or cuda:N; got 'cuda:x'"),
    row([*MVR, "--set", "vlm.device=cuda"],
        "vlm.device='cuda': CUDA is not available on this machine; valid devices here: auto, cpu", marks=NO_CUDA),
    row([*MVR, "--set", "vlm.device=cuda:1"], "vlm.device='cuda:1': CUDA is not available on this machine",
        marks=NO_CUDA),
    row([*MVR, "--set", "mvr.device=cuda"], "mvr.device='cuda': CUDA is not available on this machine",
        marks=NO_CUDA),
    # --- mvr: learning rates, weights and sizes in range; counts that D can hold
    row([*MVR, "--set", "mvr.lr=-0.1"], "mvr.lr must be in (0.0, 1.0], got -0.1"),
    row([*MVR, "--set", "mvr.lr=2"], "mvr.lr must be in (0.0, 1.0], got 2.0"),
    row([*MVR, "--set", "mvr.weight=-0.1"], "mvr.weight must be >= 0, got -0.1"),
    row([*MVR, "--set", "mvr.weight=1e300"], "mvr.weight must be at most 1e+12 in magnitude, got 1e+300"),
    row([*MVR, "--set", "mvr.weight_decay=-1"], "mvr.weight_decay must be >= 0, got -1.0"),
    row([*MVR, "--set", "mvr.score_scale=0"], "mvr.score_scale must be > 0, got 0.0"),
    row([*MVR, "--set", "mvr.table_points=1"], "mvr.table_points must be >= 2 (a grid over [-1, 1]), got 1"),
    row([*MVR, "--set", "mvr.reference_k=0"], "mvr.reference_k must be a positive integer, got 0"),
    row([*MVR, "--set", "mvr.reference_k=30000"],
        "mvr.reference_k (30000) must be <= mvr.dataset_size (20000): D never holds more segments"),
    row([*MVR, "--set", "mvr.min_segments=2"], "mvr.min_segments must be >= 4 (pairs and a validation split)"),
    row([*MVR, "--set", "mvr.min_segments=30000"], "mvr.min_segments (30000) must be <= mvr.dataset_size (20000)"),
    row([*MVR, "--set", "mvr.segments_per_batch=1"], "mvr.segments_per_batch must be 0 (independent pairs) or >= 2"),
    row([*MVR, "--set", "mvr.val_fraction=0.9"], "mvr.val_fraction must be in [0.0, 0.5], got 0.9"),
    row([*MVR, "--set", "mvr.hidden=1e6"], "mvr.hidden must be at most 16,384"),
    row([*MVR, "--set", "mvr.states_per_segment=-1"], "mvr.states_per_segment must be >= 0, got -1"),
    row([*MVR, "--set", "mvr.segment_length=0"], "mvr.segment_length must be a positive integer, got 0"),
    row([*MVR, "--set", "mvr.device=gpu"], "mvr.device must be auto, cpu, cuda or cuda:N; got 'gpu'"),
    row([*MVR, "--set", "mvr.views=az045"], "mvr.views: unknown view 'az045' for cw10/hammer; its rig has: "
        "az000, az090, az180, az270"),
    row([*MVR, "--set", "obs.visual=test:az045"], "obs.visual='test:az045': unknown view 'az045' for cw10/hammer"),
    # --- vlm-rm, roboclip, furl: the same kinds in their sections
    row([*METHOD("vlm-rm"), "--set", "vlm_rm.alpha=2"], "vlm_rm.alpha must be in [0.0, 1.0], got 2.0"),
    row([*METHOD("vlm-rm"), "--set", "vlm_rm.weight=-1"], "vlm_rm.weight must be >= 0, got -1.0"),
    row([*METHOD("vlm-rm"), "--set", "vlm_rm.lr=0"], "vlm_rm.lr must be in (0.0, 1.0], got 0.0"),
    row([*METHOD("vlm-rm"), "--set", "vlm_rm.weight_decay=-1"], "vlm_rm.weight_decay must be >= 0, got -1.0"),
    row([*METHOD("vlm-rm"), "--set", "vlm_rm.hidden=0"], "vlm_rm.hidden must be a positive integer, got 0"),
    row([*METHOD("vlm-rm"), "--set", "vlm_rm.dataset_size=1e9"], "vlm_rm.dataset_size must be at most 100,000,000"),
    row([*METHOD("vlm-rm"), "--set", "vlm_rm.view=az045"], "vlm_rm.view: unknown view 'az045' for cw10/hammer; "
        "its rig has: az000"),
    row([*METHOD("roboclip"), "--set", "roboclip.view=top"], "roboclip.view: unknown view 'top' for cw10/"),
    row([*METHOD("furl"), "--set", "furl.view=top"], "furl.view: unknown view 'top' for cw10/"),
    row([*METHOD("roboclip"), "--set", "roboclip.weight=-1"], "roboclip.weight must be >= 0, got -1.0"),
    row([*METHOD("roboclip"), "--set", "roboclip.task_reward_scale=-1"], "roboclip.task_reward_scale must be >= 0"),
    row([*METHOD("roboclip"), "--set", "roboclip.ppo_learning_rate=0"],
        "roboclip.ppo_learning_rate must be in (0.0, 1.0], got 0.0"),
    row([*METHOD("roboclip"), "--set", "roboclip.ppo_ent_coef=-1"], "roboclip.ppo_ent_coef must be >= 0, got -1.0"),
    row([*METHOD("roboclip"), "--set", "roboclip.ppo_batch_size=-1"], "roboclip.ppo_batch_size must be >= 0"),
    row([*METHOD("roboclip"), "--set", "roboclip.ppo_net_arch=0"], "roboclip.ppo_net_arch must be positive layer"),
    row([*METHOD("roboclip"), "--set", "roboclip.min_episodes=0"], "roboclip.min_episodes must be a positive integer"),
    row([*METHOD("furl"), "--set", "furl.rho=-1"], "furl.rho must be >= 0, got -1.0"),
    row([*METHOD("furl"), "--set", "furl.margin=3"], "furl.margin must be in [0.0, 2.0], got 3.0"),
    row([*METHOD("furl"), "--set", "furl.relay_noise=-1"], "furl.relay_noise must be >= 0, got -1.0"),
    row([*METHOD("furl"), "--set", "furl.relay_segments=0"], "furl.relay_segments must be positive step counts"),
    row([*METHOD("furl"), "--set", "furl.proj_lr=0"], "furl.proj_lr must be in (0.0, 1.0], got 0.0"),
    row([*METHOD("furl"), "--set", "furl.proj_steps=-1"], "furl.proj_steps must be >= 0 (0: one per agent gradient"),
    row([*METHOD("furl"), "--set", "furl.task_reward=bogus"], "furl.task_reward='bogus' is not valid; choose one of"),
    row([*METHOD("furl"), "--set", "furl.embed_buffer_size=1e9"], "furl.embed_buffer_size must be at most 100,000,000"),
    # --- names and identity: unknown ones list the valid ones; a --set never contradicts a flag
    row([*RUN, "--method", "bogus"], "method='bogus': unknown method 'bogus'; valid methods: mvr, task-only"),
    row([*RUN, "--suite", "bogus"], "unknown suite 'bogus'; valid suites: humanoid, cw10."),
    row(["run", "--task", "bogus", "--out", "{out}"], "unknown cw10 task 'bogus'; valid cw10 tasks: hammer"),
    row(["run", "--suite", "humanoid", "--task", "hammer", "--out", "{out}"], "unknown humanoid task 'hammer'"),
    row([*RUN, "--variant", "bogus"], "unknown variant of method 'task-only' 'bogus'; valid variants"),
    row([*RUN, "--set", "variant=a/b"], "variant must be a non-empty name without '/', got 'a/b'"),
    row([*RUN, "--set", "label=a/b"], "label must be a non-empty name without '/', got 'a/b'"),
    row([*RUN, "--set", "bogus.key=1"], "unknown config key 'bogus.key'. Run `harness config` to list every key."),
    row([*RUN, "--set", "agent=1"], "unknown config key 'agent'. Did you mean: agent."),
    row([*RUN, "--set", "noequals"], "--set expects key=value (e.g. agent.batch_size=128), got 'noequals'"),
    row([*RUN, "--set", "=5"], "--set expects key=value (e.g. agent.batch_size=128), got '=5'"),
    row([*RUN, "--set", "mvr.weight=0.5"], "It belongs to method 'mvr''s section; this run's method is 'task-only'"),
    row([*RUN, "--set", "task=push"], "--set task=push contradicts --task hammer; give task once"),
    row([*RUN, "--seed", "1", "--set", "seed=2"], "--set seed=2 contradicts --seed 1; give seed once"),
    row([*RUN, "--method", "mvr", "--set", "method=vlm-rm"], "--set method=vlm-rm contradicts --method mvr"),
    row([*RUN, "--suite", "cw10", "--set", "suite=humanoid"], "--set suite=humanoid contradicts --suite cw10"),
    row([*RUN, "--set", "out={tmp}/elsewhere"], "--set out={tmp}/elsewhere contradicts --out {out}; give out once"),
    # --- config files: one line naming the file and what is wrong with it; values of the wrong kind
    row([*RUN, "--config", "{files}/list.json"],
        "config file '{files}/list.json' must hold a table of keys (a JSON object), not an array"),
    row([*RUN, "--config", "{files}/null.json"], "config file '{files}/null.json' must hold a table of keys (a JSON "
                                                 "object), not null"),
    row([*RUN, "--config", "{files}/number.json"], "config file '{files}/number.json' must hold a table of keys (a "
                                                   "JSON object), not a number"),
    row([*RUN, "--config", "{files}/string.json"], "must hold a table of keys (a JSON object), not a string"),
    row([*RUN, "--config", "{files}/binary.toml"],
        "config file '{files}/binary.toml' is not a TOML text file: byte 128 is not UTF-8 text (a binary file?)"),
    row([*RUN, "--config", "{files}/binary.json"], "config file '{files}/binary.json' is not a JSON text file"),
    row([*RUN, "--config", "{files}/bad.json"], "config file '{files}/bad.json' is not valid JSON: Expecting"),
    row([*RUN, "--config", "{files}/bad.toml"], "config file '{files}/bad.toml' is not valid TOML: Invalid value"),
    row([*RUN, "--config", "{files}/folder.toml"], "config file '{files}/folder.toml' is a directory; expected a "
                                                   ".toml or .json file"),
    row([*RUN, "--config", "{tmp}/missing.toml"], "config file '{tmp}/missing.toml' does not exist"),
    row([*RUN, "--config", "{files}/config.yaml"], "config file '{files}/config.yaml' is neither .toml nor .json"),
    row([*RUN, "--config", "{files}/text_for_int.json"], "agent.batch_size='abc' is not valid; expected an integer"),
    row([*RUN, "--config", "{files}/list_for_int.json"], "agent.batch_size=[64, 64] is not valid; expected an integer"),
    row([*RUN, "--config", "{files}/bool_for_int.json"], "agent.batch_size=True is not valid; expected an integer"),
    row([*RUN, "--config", "{files}/null_for_int.json"], "agent.batch_size=None is not valid; expected an integer"),
    row([*RUN, "--config", "{files}/text_for_float.toml"], "agent.gamma='high' is not valid; expected a number"),
    row([*RUN, "--config", "{files}/list_for_text.json"], "synthetic.bias=['az180=1'] is not valid; expected a "
                                                          "string"),
    row([*RUN, "--config", "{files}/int_for_bool.json"], "log.progress=1 is not valid; expected true or false"),
    row([*RUN, "--config", "{files}/float_in_widths.json"], "agent.net_arch=[256.5, 256] is not valid; expected "
                                                            "comma-separated integers"),
    row([*RUN, "--config", "{files}/text_in_views.json"], "mvr.views=[0, 90] is not valid; expected comma-separated "
                                                          "names"),
    row([*RUN, "--config", "{files}/nan.json"], "agent.gamma must be a finite number, got nan"),
    row([*RUN, "--config", "{files}/inf.toml"], "agent.tau must be a finite number, got inf"),
    row([*RUN, "--config", "{files}/scalar_section.json"], "unknown config key 'agent'. Did you mean: agent."),
    row(["config", "--config", "{files}/list.json"], "config file '{files}/list.json' must hold a table of keys"),
    # --- --out: a file, under a file, unwritable, empty; for run, sweep and report
    row(["run", "--task", "hammer", "--steps", "1000", "--out", "{files}/text.txt"],
        "out='{files}/text.txt' is a file, not a directory"),
    row(["run", "--task", "hammer", "--steps", "1000", "--out", "{files}/text.txt/runs"],
        "out='{files}/text.txt/runs' is under a file ('{files}/text.txt'), so no directory can be made there"),
    row(["run", "--task", "hammer", "--steps", "1000", "--out", "/proc/harness-runs"],
        "out='/proc/harness-runs' is not writable: cannot create files in '/proc'"),
    row(["run", "--task", "hammer", "--steps", "1000", "--out", ""], "out must be a directory path, got ''"),
    row(["sweep", "--tasks", "push", "--steps", "1000", "--out", "{files}/text.txt"],
        "out='{files}/text.txt' is a file, not a directory"),
    row(["sweep", "--tasks", "push", "--dry-run", "--out", "{files}/text.txt/runs"], "is under a file"),
    row(["report", "{tmp}", "--out", "{files}/text.txt"], "--out='{files}/text.txt' is a file, not a directory"),
    # --- sweep: execution options, seeds, grids, names, values and spec files
    row([*SWEEP, "--workers", "0"], "--workers must be >= 1, got 0"),
    row([*SWEEP, "--workers", "many"], "argument --workers: invalid int value: 'many'"),
    row([*SWEEP, "--retries", "-1"], "--retries must be >= 0, got -1"),
    row([*SWEEP, "--cpus-per-run", "0"], "--cpus-per-run must be >= 1, got 0"),
    row([*SWEEP, "--gpus-per-run", "-1"], "--gpus-per-run must be a finite number >= 0, got -1.0"),
    row([*SWEEP, "--gpus-per-run", "nan"], "--gpus-per-run must be a finite number >= 0, got nan"),
    row([*SWEEP, "--seeds", "a-b"], "--seeds 'a-b': expected seeds like 0-4 or 0,2,5-6; 'a-b' is not valid"),
    row([*SWEEP, "--seeds", "5-2"], "--seeds '5-2': expected seeds like 0-4 or 0,2,5-6; '5-2' is not valid"),
    row([*SWEEP, "--seeds", "-1"], "--seeds '-1': expected seeds like 0-4"),
    row([*SWEEP, "--seeds", "99999999999"], "seed must be at most 2,147,483,647"),
    row([*SWEEP, "--steps", "-5"], "steps must be a positive number of environment steps, got -5"),
    row([*SWEEP, "--set", "steps=1e99"], "steps must be at most 1e+12 in magnitude, got 1e+99"),
    row([*SWEEP, "--set", "agent.gamma=0.9,nan"], "cw10/push task-only seed 0: agent.gamma must be a finite number"),
    row([*SWEEP, "--set", "agent.learning_rate_end=0.01"], "agent.learning_rate_end (0.01) must be <= "),
    row([*SWEEP, "--set", "agent.buffer_size=1"], "agent.buffer_size (1) must be >= agent.batch_size (256)"),
    row([*SWEEP, "--methods", "mvr", "--set", "mvr.lr=-0.1"], "mvr.lr must be in (0.0, 1.0], got -0.1"),
    row([*SWEEP, "--methods", "mvr", "--set", "vlm.synthetic_bias=garbage"], "synthetic.bias expects view="),
    row([*SWEEP, "--methods", "mvr", "--set", "synthetic.noise=0.1,-1"], "synthetic.noise must be >= 0, got -1.0"),
    row([*SWEEP, "--set", "agent.batch_size="], "agent.batch_size='' is not valid; expected an integer"),
    row([*SWEEP, "--set", "bogus.key=1"], "unknown config key 'bogus.key'"),
    row([*SWEEP, "--grid", "bogus"], "unknown grid 'bogus'; named grids: main, components"),
    row(["sweep", "--tasks", "bogus", "--dry-run", "--out", "{out}"], "unknown task 'bogus'; valid tasks: humanoid/"),
    row([*SWEEP, "--suites", "bogus"], "unknown suite 'bogus'; valid suites: humanoid, cw10."),
    row([*SWEEP, "--methods", "bogus"], "the sweep uses method(s) not registered (yet): bogus"),
    row([*SWEEP, "--methods", "mvr", "--variants", "bogus"], "variant 'bogus' belongs to none of the methods mvr"),
    row([*SWEEP, "--agents", "ppo"], "agent.name='ppo' is not valid; choose one of: tqc, sac"),
    row([*SWEEP, "--config", "{files}/binary.toml"], "config file '{files}/binary.toml' is not a TOML text file"),
    row([*SWEEP, "--config", "{files}/null.json"], "config file '{files}/null.json' must hold a table of keys"),
    row(["sweep", "--spec", "{tmp}/missing.toml", "--dry-run"], "grid spec '{tmp}/missing.toml' does not exist"),
    row(["sweep", "--spec", "{files}/list.json", "--dry-run"],
        "grid spec '{files}/list.json' must hold a table of keys (a JSON object), not an array"),
    row(["sweep", "--spec", "{files}/binary.toml", "--dry-run"], "grid spec '{files}/binary.toml' is not a TOML text"),
    row(["sweep", "--spec", "{files}/bad.toml", "--dry-run"], "grid spec '{files}/bad.toml' is not valid TOML"),
    row(["sweep", "--spec", "{files}/folder.toml", "--dry-run"], "grid spec '{files}/folder.toml' is a directory"),
    row(["sweep", "--spec", "{files}/spec_unknown.toml", "--dry-run"], "unknown key(s) bogus; valid: grid, block"),
    row(["sweep", "--spec", "{files}/spec_block_key.toml", "--dry-run"],
        "block 1: unknown key(s) bogus; valid: suites"),
    row(["sweep", "--spec", "{files}/spec_block_scalar.json", "--dry-run"],
        "block must be a list of tables ([[block]] in TOML), got 5"),
    row(["sweep", "--spec", "{files}/spec_set_scalar.json", "--dry-run"], "set must be a table of config keys, got 5"),
    row(["sweep", "--spec", "{files}/spec_tasks_number.json", "--dry-run"],
        "tasks must be a name or a list of names, got 5"),
    row(["sweep", "--spec", "{files}/spec_seeds_float.json", "--dry-run"],
        "seeds must be seeds like \"0-4\" or a list of integers, got [0.5]"),
    row(["sweep", "--spec", "{files}/spec_empty.toml", "--dry-run"], "defines no runs: give `grid = [...]`"),
    row(["sweep", "--status", "--out", "{tmp}/nothing"], "no sweep state under {tmp}/nothing/.sweep"),
    # --- report, show, assets, list, config: paths and names
    row(["report", "{tmp}/missing"], "runs directory {tmp}/missing does not exist"),
    row(["report", "{files}/text.txt"], "runs directory {files}/text.txt is not a directory"),
    row(["report", "{tmp}"], "no run directories under {tmp}: no config.json found"),
    row(["report", "{files}/garbage_run"], "{files}/garbage_run/config.json: not valid JSON"),
    row(["report", "{tmp}", "--format", "docx"], "unknown report format 'docx'; valid: md, latex, csv, png, pdf"),
    row(["report", "{tmp}", "--with-references", "bogus"], "unknown reference set 'bogus'; valid: all"),
    row(["show", "{tmp}/missing"], "{tmp}/missing does not exist"),
    row(["show", "{tmp}"], "no run directories (folders with config.json) under {tmp}"),
    row(["show", "{files}/garbage_run"], "{files}/garbage_run/config.json is not valid JSON"),
    row(["assets", "path", "bogus"], "unknown asset 'bogus'; known: humanoidbench/h1_ankle_link.stl"),
    row(["assets", "fetch", "bogus"], "unknown asset 'bogus'; known: humanoidbench/h1_ankle_link.stl"),
    row(["assets", "path", "humanoidbench/h1_ankle_link.stl", "--path", "{tmp}/nope.stl"],
        "explicit path for asset 'humanoidbench/h1_ankle_link.stl' is not a file: {tmp}/nope.stl"),
    row(["assets", "path", "humanoidbench/h1_ankle_link.stl", "--path", "{files}/text.txt"],
        "{files}/text.txt is not asset 'humanoidbench/h1_ankle_link.stl': sha256"),
    row(["assets", "fetch", "humanoidbench/h1_ankle_link.stl", "--url", "file://{tmp}/nope.stl"],
        "download of 'humanoidbench/h1_ankle_link.stl' from file://{tmp}/nope.stl failed"),
    row(["assets", "fetch", "humanoidbench/h1_ankle_link.stl", "--url", "file://{files}/text.txt"],
        "from file://{files}/text.txt has sha256"),
    row(["assets", "fetch", "humanoidbench/h1_ankle_link.stl", "--url", "not-a-url"],
        "download of 'humanoidbench/h1_ankle_link.stl' from not-a-url failed: unknown url type"),
    row(["list", "bogus"], "argument kind: invalid choice: 'bogus'"),
    row(["list", "tasks", "--suite", "bogus"], "unknown suite 'bogus'; valid suites: humanoid, cw10."),
    row(["config", "--set", "bogus=1"], "unknown config key 'bogus'. Run `harness config` to list every key."),
    row(["bogus"], "argument COMMAND: invalid choice: 'bogus'"),
]


FILES: dict[str, str | bytes | None] = {
    "text.txt": "not a mesh, not a directory",
    "garbage_run/config.json": "{not json",
    "folder.toml": None,  # a directory
    "list.json": "[1, 2]",
    "null.json": "null",
    "number.json": "5",
    "string.json": '"agent.gamma=0.9"',
    "binary.toml": bytes(range(256)),
    "binary.json": b"\xff\xfe\x00garbage",
    "bad.json": "{bad",
    "bad.toml": "seed = = 1",
    "config.yaml": "agent:\n  batch_size: 64\n",
    "text_for_int.json": '{"agent": {"batch_size": "abc"}}',
    "list_for_int.json": '{"agent": {"batch_size": [64, 64]}}',
    "bool_for_int.json": '{"agent": {"batch_size": true}}',
    "null_for_int.json": '{"agent.batch_size": null}',
    "text_for_float.toml": '[agent]\ngamma = "high"\n',
    "list_for_text.json": '{"vlm": {"synthetic_bias": ["az180=1"]}}',
    "int_for_bool.json": '{"log": {"progress": 1}}',
    "float_in_widths.json": '{"agent": {"net_arch": [256.5, 256]}}',
    "text_in_views.json": '{"method": "mvr", "mvr": {"views": [0, 90]}}',
    "nan.json": '{"agent": {"gamma": NaN}}',
    "inf.toml": "[agent]\ntau = inf\n",
    "scalar_section.json": '{"agent": 5}',
    "spec_unknown.toml": "bogus = 1",
    "spec_block_key.toml": '[[block]]\ntasks = "push"\nbogus = 1\n',
    "spec_block_scalar.json": '{"block": 5}',
    "spec_set_scalar.json": '{"tasks": "push", "set": 5}',
    "spec_tasks_number.json": '{"tasks": 5}',
    "spec_seeds_float.json": '{"tasks": "push", "seeds": [0.5]}',
    "spec_empty.toml": "",
}
"""The files of ``{files}``: bad config files and grid specs (name -> text, bytes, or None for a directory)."""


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
    for name, content in FILES.items():
        path = tmp_path / "files" / name
        if content is None:
            path.mkdir(parents=True)
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
    return {"{tmp}": str(tmp_path / "tmp"), "{out}": str(tmp_path / "out"), "{dir}": str(tmp_path / "dir"),
            "{full}": str(tmp_path / "full"), "{files}": str(tmp_path / "files")}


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


# ------------------------------------------------------------------- the last resort and MVR_HARNESS_DEBUG


def test_an_unforeseen_exception_is_one_line_with_exit_1(capsys, monkeypatch) -> None:
    """A bug (not a user error) still prints one line, naming its type, and exits 1; the traceback on request."""
    import harness.cli as cli

    def boom(args: argparse.Namespace) -> int:
        raise ZeroDivisionError("division by zero\nin a second line")

    monkeypatch.delenv("MVR_HARNESS_DEBUG", raising=False)
    monkeypatch.setitem(cli.COMMANDS, "show", boom)
    rc, _, err = run_main(capsys, ["show", "somewhere"])
    assert rc == 1
    assert err.strip() == ("harness show: error: ZeroDivisionError: division by zero in a second line "
                           "(set MVR_HARNESS_DEBUG=1 for the traceback)")
    monkeypatch.setenv("MVR_HARNESS_DEBUG", "1")
    with pytest.raises(ZeroDivisionError):
        main(["show", "somewhere"])


def test_debug_shows_the_traceback_of_a_user_error(monkeypatch, places) -> None:
    from core.config import ConfigError

    monkeypatch.setenv("MVR_HARNESS_DEBUG", "1")
    with pytest.raises(ConfigError, match="agent.learning_rate_end"):
        main([_fill(a, places) for a in [*RUN, "--set", "agent.learning_rate_end=0.01"]])

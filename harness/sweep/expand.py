"""Expansion: a `SweepSpec` becomes `PlannedRun` s, each a resolved `RunConfig` with a stable id.

Ids
    `run_id` is a short SHA-256 of the canonical JSON of the resolved config without ``out`` and ``log.*``
    (they do not change results): the same run has the same id in every grid, process and machine.

Which runs a block makes
    (method, variant) pairs the method does not have are skipped (variants from the method's registration);
    an axis or a fixed override over a method's own config section (``<section>.*``, from the method
    registry) varies only that method, and axes over ``vlm.*``, ``render.*`` and a backbone's own section
    (``synthetic.*``) do not vary a method that renders nothing (one that keeps `RewardMethod.wants_render`),
    so no run is repeated with an unused value. Each run's config is resolved for its method
    (`runtime.config.resolve_config`, the method's section included).

Run directories of value axes (why runs never collide)
    The run directory is ``<out>/<suite>/<task>/<method>[/<variant>[+<label>]]/seed<k>``: two runs that differ
    only in an axis value (w = 0.01 vs 0.5, TQC vs SAC, ViCLIP-L vs -B) would share it. An axis value that
    differs from the value the method's config has without that axis is therefore named in the run's
    ``label`` (``<key>=<value>`` parts joined by `runtime.runs.LABEL_SEP`), e.g. ``w=0.5``, ``agent=sac``,
    ``backbone=viclip-b``; the directory is `runtime.runs.column_name` of variant and label:
    ``default+w=0.5``, ``views-2+agent=sac``. Aliases: `LABEL_ALIASES`, and ``w`` for the ``weight`` key of
    any method's section; other keys keep their dotted name. The label is descriptive only: the config values
    make the difference, the variant stays the method's own, and reports group each label as its own column.
    The axis value equal to the base (w = 0.1, TQC) keeps the plain directory, so it is the same run, with the
    same id, as the main grid's. An axis flag with one value (``--backbones synthetic``, ``--set
    agent.gamma=0.98``) is a plain override, exactly like ``harness run --backbone synthetic``: same config,
    same id, same directory (with a named grid that sweeps that key it filters the axis instead, and the labels
    stay). A sweep whose expansion still maps two ids to one directory fails before running anything.
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from core.config import ConfigError, flatten, to_dict
from experiments import GRIDS, Block
from harness.sweep.spec import SweepSpec, canonical_block, for_method, merged_overrides
from harness.sweep.values import SweepError, current_key, current_keys, former_key
from runtime.config import RunConfig, resolve_config, section_owner
from runtime.runs import LABEL_SEP, config_digest, run_dir

LABEL_ALIASES = {"agent.name": "agent", "vlm.backbone": "backbone", "synthetic.progress": "vlm",
                 "obs.visual": "visual"}
"""Short names of the most swept keys in run labels (and ``w`` for any method section's ``weight``); a moved
field's other keys are labelled with its old key (``vlm.synthetic_bias``), so run directories hold."""
WEIGHT_ALIAS = "w"
"""The label name of a method section's ``weight`` key (w in r = r_task + w * r_VLM)."""
SHARED_VLM_SECTIONS = ("vlm", "render")
"""Config sections every VLM method reads and a method that renders nothing never does (nor the registered
backbones' option sections, `vlm.backbones.backbone_sections`)."""


def label_key(key: str) -> str:
    """The name of ``key`` in a run label: its alias, ``w`` for ``<method section>.weight``, else the key (a moved
    field's old key)."""
    key = current_key(key)
    if key in LABEL_ALIASES:
        return LABEL_ALIASES[key]
    if key.split(".", 1)[-1] == "weight" and section_owner(key) is not None:
        return WEIGHT_ALIAS
    return former_key(key)


def _label(key: str, value: Any) -> str:
    if value is None:
        text = "none"
    elif isinstance(value, bool):
        text = str(value).lower()
    elif isinstance(value, float):
        text = f"{value:g}"
    elif isinstance(value, tuple):
        text = "-".join(map(str, value))
    else:
        text = str(value)
    return re.sub(r"[^A-Za-z0-9._=,@-]+", "-", f"{label_key(key)}={text}")


def _get(cfg: Any, key: str) -> Any:
    for part in key.split("."):
        cfg = getattr(cfg, part)
    return cfg


def run_id(cfg: RunConfig) -> str:
    """Stable id of a run: 10 hex digits of SHA-256 over the canonical JSON of the config minus out and log.*."""
    return config_digest(cfg)[:10]  # the digest checkpoints carry: one definition of a run's identity


@dataclass(frozen=True)
class PlannedRun:
    """One run of a sweep: its id, its resolved config and the task's headline metric."""

    id: str
    cfg: RunConfig
    metric: str = "success"

    @property
    def path(self) -> Path:
        return run_dir(self.cfg)

    @property
    def name(self) -> str:
        """``suite/task/method[/variant[+label]]/seed<k>``: the run directory below ``out``."""
        return str(self.path.relative_to(self.cfg.out))


def _round_steps(cfg: RunConfig) -> RunConfig:
    """Round ``steps`` up to whole agent rollouts as `runtime.training.train` does, so the id and the stored
    ``config.json`` describe the same run."""
    try:
        from runtime.agents import rollout_transitions

        unit = rollout_transitions(cfg)
    except ImportError:
        unit = cfg.agent.train_every
    if cfg.steps is not None and cfg.steps % unit:
        cfg = replace(cfg, steps=-(-cfg.steps // unit) * unit)
    return cfg


def _missing_methods(blocks: Iterable[Block]) -> list[str]:
    from methods import METHODS

    return list(dict.fromkeys(m for b in blocks for m in b.methods if m not in METHODS))


def _block_tasks(block: Block) -> list[tuple[str, str]]:
    import tasks as task_registry
    from core.registry import UnknownNameError

    out: list[tuple[str, str]] = []
    for suite in block.suites:
        try:
            names = [t.name for t in task_registry.suite_tasks(suite)]
        except UnknownNameError as err:
            raise SweepError(str(err)) from None
        if not block.tasks:
            out += [(suite, t) for t in names]
            continue
        for entry in block.tasks:
            s, _, t = entry.rpartition("/")
            if (not s or s == suite) and t in names:
                out.append((suite, t))
    if block.tasks:
        found = {t for _, t in out} | {f"{s}/{t}" for s, t in out}
        bad = [t for t in block.tasks if t not in found]
        if bad:
            valid = [f"{s}/{t.name}" for s in block.suites for t in task_registry.suite_tasks(s)]
            raise SweepError(f"task(s) {', '.join(bad)} not in suite(s) {', '.join(block.suites)}; "
                             f"valid tasks: {', '.join(valid)}")
    return list(dict.fromkeys(out))


def _renders(method: str) -> bool:
    """Whether ``method`` ever renders an episode (so reads ``vlm.*`` and ``render.*``): its class overrides
    `RewardMethod.wants_render`, which renders nothing."""
    from methods import METHODS, RewardMethod

    return METHODS.info(method).cls.wants_render is not RewardMethod.wants_render


def _axis_applies(method: str, key: str) -> bool:
    """Whether an axis over ``key`` can change ``method``'s runs (else the method keeps the base value)."""
    owner = section_owner(key)
    if owner is not None:
        return owner == method
    from vlm.backbones import backbone_sections

    section = key.split(".", 1)[0] if "." in key else ""
    return not (section in (*SHARED_VLM_SECTIONS, *backbone_sections()) and not _renders(method))


def _variants(method: str) -> tuple[str, ...]:
    from methods import METHODS

    return METHODS.info(method).variants if method in METHODS else ()


def _variant_applies(method: str, variant: str | None) -> bool:
    return variant is None or variant in _variants(method)


def expand(spec: SweepSpec, check_methods: bool = True) -> list[PlannedRun]:
    """Every run of the sweep, resolved and validated, in grid order, each id once.

    Fails (SweepError) on unknown names, variants no method of a block has, methods not registered (when
    ``check_methods``; counting grids passes False and leaves the runs of unregistered methods out: their
    configs cannot be resolved) and two ids that would share a run directory.
    """
    import tasks as task_registry
    from methods import METHODS

    if check_methods:
        missing = _missing_methods(spec.blocks)
        if missing:
            where = f"grid {', '.join(spec.names)} uses" if spec.names else "the sweep uses"
            have = [m for m in METHODS.names()]
            raise SweepError(f"{where} method(s) not registered (yet): {', '.join(missing)}; registered methods: "
                             f"{', '.join(have)}. Restrict it with --methods {','.join(have)} or add those methods.")
    runs: dict[str, PlannedRun] = {}
    sets = spec.block_sets or tuple({} for _ in spec.blocks)
    for raw_block, block_set in zip(spec.blocks, sets, strict=True):
        block = canonical_block(raw_block)
        base_over = merged_overrides({**current_keys(spec.overrides), **current_keys(block_set)}, spec.config_file)
        methods = [m for m in block.methods if m in METHODS]
        method_over = {m: for_method(base_over, m) for m in methods}
        base_values: dict[str, dict[str, Any]] = {}  # per method: each applying axis key's value without the axis
        for m in methods:
            try:
                base = resolve_config({**method_over[m], "method": m})
            except ConfigError as err:
                raise SweepError(str(err)) from None
            base_values[m] = {k: _get(base, k) for k, _ in block.axes if _axis_applies(m, k)}
        for v in block.variants:
            if v is not None and not any(_variant_applies(m, v) for m in block.methods):
                valid = "; ".join(f"{m}: {', '.join(_variants(m)) or '(none)'}" for m in block.methods)
                raise SweepError(f"variant {v!r} belongs to none of the methods {', '.join(block.methods)}; "
                                 f"their variants are {valid} (default: the method itself)")
        for suite, task in _block_tasks(block):
            task_spec = task_registry.get_task(suite, task)
            for method in methods:
                base_of = base_values[method]
                for variant in block.variants:
                    if not _variant_applies(method, variant):
                        continue
                    axes = [[(k, v) for v in vals] for k, vals in block.axes if k in base_of]
                    for combo in itertools.product(*axes):
                        labels = [_label(k, v) for k, v in combo if v != base_of[k]]
                        for seed in block.seeds:
                            over = {**method_over[method], **dict(combo), "suite": suite, "task": task,
                                    "method": method, "variant": variant, "label": LABEL_SEP.join(labels) or None,
                                    "seed": seed}
                            try:
                                cfg = resolve_config(over, paper_budget=task_spec.paper_budget)
                            except ConfigError as err:
                                raise SweepError(f"{suite}/{task} {method} seed {seed}: {err}") from None
                            cfg = _round_steps(cfg)
                            rid = run_id(cfg)
                            runs.setdefault(rid, PlannedRun(rid, cfg, task_spec.metric))
    _check_collisions(list(runs.values()))
    return list(runs.values())


def _check_collisions(runs: Sequence[PlannedRun]) -> None:
    seen: dict[Path, PlannedRun] = {}
    for r in runs:
        other = seen.setdefault(r.path, r)
        if other is not r:
            a, b = flatten(to_dict(other.cfg)), flatten(to_dict(r.cfg))
            diff = [f"{k}: {a.get(k)!r} vs {b.get(k)!r}" for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
            raise SweepError(f"runs {other.id} and {r.id} would share the run directory {r.path} (they differ in "
                             f"{'; '.join(diff[:5])}). Make the differing key a grid axis (--set KEY=V1,V2) so it is "
                             "labelled in the run directory, or sweep into another --out.")


def count_grid(name: str) -> int:
    """Runs of a named grid with the paper's budget (methods need not be registered)."""
    grid = GRIDS[name]
    return len(expand(SweepSpec(blocks=grid.blocks, names=(name,)), check_methods=False))


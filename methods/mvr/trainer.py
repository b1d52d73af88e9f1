"""Fitting the relevance model on D: pairs of segments (any views), L_rel = L_matching + L_reg, early stopping.

A gradient step draws ``segments_per_batch`` segments and uses all their pairs, so each segment's 64 states
pass through the MLP once per step rather than once per pair it is in (about 20x fewer state evaluations
than 256 independent pairs once D is large); ``segments_per_batch=0`` samples independent pairs instead.
CPU fits run torch on one thread (ops this small lose more to thread synchronisation than they gain).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from core.devices import select_device
from methods.common import one_torch_thread, settings_from
from methods.mvr.data import SegmentDataset
from methods.mvr.relevance import RelevanceModel, direct_loss, matching_loss, regularisation_loss


@dataclass(frozen=True)
class FitSettings:
    """What one fit does (filled from the mvr config section and the variant)."""

    lr: float = 5e-4
    weight_decay: float = 1e-3
    batch_pairs: int = 256
    segments_per_batch: int = 24
    pairs_per_epoch: int = 12_800
    max_epochs: int = 10_000
    patience: int = 5
    val_fraction: float = 0.05
    score_scale: float = 100.0
    temperature: float = 0.1
    min_updates: int = 10_000  # gradient steps over all fits before early stopping may end one (the code's)
    use_reg: bool = True
    objective: str = "matching"  # or "direct"
    states_per_segment: int = 0  # 0: all T states of a segment enter its mean (the paper); else a random subset
    device: str = "cpu"

    @classmethod
    def from_config(cls, section: Any, **overrides: Any) -> FitSettings:
        """The fields of an mvr config section that share a name with a setting, then ``overrides``."""
        return settings_from(cls, section, **overrides)


def sample_pairs(n: int, count: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``count`` ordered pairs (i, j), i != j, uniform over 0..n-1."""
    i = rng.integers(0, n, size=count)
    j = (i + rng.integers(1, n, size=count)) % n
    return i, j


def segment_batch_pairs(n: int, size: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """All unordered pairs (i < j) of ``min(size, n)`` distinct segments drawn from 0..n-1.

    Both losses are symmetric in (i, j), so unordered pairs cover every comparison once.
    """
    chosen = rng.choice(n, size=min(size, n), replace=False)
    a, b = np.triu_indices(len(chosen), k=1)
    return chosen[a], chosen[b]


def steps_per_epoch(n_train: int, s: FitSettings) -> int:
    """Gradient steps in an epoch: pairs_per_epoch / batch_pairs, but no more than one pass over the distinct pairs.

    Without the cap a small D (the first updates of a run, humanoid episodes that fall before 64 steps) would
    repeat each of its few pairs dozens of times per epoch: 50 epochs x 50 steps on 8 segments.
    """
    distinct = n_train * (n_train - 1) // 2
    b = min(s.segments_per_batch, n_train)
    per_step = b * (b - 1) // 2 if s.segments_per_batch else s.batch_pairs
    return max(1, min(s.pairs_per_epoch // s.batch_pairs, -(-distinct // max(per_step, 1))))


def relevance_loss(model: RelevanceModel, seg: torch.Tensor, emb: torch.Tensor, psi: torch.Tensor,
                   i: np.ndarray, j: np.ndarray, s: FitSettings) -> tuple[torch.Tensor, dict[str, float]]:
    """Eq. (5) (``eq:total``): L_rel = L_matching + L_reg over the pairs (i[k], j[k]) of a batch of segments.

    ``seg`` [N, T, S] states, ``emb`` [N, D] video embeddings, ``psi`` [N] scores; returns the loss and its
    terms. ``s.use_reg = False`` drops L_reg (no-reg); ``s.objective = "direct"`` regresses f on psi instead.
    """
    uniq, inv = np.unique(np.concatenate([i, j]), return_inverse=True)
    f, gbar = model.segment_summary(seg[uniq])
    fi, fj = f[inv[: len(i)]], f[inv[len(i):]]
    if s.objective == "direct":
        loss = direct_loss(f, psi[uniq])
        return loss, {"direct": float(loss.detach())}
    lm = matching_loss(fi, fj, psi[i], psi[j], s.score_scale, s.temperature)
    terms = {"matching": float(lm.detach())}
    loss = lm
    if s.use_reg:
        gi, gj = gbar[inv[: len(i)]], gbar[inv[len(i):]]
        lr = regularisation_loss(emb[i], emb[j], gi, gj)
        loss = loss + lr
        terms["reg"] = float(lr.detach())
    return loss, terms


def pair_accuracy(f: np.ndarray, psi: np.ndarray, i: np.ndarray, j: np.ndarray) -> float:
    """Fraction of pairs whose order by f agrees with their order by psi (ties in psi skipped)."""
    keep = psi[i] != psi[j]
    if not keep.any():
        return float("nan")
    return float(np.mean(np.sign(f[i] - f[j])[keep] == np.sign(psi[i] - psi[j])[keep]))


def fit(model: RelevanceModel, optimizer: torch.optim.Optimizer, data: SegmentDataset, s: FitSettings,
        rng: np.random.Generator, updates_done: int = 0) -> dict[str, Any]:
    """Train on D's training split with early stopping on the validation loss; keep the best weights.

    Early stopping (and the choice of the best weights) starts once ``updates_done`` (the gradient steps of
    earlier fits) plus this fit's reach ``s.min_updates``; before that every epoch trains (MVR's code: its
    first fit runs at least 10,000 updates). ``model`` (and so the optimiser's state) must already be on
    ``s.device``. The result's ``gradient_steps`` counts this fit's steps.
    """
    device = select_device(s.device)
    if device.type != "cpu":
        return _fit(model, optimizer, data, s, rng, device, updates_done)
    with one_torch_thread():
        return _fit(model, optimizer, data, s, rng, device, updates_done)


def _fit(model: RelevanceModel, optimizer: torch.optim.Optimizer, data: SegmentDataset, s: FitSettings,
         rng: np.random.Generator, device: torch.device, updates_done: int) -> dict[str, Any]:
    assert data.states is not None and data.embeddings is not None
    train_idx, val_idx = data.split(s.val_fraction, rng)

    def subset(idx: np.ndarray) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        assert data.states is not None and data.embeddings is not None
        seg = data.states[idx]
        if s.states_per_segment and s.states_per_segment < seg.shape[1]:
            seg = seg[:, np.sort(rng.choice(seg.shape[1], s.states_per_segment, replace=False))]
        return tuple(torch.from_numpy(np.ascontiguousarray(x)).to(device)  # type: ignore[return-value]
                     for x in (seg, data.embeddings[idx], data.scores[idx]))

    seg_tr, emb_tr, psi_tr = subset(train_idx)
    val = subset(val_idx) if len(val_idx) >= 2 else None
    val_pairs = sample_pairs(len(val_idx), min(4096, len(val_idx) * (len(val_idx) - 1)), rng) if val else None
    best: tuple[float, dict[str, Any] | None, int] = (float("inf"), None, 0)
    bad = 0
    epoch = 0
    updates = 0
    last_terms: dict[str, float] = {}

    def val_loss() -> float:
        assert val is not None and val_pairs is not None
        model.train(False)
        with torch.no_grad():
            return float(relevance_loss(model, *val, *val_pairs, s)[0])

    for epoch in range(1, s.max_epochs + 1):
        model.train()
        n_batches = steps_per_epoch(len(train_idx), s)
        for _ in range(n_batches):
            if s.segments_per_batch:
                i, j = segment_batch_pairs(len(train_idx), s.segments_per_batch, rng)
            else:
                i, j = sample_pairs(len(train_idx), s.batch_pairs, rng)
            loss, last_terms = relevance_loss(model, seg_tr, emb_tr, psi_tr, i, j, s)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        updates += n_batches
        ready = updates_done + updates >= s.min_updates  # early stopping may act from here on
        if val is None:  # nothing to stop on: the minimum (if any) is the fit
            if s.min_updates and ready:
                break
            continue
        if not ready:  # no validation before early stopping may act: nothing would read it
            continue
        vloss = val_loss()
        if vloss < best[0] - 1e-6:
            best, bad = (vloss, copy.deepcopy(model.state_dict()), epoch), 0
        else:
            bad += 1
            if bad >= s.patience:
                break
    if best[1] is not None:
        model.load_state_dict(best[1])
    elif val is not None:  # the minimum was not reached within max_epochs: the last weights are the fit
        best = (val_loss(), None, epoch)
    model.train(False)
    out: dict[str, Any] = {"epochs": epoch, "gradient_steps": updates, "train_segments": len(train_idx),
                           "val_segments": len(val_idx), **{f"train_{k}": v for k, v in last_terms.items()}}
    if val is not None:
        assert val_pairs is not None
        with torch.no_grad():
            f_val, _ = model.segment_summary(val[0])
        out["val_loss"] = best[0]
        out["best_epoch"] = best[2]
        out["val_pair_accuracy"] = pair_accuracy(f_val.cpu().numpy(), val[2].cpu().numpy(), *val_pairs)
    return out

"""Pieces the comparison methods share: the single filmed view, a state model fitted by regression and its numpy copy.

VLM-RM, RoboCLIP (when it films only some episodes) and FuRL run on MVR's rendering budget, so their VLM
signal exists only for filmed states; as the MVR paper did for VLM-RM, a state model is fitted to it
(MSE, early stopping on held-out episodes) and evaluated per step with a numpy copy of its weights.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812
from torch import nn

from methods.state_fit import StateModelFit


@contextmanager
def one_torch_thread() -> Iterator[None]:
    """Run small-MLP torch work on one thread, restoring the setting after.

    Thread synchronisation dominates ops this small: a FuRL head step took 0.4 s with 2 threads and 9 ms
    with 1 on a loaded 2-core machine.
    """
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def settings_from(cls: Any, section: Any, **overrides: Any) -> Any:
    """A settings dataclass filled from the config section's same-named fields, then ``overrides``."""
    names = {f.name for f in dataclasses.fields(cls)}
    return cls(**{n: getattr(section, n) for n in names if hasattr(section, n)} | overrides)


def single_view(task: Any, configured: str) -> str:
    """The one camera a single-view baseline films: ``configured``, else the task's video view.

    Defaults: the rig's ``extra["video"]`` (humanoid: HumanoidBench's cam_default), else MetaWorld's
    ``corner2`` (FuRL's camera_id 2), else the first MVR view.
    """
    rig = task.camera_rig
    if configured:
        rig.get(configured)  # fails naming the rig's views
        return configured
    if "video" in rig.extra:
        return str(rig.extra["video"])
    if "corner2" in rig.names():
        return "corner2"
    return rig.mvr_views()[0]


def split_prompts(text: str) -> list[str]:
    """``"a|b"`` -> ``["a", "b"]`` (empty items dropped)."""
    return [p.strip() for p in text.split("|") if p.strip()]


class StateModel(nn.Module):
    """obs -> Linear(hidden) -> ReLU -> Linear(hidden) -> ReLU -> Linear(out); rows L2-normalised if ``normalize``."""

    def __init__(self, obs_dim: int, hidden: int, out_dim: int, normalize: bool = False) -> None:
        super().__init__()
        self.net = nn.Sequential(nn.Linear(obs_dim, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(),
                                 nn.Linear(hidden, out_dim))
        self.normalize = normalize

    def forward(self, states: torch.Tensor) -> torch.Tensor:
        out = self.net(states)
        return F.normalize(out, dim=-1) if self.normalize else out


class NumpyMLP:
    """A frozen numpy copy of a `StateModel` (or any Linear/ReLU Sequential), for per-step and batch rewards."""

    def __init__(self, net: nn.Sequential, normalize: bool = False) -> None:
        self.layers = [(m.weight.detach().cpu().numpy().T.astype(np.float32).copy(),
                        m.bias.detach().cpu().numpy().astype(np.float32).copy())
                       for m in net if isinstance(m, nn.Linear)]
        self.normalize = normalize

    def __call__(self, x: np.ndarray) -> np.ndarray:
        h = np.asarray(x, dtype=np.float32)
        for k, (w, b) in enumerate(self.layers):
            h = h @ w
            h += b
            if k + 1 < len(self.layers):
                np.maximum(h, 0.0, out=h)
        if self.normalize:
            h = h / np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-12)
        return h.astype(np.float32)


class RegressionData:
    """Ring buffer of (state, target vector, group) rows; a group (an episode) stays on one side of a split."""

    def __init__(self, capacity: int) -> None:
        if capacity <= 0:
            raise ValueError(f"dataset capacity must be positive, got {capacity}")
        self.capacity, self.size, self.pos = capacity, 0, 0
        self.states: np.ndarray | None = None
        self.targets: np.ndarray | None = None
        self.groups = np.zeros(capacity, np.int64)

    def __len__(self) -> int:
        return self.size

    def add(self, states: np.ndarray, targets: np.ndarray, groups: np.ndarray) -> None:
        """Append rows (oldest out first once full); ``targets`` [N] or [N, K]."""
        states = np.asarray(states, np.float32)
        targets = np.asarray(targets, np.float32).reshape(len(states), -1)
        if self.states is None:
            self.states = np.zeros((self.capacity, states.shape[1]), np.float32)
            self.targets = np.zeros((self.capacity, targets.shape[1]), np.float32)
        assert self.targets is not None
        idx = (self.pos + np.arange(len(states))) % self.capacity
        keep = slice(max(0, len(states) - self.capacity), None)  # more rows than capacity: the newest win
        self.states[idx[keep]], self.targets[idx[keep]] = states[keep], targets[keep]
        self.groups[idx[keep]] = np.asarray(groups, np.int64)[keep]
        self.pos = int((self.pos + len(states)) % self.capacity)
        self.size = min(self.size + len(states), self.capacity)

    def indices(self) -> np.ndarray:
        """Valid slots, oldest first."""
        if self.size < self.capacity:
            return np.arange(self.size)
        return (np.arange(self.capacity) + self.pos) % self.capacity

    def split(self, val_fraction: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """(train, validation) slots; whole groups go to one side; no validation with fewer than 4 groups."""
        idx = self.indices()
        groups = np.unique(self.groups[idx])
        n_val = max(1, int(round(val_fraction * len(groups)))) if len(groups) >= 4 else 0
        val_groups = rng.choice(groups, size=n_val, replace=False) if n_val else np.array([], np.int64)
        is_val = np.isin(self.groups[idx], val_groups)
        return idx[~is_val], idx[is_val]

    def state_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"capacity": self.capacity, "size": self.size}
        if self.states is not None and self.targets is not None:
            idx = self.indices()
            out.update(states=self.states[idx], targets=self.targets[idx], groups=self.groups[idx])
        return out

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.__init__(int(state["capacity"]))  # type: ignore[misc]
        if int(state["size"]):
            self.add(state["states"], state["targets"], state["groups"])


def _loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    return F.mse_loss(pred, target)


def fit_regression(model: StateModel, optimizer: torch.optim.Optimizer, data: RegressionData, s: StateModelFit,
                   rng: np.random.Generator, standardize: bool = False, fresh: bool = True) -> dict[str, float]:
    """MSE fit of ``model`` to the data's targets, early-stopped on held-out groups; keeps the best weights.

    ``standardize``: fit the targets' z-scores (training split's mean and sd per output) and fold the affine map
    back into the last layer, so the model still predicts in the targets' units. A real VLM's scores differ by a
    few hundredths: fitted raw, early stopping ends the fit once the mean is learnt, before the differences are
    (VLM-RM's state model at a real CLIP's range; `benchmarks/probe_amplitude.py`). Not for normalised outputs.
    ``fresh``: the model was never fitted, so its initial weights are used as z-space weights (a fitted model is
    first mapped into the new z-space, the same function, so a refit continues from it)."""
    with one_torch_thread():
        return _fit_regression(model, optimizer, data, s, rng, standardize and not model.normalize, fresh)


def _last_linear(model: StateModel) -> nn.Linear:
    return next(m for m in reversed(model.net) if isinstance(m, nn.Linear))


@torch.no_grad()
def _affine_output(model: StateModel, scale: torch.Tensor, shift: torch.Tensor) -> None:
    """Replace the model's output y by scale * y + shift (per output), in its last layer's weights."""
    last = _last_linear(model)
    last.weight.mul_(scale[:, None])
    last.bias.mul_(scale).add_(shift)


def _fit_regression(model: StateModel, optimizer: torch.optim.Optimizer, data: RegressionData, s: StateModelFit,
                    rng: np.random.Generator, standardize: bool = False, fresh: bool = True) -> dict[str, float]:
    assert data.states is not None and data.targets is not None
    train_idx, val_idx = data.split(s.val_fraction, rng)
    x_all, y_all = torch.from_numpy(data.states), torch.from_numpy(data.targets)
    mu = torch.zeros(y_all.shape[1:] or (1,))
    sd = torch.ones_like(mu)
    if standardize and len(train_idx):
        y_train = y_all[torch.from_numpy(train_idx)].double()
        mu = y_train.mean(0).float()
        sd = y_train.std(0, unbiased=False).clamp_min(1e-8).float()
        y_all = (y_all - mu) / sd
        if not fresh:
            _affine_output(model, 1.0 / sd, -mu / sd)  # the same function, now predicting z-scores
    x_val, y_val = x_all[torch.from_numpy(val_idx)], y_all[torch.from_numpy(val_idx)]
    best = (float("inf"), copy.deepcopy(model.state_dict()), 0)
    bad, epoch, train_loss = 0, 0, float("nan")
    for epoch in range(1, s.max_epochs + 1):
        model.train()
        order = rng.permutation(train_idx)
        losses = []
        for lo in range(0, len(order), s.batch_size):
            b = torch.from_numpy(order[lo:lo + s.batch_size])
            loss = _loss(model(x_all[b]), y_all[b])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            losses.append(float(loss.detach()))
        train_loss = float(np.mean(losses)) if losses else float("nan")
        if not len(val_idx):
            continue
        model.train(False)
        with torch.no_grad():
            vloss = float(_loss(model(x_val), y_val))
        if vloss < best[0] - 1e-9:
            best, bad = (vloss, copy.deepcopy(model.state_dict()), epoch), 0
        else:
            bad += 1
            if bad >= s.patience:
                break
    if len(val_idx):
        model.load_state_dict(best[1])
    if standardize:
        _affine_output(model, sd, mu)  # back to the targets' units
    model.train(False)
    units = float((sd**2).mean())  # MSEs reported in the targets' units
    out = {"epochs": float(epoch), "train_rows": float(len(train_idx)), "val_rows": float(len(val_idx)),
           "train_mse": train_loss * units}
    if len(val_idx):
        out.update(val_mse=best[0] * units, best_epoch=float(best[2]))
    return out


def torch_state(model: nn.Module, optimizer: torch.optim.Optimizer) -> dict[str, Any]:
    """A model's and its optimiser's state as numpy arrays and plain values (saved without pickle)."""
    opt = optimizer.state_dict()
    return {
        "model": {k: v.detach().cpu().numpy() for k, v in model.state_dict().items()},
        "optimizer": {
            "state": {str(k): {n: (t.detach().cpu().numpy() if torch.is_tensor(t) else t) for n, t in v.items()}
                      for k, v in opt["state"].items()},
            "param_groups": opt["param_groups"],
        },
    }


def load_torch_state(model: nn.Module, optimizer: torch.optim.Optimizer, state: dict[str, Any]) -> None:
    """Inverse of `torch_state`."""
    model.load_state_dict({k: torch.from_numpy(np.asarray(v)) for k, v in state["model"].items()})
    opt = state["optimizer"]
    optimizer.load_state_dict({
        "state": {int(k): {n: (torch.from_numpy(np.asarray(t)) if isinstance(t, np.ndarray) else t)
                           for n, t in v.items()} for k, v in opt["state"].items()},
        "param_groups": opt["param_groups"],
    })

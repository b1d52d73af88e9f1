"""MVR's segment dataset D (FIFO, capacity 2e4) and reference set D_ref (top-k state sequences)."""

from __future__ import annotations

from typing import Any

import numpy as np


class SegmentDataset:
    """Ring buffer of scored segments: states [T, S] (time order), view, video embedding, score psi(o, l).

    ``seq`` identifies the underlying state sequence, shared by the views of one all-view rendering.
    """

    def __init__(self, capacity: int = 20_000) -> None:
        if capacity <= 0:
            raise ValueError(f"dataset capacity must be positive, got {capacity}")
        self.capacity = capacity
        self.size = 0
        self.pos = 0
        self.states: np.ndarray | None = None
        self.embeddings: np.ndarray | None = None
        self.scores = np.zeros(capacity, np.float32)
        self.views = np.zeros(capacity, np.int16)
        self.seq = np.zeros(capacity, np.int64)

    def __len__(self) -> int:
        return self.size

    def add(self, states: np.ndarray, views: np.ndarray, embeddings: np.ndarray, scores: np.ndarray,
            seq: np.ndarray) -> None:
        """Append B segments (oldest out first once full)."""
        states = np.asarray(states, np.float32)
        if self.states is None:
            self.states = np.zeros((self.capacity, *states.shape[1:]), np.float32)
            self.embeddings = np.zeros((self.capacity, np.asarray(embeddings).shape[1]), np.float32)
        assert self.embeddings is not None
        if states.shape[1:] != self.states.shape[1:]:
            raise ValueError(f"segment shape {states.shape[1:]} differs from the dataset's {self.states.shape[1:]}")
        for i in range(len(states)):
            self.states[self.pos] = states[i]
            self.embeddings[self.pos] = embeddings[i]
            self.scores[self.pos] = scores[i]
            self.views[self.pos] = views[i]
            self.seq[self.pos] = seq[i]
            self.pos = (self.pos + 1) % self.capacity
            self.size = min(self.size + 1, self.capacity)

    def indices(self) -> np.ndarray:
        """Valid slots, oldest first."""
        if self.size < self.capacity:
            return np.arange(self.size)
        return (np.arange(self.capacity) + self.pos) % self.capacity

    def split(self, val_fraction: float, rng: np.random.Generator, min_val: int = 2) -> tuple[np.ndarray, np.ndarray]:
        """(train, validation) slot indices; whole state sequences go to one side (views never straddle)."""
        idx = self.indices()
        seqs = np.unique(self.seq[idx])
        n_val = max(min_val, int(round(val_fraction * len(seqs)))) if len(seqs) > 2 * min_val else 0
        val_seqs = rng.choice(seqs, size=n_val, replace=False) if n_val else np.array([], np.int64)
        is_val = np.isin(self.seq[idx], val_seqs)
        return idx[~is_val], idx[is_val]

    def state_dict(self) -> dict[str, Any]:
        idx = self.indices()
        if self.states is None:
            return {"capacity": self.capacity, "size": 0}
        assert self.embeddings is not None
        return {"capacity": self.capacity, "size": self.size, "states": self.states[idx],
                "embeddings": self.embeddings[idx], "scores": self.scores[idx], "views": self.views[idx],
                "seq": self.seq[idx]}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.__init__(int(state["capacity"]))  # type: ignore[misc]
        if int(state["size"]):
            self.add(state["states"], state["views"], state["embeddings"], state["scores"], state["seq"])


class ReferenceSet:
    """The top-k state sequences by video-text similarity, aggregated (mean) over the views they were seen from.

    States and scores are kept in one order (best first); sequences stay whole and in time order.
    """

    def __init__(self, k: int = 10) -> None:
        if k <= 0:
            raise ValueError(f"reference set size k must be positive, got {k}")
        self.k = k
        self.states: np.ndarray | None = None  # [n, T, S]
        self.scores = np.zeros(0, np.float32)
        self.seq = np.zeros(0, np.int64)

    def __len__(self) -> int:
        return len(self.scores)

    def update(self, states: np.ndarray, scores: np.ndarray, seq: np.ndarray) -> bool:
        """Offer segments (several views of one sequence share ``seq``); return whether the set changed."""
        states, scores, seq = np.asarray(states, np.float32), np.asarray(scores, np.float64), np.asarray(seq)
        uniq, first, inverse = np.unique(seq, return_index=True, return_inverse=True)
        agg = np.bincount(inverse, weights=scores) / np.bincount(inverse)  # mean score over views
        cand_states = states[first]
        if self.states is None:
            all_states, all_scores, all_seq = cand_states, agg, uniq
        else:
            keep = ~np.isin(self.seq, uniq)
            all_states = np.concatenate([self.states[keep], cand_states])
            all_scores = np.concatenate([self.scores[keep].astype(np.float64), agg])
            all_seq = np.concatenate([self.seq[keep], uniq])
        order = np.argsort(-all_scores, kind="stable")[: self.k]
        changed = self.states is None or not np.array_equal(np.sort(all_seq[order]), np.sort(self.seq))
        self.states = all_states[order]
        self.scores = all_scores[order].astype(np.float32)
        self.seq = all_seq[order]
        return bool(changed)

    def flat_states(self) -> np.ndarray:
        """All reference states [n * T, S] (the s' of eq. (9), ``eq:r_vlm``)."""
        if self.states is None:
            return np.zeros((0, 0), np.float32)
        return self.states.reshape(-1, self.states.shape[-1])

    def state_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"k": self.k, "scores": self.scores, "seq": self.seq}
        if self.states is not None:
            out["states"] = self.states
        return out

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.k = int(state["k"])
        self.scores = np.asarray(state["scores"], np.float32)
        self.seq = np.asarray(state["seq"], np.int64)
        self.states = np.asarray(state["states"], np.float32) if "states" in state else None

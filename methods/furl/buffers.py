"""FuRL's positive and negative embedding buffers and its rule for which frames are positive.

FuRL (experiments/train_furl.py): an episode with a success gives positives, every frame up to and
including its first success plus the run of successes right after it; an episode without one gives
negatives, all its frames. A positive is 'valid' (may be sampled, with its lagged partner) when it
lies at least ``gap`` steps into its episode; the lagged partner is the positive ``gap`` steps earlier.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def positive_mask(successes: np.ndarray) -> np.ndarray:
    """bool[T] positives of an episode whose step t ended with ``successes[t]`` (all False without a success)."""
    s = np.asarray(successes) > 0
    mask = np.zeros(len(s), bool)
    if not s.any():
        return mask
    first = int(np.argmax(s))
    mask[: first + 1] = True
    after = s[first + 1:]
    run = len(after) if after.all() else int(np.argmin(after))  # consecutive successes after the first
    mask[first + 1: first + 1 + run] = True
    return mask


class EmbeddingBuffers:
    """Ring buffers of positive (with episode and in-episode frame number) and negative frame embeddings."""

    def __init__(self, capacity: int, lag: int) -> None:
        self.capacity, self.lag = capacity, lag
        self.pos: np.ndarray | None = None
        self.neg: np.ndarray | None = None
        self.pos_episode = np.full(capacity, -1, np.int64)
        self.pos_frame = np.zeros(capacity, np.int64)
        self.pos_ptr = self.pos_size = self.neg_ptr = self.neg_size = 0

    def _alloc(self, dim: int) -> None:
        if self.pos is None:
            self.pos = np.zeros((self.capacity, dim), np.float32)
            self.neg = np.zeros((self.capacity, dim), np.float32)

    def add_positive(self, emb: np.ndarray, episode: int) -> None:
        """Positives of one episode in time order (frame numbers 0, 1, ... within the episode)."""
        emb = np.asarray(emb, np.float32)
        if not len(emb):
            return
        self._alloc(emb.shape[1])
        assert self.pos is not None
        for k, e in enumerate(emb):
            self.pos[self.pos_ptr], self.pos_episode[self.pos_ptr], self.pos_frame[self.pos_ptr] = e, episode, k
            self.pos_ptr = (self.pos_ptr + 1) % self.capacity
            self.pos_size = min(self.pos_size + 1, self.capacity)

    def add_negative(self, emb: np.ndarray) -> None:
        emb = np.asarray(emb, np.float32)
        if not len(emb):
            return
        self._alloc(emb.shape[1])
        assert self.neg is not None
        for e in emb:
            self.neg[self.neg_ptr] = e
            self.neg_ptr = (self.neg_ptr + 1) % self.capacity
            self.neg_size = min(self.neg_size + 1, self.capacity)

    def valid(self) -> np.ndarray:
        """Slots whose lagged partner (``lag`` frames earlier, same episode) is still in the buffer."""
        idx = np.arange(self.pos_size)
        partner = (idx - self.lag) % self.capacity
        ok = ((self.pos_frame[idx] >= self.lag) & (self.pos_episode[partner] == self.pos_episode[idx])
              & (self.pos_frame[partner] == self.pos_frame[idx] - self.lag))
        return idx[ok]

    def ready(self) -> bool:
        """Whether the after-success loss can be formed (a valid positive and a negative exist)."""
        return self.neg_size > 0 and len(self.valid()) > 0

    def sample(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(positive, lagged positive, negative) embeddings [n, D] each."""
        assert self.pos is not None and self.neg is not None
        valid = self.valid()
        i = valid[rng.integers(0, len(valid), size=n)]
        return self.pos[i], self.pos[(i - self.lag) % self.capacity], self.neg[rng.integers(0, self.neg_size, n)]

    def state_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {k: getattr(self, k) for k in ("capacity", "lag", "pos_ptr", "pos_size", "neg_ptr",
                                                             "neg_size")}
        out.update(pos_episode=self.pos_episode, pos_frame=self.pos_frame)
        if self.pos is not None and self.neg is not None:
            out.update(pos=self.pos, neg=self.neg)
        return out

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.__init__(int(state["capacity"]), int(state["lag"]))  # type: ignore[misc]
        for k in ("pos_ptr", "pos_size", "neg_ptr", "neg_size"):
            setattr(self, k, int(state[k]))
        self.pos_episode = np.asarray(state["pos_episode"], np.int64).copy()
        self.pos_frame = np.asarray(state["pos_frame"], np.int64).copy()
        if "pos" in state:
            self.pos = np.asarray(state["pos"], np.float32).copy()
            self.neg = np.asarray(state["neg"], np.float32).copy()

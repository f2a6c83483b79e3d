"""Action coverage exactly as the paper defines it (Sec. "Experiment Setup", Performance Metric).

M[N, N-1, |A|] is binary; action a is covered when prod_{i,r} M[i, r, a] = 1 (every
(focus, relation) pair has performed it); coverage = sum_a prod_{i,r} M / |A|.
"""
from __future__ import annotations

import numpy as np

from .features import PairIndex


class Coverage:
    """Tracks M and counts; `record(focus, relation, action)` with object indices."""

    def __init__(self, num_objects: int, num_actions: int):
        self.pairs = PairIndex(num_objects)
        self.shape = (num_objects, num_objects - 1, num_actions)
        self.counts = np.zeros(self.shape, np.int64)
        self.interactions = 0
        self.full_at: int | None = None  # interaction count at which coverage first reached 1
        self._tried = 0

    @property
    def M(self) -> np.ndarray:
        return self.counts > 0

    @property
    def K(self) -> int:
        """N (N-1) |A|: the lower bound on interactions to full coverage."""
        return int(np.prod(self.shape))

    def record(self, focus: int, relation: int, action: int) -> bool:
        """Count one interaction; returns True if it was a new (i, r, a) triple."""
        k = int(self.pairs.slot(focus, relation))
        new = self.counts[focus, k, action] == 0
        self.counts[focus, k, action] += 1
        self.interactions += 1
        if new:
            self._tried += 1
            if self.full_at is None and self._tried == self.K:
                self.full_at = self.interactions
        return bool(new)

    def action_coverage(self) -> float:
        return coverage_of(self.M)

    def triple_fraction(self) -> float:
        """Fraction of (i, r, a) triples tried at least once."""
        return self._tried / self.K

    @property
    def full(self) -> bool:
        return self.full_at is not None

    def state_dict(self) -> dict:
        return {"counts": self.counts.copy(), "interactions": self.interactions, "full_at": self.full_at}

    def load_state_dict(self, state: dict) -> None:
        self.counts = np.array(state["counts"])
        self.interactions = int(state["interactions"])
        self.full_at = None if state["full_at"] is None else int(state["full_at"])
        self._tried = int((self.counts > 0).sum())


def coverage_of(m: np.ndarray) -> float:
    """(sum_a prod_{i,r} M[i, r, a]) / |A| of a binary [N, N-1, A] matrix."""
    m = np.asarray(m, bool)
    return float(m.all(axis=(0, 1)).mean())

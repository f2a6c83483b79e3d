"""Selectors: the agent's greedy normalized-Q choice and the baselines, one interface.

Every selector has `select(pos, vel) -> Choice` and `update(choice, reward)`; the
count-based ones learn in `update`, the DQN ones from the actor buffer (Agent).
`select_many(pos, vel)` chooses for E environments that wait at once (issue 14): one
scoring pass, and the choices of one call distinct, since in the stationary problem
every environment waits in the same state and a plain greedy batch would repeat one
choice E times.
"""
from __future__ import annotations

import numpy as np

from .actions import Choice, distinct_argmax
from .dqn import DQNLearner
from .features import PairIndex


class Selector:
    """Interface: choose (focus, relation, action) in a state; hear the reward of a choice."""

    uses_dqn = False

    def select(self, pos=None, vel=None) -> Choice:
        raise NotImplementedError

    def select_many(self, pos, vel) -> list[Choice]:
        """Choices for E waiting states pos, vel [E, N, 3], distinct within the call where the
        selector ranks its choices; select_many of one state is select of it."""
        return [self.select(p, v) for p, v in zip(pos, vel)]

    def update(self, choice: Choice, reward: float) -> None:
        pass

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, state: dict) -> None:
        pass


class _Triples(Selector):
    def __init__(self, num_objects: int, num_actions: int, rng: np.random.Generator | None = None):
        self.pairs = PairIndex(num_objects)
        self.shape = (num_objects, num_objects - 1, num_actions)
        self.rng = rng if rng is not None else np.random.default_rng(0)

    def _choice(self, flat: int) -> Choice:
        i, k, a = np.unravel_index(int(flat), self.shape)
        return Choice(i, int(self.pairs.relation(i, k)), a)

    def scores(self) -> np.ndarray:
        """The flat scores [F] that select takes the argmax of (count-based: state-free)."""
        raise NotImplementedError

    def select(self, pos=None, vel=None) -> Choice:
        return self._choice(np.argmax(self.scores()))

    def select_many(self, pos, vel) -> list[Choice]:
        s = self.scores()
        return [self._choice(f) for f in distinct_argmax(np.broadcast_to(s, (len(pos), s.size)))]


class RandomSelector(_Triples):
    """Uniform random (i, r, a): K H_K interactions to full coverage on average (coupon collector)."""

    def select(self, pos=None, vel=None) -> Choice:
        return self._choice(self.rng.integers(np.prod(self.shape)))

    def select_many(self, pos, vel) -> list[Choice]:
        return [self.select() for _ in range(len(pos))]  # independent draws, as E single selects


class SweepSelector(_Triples):
    """Tabular count-based sweep: the least-tried triple, first index on ties. Full coverage in exactly K."""

    def __init__(self, num_objects, num_actions, rng=None):
        super().__init__(num_objects, num_actions, rng)
        self.counts = np.zeros(int(np.prod(self.shape)), np.int64)

    def scores(self) -> np.ndarray:
        return -self.counts.astype(np.float64)  # argmax: the least tried, first index on ties

    def update(self, choice: Choice, reward: float) -> None:
        i, j, a = choice
        self.counts[np.ravel_multi_index((i, int(self.pairs.slot(i, j)), a), self.shape)] += 1

    def state_dict(self):
        return {"counts": self.counts.copy()}

    def load_state_dict(self, state):
        self.counts = np.array(state["counts"])


class UCB1Selector(SweepSelector):
    """UCB1 on counts (Sutton & Barto; paper Sec. "Intrinsic Reward Normalization"):
    argmax mean R + c sqrt(ln t / n); untried triples first."""

    def __init__(self, num_objects, num_actions, rng=None, c: float = 1.0):
        super().__init__(num_objects, num_actions, rng)
        self.c = c
        self.sums = np.zeros_like(self.counts, dtype=np.float64)

    def scores(self) -> np.ndarray:
        untried = self.counts == 0
        if untried.any():
            return untried.astype(np.float64)  # the first untried triple
        t = self.counts.sum()
        return self.sums / self.counts + self.c * np.sqrt(np.log(t) / self.counts)

    def update(self, choice: Choice, reward: float) -> None:
        i, j, a = choice
        f = np.ravel_multi_index((i, int(self.pairs.slot(i, j)), a), self.shape)
        self.counts[f] += 1
        self.sums[f] += reward

    def state_dict(self):
        return {"counts": self.counts.copy(), "sums": self.sums.copy()}

    def load_state_dict(self, state):
        self.counts = np.array(state["counts"])
        self.sums = np.array(state["sums"])


class DQNSelector(Selector):
    """Greedy on a DQNLearner's normalized Q (the agent), or epsilon-greedy on raw Q (the baseline)."""

    uses_dqn = True

    def __init__(self, learner: DQNLearner, tried=None):
        """`tried()`: the bool [N, N-1, A] mask of the triples tried so far, read only where the learner's
        config.untried_margin asks for it (DQNLearner.scores)."""
        self.learner = learner
        self.tried = tried

    def _tried(self):
        return self.tried() if self.tried is not None and self.learner.config.untried_margin else None

    def select(self, pos=None, vel=None) -> Choice:
        return self.learner.select(pos, vel, self._tried())

    def select_many(self, pos, vel) -> list[Choice]:
        return self.learner.select_many(pos, vel, self._tried())

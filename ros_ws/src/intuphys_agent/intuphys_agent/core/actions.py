"""The paper's normalized action sets (Sec. "Experiment Setup"), scaled by max_force."""
from __future__ import annotations

import itertools

import numpy as np

_Z = (0.0, 0.75, 1.0)
_GRIDS = {
    27: ((-1.0, 0.0, 1.0), _Z),  # x, y in {-1, 0, 1}, z in {0, 0.75, 1}
    75: ((-1.0, -0.5, 0.0, 0.5, 1.0), _Z),  # x, y in {-1, -0.5, 0, 0.5, 1}, z in {0, 0.75, 1}
    9: ((-1.0, 0.0, 1.0), (0.0,)),  # horizontal only, for the non-stationary problem
}
NAMES = tuple(str(k) for k in _GRIDS)


def normalized_actions(name) -> np.ndarray:
    """Unit action set [A, 3] (each component in [-1, 1]) by name: "27", "75", "9" or the int."""
    key = str(name).strip()
    if key not in NAMES:
        raise ValueError(f"unknown action set {name!r}; known: {', '.join(NAMES)}")
    xy, z = _GRIDS[int(key)]
    # x varies slowest, z fastest: a fixed, documented order so action indices mean the same everywhere.
    return np.array(list(itertools.product(xy, xy, z)), dtype=np.float64)  # [A, 3]


def action_set(name, max_force: float = 400.0) -> np.ndarray:
    """Forces [A, 3] in N: the unit set times max_force (paper: 400 N)."""
    if not (max_force > 0 and np.isfinite(max_force)):
        raise ValueError(f"max_force must be finite and > 0, got {max_force!r}")
    return normalized_actions(name) * float(max_force)


class Choice(tuple):
    """The agent's choice (focus, relation, action): object indices and an action index."""

    __slots__ = ()

    def __new__(cls, focus: int, relation: int, action: int):
        return super().__new__(cls, (int(focus), int(relation), int(action)))

    focus = property(lambda self: self[0])
    relation = property(lambda self: self[1])
    action = property(lambda self: self[2])

    def __repr__(self) -> str:
        return f"Choice(focus={self[0]}, relation={self[1]}, action={self[2]})"


def distinct_argmax(scores: np.ndarray) -> list[int]:
    """Row e's argmax (first index on ties) among the flat indices rows 0..e-1 did not take:
    scores [E, F] -> E distinct indices (E <= F). For E = 1 it is np.argmax."""
    scores = np.array(scores, np.float64)  # a copy: taken entries are masked in place
    taken = []
    for row in scores:
        row[taken] = -np.inf
        taken.append(int(np.argmax(row)))
    return taken

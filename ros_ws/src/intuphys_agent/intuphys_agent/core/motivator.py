"""The internal motivator: R = phi(loss) / U (paper Eq. phi and normR).

The paper writes both that R lies in [0, 1] and that U is infinite (which would
make every R zero). Default here: phi = identity and U = the running maximum of
phi(loss) (including the current loss), so R = loss / max loss so far, which lies
in [0, 1] by construction, is 1 for the most surprising transition yet, and falls
as the predictor learns.
"""
from __future__ import annotations

import math

import numpy as np

from .config import MotivatorConfig

_PHI = {"identity": lambda x: x, "sqrt": np.sqrt, "log1p": np.log1p}


class Motivator:
    """Turns prediction losses into normalized intrinsic rewards; the running max is its only state."""

    def __init__(self, config: MotivatorConfig | None = None):
        self.config = config or MotivatorConfig()
        self.config.validate()
        self.phi = _PHI[self.config.phi]
        self.running_max = 0.0

    @property
    def upper_bound(self) -> float:
        """The U the next reward uses (before it sees its loss)."""
        c = self.config
        if c.upper_bound == "fixed":
            return float(c.fixed_value)
        if c.upper_bound == "none":
            return 1.0
        return max(self.running_max, c.eps)

    def reward(self, loss, update: bool = True) -> np.ndarray | float:
        """R for one loss or an array of losses; `update` folds them into the running max first."""
        arr = np.asarray(loss, np.float64)
        if np.any(~np.isfinite(arr)) or np.any(arr < 0):
            raise ValueError(f"losses must be finite and >= 0, got {arr}")
        value = self.phi(arr)
        if update and self.config.upper_bound == "running_max" and value.size:
            self.running_max = max(self.running_max, float(value.max()))
        r = value / self.upper_bound
        if self.config.clip:
            r = np.clip(r, 0.0, 1.0)
        return float(r) if np.ndim(loss) == 0 else r

    def state_dict(self) -> dict:
        return {"running_max": self.running_max}

    def load_state_dict(self, state: dict) -> None:
        self.running_max = float(state["running_max"])
        assert math.isfinite(self.running_max)

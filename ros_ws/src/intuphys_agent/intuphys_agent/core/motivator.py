"""The internal motivator: R = phi(loss) / U (paper Eq. phi and normR).

The paper writes both that R lies in [0, 1] and that U is infinite (which would
make every R zero). Default here: phi = identity and U = the running maximum of
phi(loss) (including the current loss), so R = loss / max loss so far, which lies
in [0, 1] by construction, is 1 for the most surprising transition yet, and falls
as the predictor learns.

One outlier must not own U for good: a single loss of 1e300 (a rogue message, or a
real spike of the predictor) would make every later R about 1e-301 and end the
agent's curiosity without a word. So U is the running max, but no more than
`outlier_ratio` times the second largest phi(loss) seen (MotivatorConfig). In a
normal run the largest loss is not 10 times the next one and U is exactly the
running max; the outlier itself gets R = 1 (clipped), and `outliers` counts the
losses that were capped.
"""
from __future__ import annotations

import math

import numpy as np

from .config import MotivatorConfig

_PHI = {"identity": lambda x: x, "sqrt": np.sqrt, "log1p": np.log1p}
U_FLOOR = 1e-8
"""The running max's U is at least this, so R is defined while every loss so far is 0."""


class Motivator:
    """Turns prediction losses into normalized intrinsic rewards; the two largest phi(loss) are its state."""

    def __init__(self, config: MotivatorConfig | None = None):
        self.config = config or MotivatorConfig()
        self.config.validate()
        self.phi = _PHI[self.config.phi]
        self.running_max = 0.0  # the largest phi(loss) seen
        self.second_max = 0.0  # the second largest
        self.outliers = 0  # losses whose phi exceeded outlier_ratio x the second largest when they came

    def _fold(self, values: np.ndarray) -> None:
        for v in np.sort(values.ravel())[-2:]:
            v = float(v)
            ratio = self.config.outlier_ratio
            if ratio and self.running_max > 0 and v > ratio * self.running_max:
                self.outliers += 1
            if v >= self.running_max:
                self.running_max, self.second_max = v, self.running_max
            elif v > self.second_max:
                self.second_max = v

    @property
    def upper_bound(self) -> float:
        """The U the next reward uses (before it sees its loss)."""
        c = self.config
        if c.upper_bound == "fixed":
            return float(c.fixed_value)
        if c.upper_bound == "none":
            return 1.0
        u = self.running_max
        if c.outlier_ratio and self.second_max > 0:
            u = min(u, c.outlier_ratio * self.second_max)
        return max(u, U_FLOOR)

    def reward(self, loss, update: bool = True) -> np.ndarray | float:
        """R for one loss or an array of losses; `update` folds them into the running max first."""
        arr = np.asarray(loss, np.float64)
        # -0.0 is refused too: no loss (a sum of norms) is ever negative zero, so it was not computed.
        if np.any(~np.isfinite(arr)) or np.any(np.signbit(arr)):
            raise ValueError(f"losses must be finite and >= 0, got {arr}")
        value = self.phi(arr)
        if update and self.config.upper_bound == "running_max" and value.size:
            self._fold(value)
        r = np.clip(value / self.upper_bound, 0.0, 1.0)  # the DQN's targets assume R in [0, 1] (Eq. normR)
        return float(r) if np.ndim(loss) == 0 else r

    def state_dict(self) -> dict:
        return {"running_max": self.running_max, "second_max": self.second_max, "outliers": self.outliers}

    def load_state_dict(self, state: dict) -> None:
        running, second = float(state["running_max"]), float(state.get("second_max", 0.0))
        if not (math.isfinite(running) and math.isfinite(second) and 0 <= second <= running):
            raise ValueError(f"a motivator state needs finite 0 <= second_max <= running_max, got {state}")
        self.running_max, self.second_max = running, second
        self.outliers = int(state.get("outliers", 0))

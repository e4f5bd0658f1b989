"""The medium's velocity estimated from what the robots sense (eq. 1), never read from the world.

Used by the PD baseline, the IRL learner's ground frame and the peers.
"""

from __future__ import annotations

import numpy as np

from mtepp.interface import Observation
from mtepp.problem import ProblemError

__all__ = ["WindEstimator"]


class WindEstimator:
    """The medium's velocity from sensed states: ``w = dL/dt - V``.

    Between two samples ``dt`` apart with the input held, eq. 1 gives exactly
    ``(L_k - L_{k-1}) / dt = (V_k + V_{k-1}) / 2 + W`` for a constant wind; a first-order
    low-pass with time constant ``time_constant`` smooths gusts.
    """

    def __init__(self, *, time_constant: float = 1.0) -> None:
        if not time_constant >= 0:
            raise ProblemError(f"time_constant must be >= 0; got {time_constant}")
        self.time_constant = float(time_constant)
        self._last: Observation | None = None
        self.estimate: np.ndarray | None = None

    def reset(self) -> None:
        """Forget all samples."""
        self._last = None
        self.estimate = None

    def update(self, observation: Observation) -> np.ndarray:
        """Fold in one observation; return the estimate ``(n_robots, 2)`` (zero at first)."""
        last, self._last = self._last, observation
        if last is None or observation.time <= last.time:
            if self.estimate is None:
                self.estimate = np.zeros_like(observation.positions)
            return self.estimate
        dt = observation.time - last.time
        sample = (observation.positions - last.positions) / dt - 0.5 * (
            observation.velocities + last.velocities
        )
        if self.estimate is None or not np.any(self.estimate):
            self.estimate = sample
        else:
            blend = dt / (dt + self.time_constant)
            self.estimate = self.estimate + blend * (sample - self.estimate)
        return self.estimate

"""The medium's velocity estimated from what the robots sense (eq. 1), never read from the world.

Used by the PD baseline, the IRL learner's ground frame (``IRLConfig(wind_estimate="difference")``)
and the peers. :func:`wind_track` runs any estimate of this interface (this one or
:class:`mtepp.estimation.kalman.KalmanWindEstimator`) along a recorded rollout.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from mtepp.interface import Observation, Rollout
from mtepp.problem import ProblemError

__all__ = ["WindEstimate", "WindEstimator", "wind_track"]


class WindEstimate(Protocol):
    """What the learner asks of a wind estimate (:class:`WindEstimator`,
    :class:`mtepp.estimation.kalman.KalmanWindEstimator`).
    """

    estimate: np.ndarray | None

    def reset(self) -> None:
        """Forget all samples."""

    def update(self, observation: Observation) -> np.ndarray:
        """Fold in one observation; return the estimate ``(n_robots, 2)``."""

    def hold(self, inputs: np.ndarray) -> None:
        """The input ``(n_robots, 2)`` applied from now until the next observation."""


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

    def hold(self, inputs: np.ndarray) -> None:
        """The input applied until the next observation: differencing does not use it."""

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


def wind_track(rollout: Rollout, estimator: WindEstimate) -> np.ndarray:
    """``estimator``'s estimate along a rollout, ``(n_steps + 1, n_robots, 2)``.

    Each sample is folded in, then the input held after it (``rollout.inputs[k]``) is handed
    to :meth:`WindEstimate.hold`, as the controller does while it runs. ``estimator`` is reset
    first.
    """
    estimator.reset()
    out = np.zeros_like(rollout.positions)
    for k, t in enumerate(rollout.times):
        obs = Observation(
            float(t), rollout.positions[k], rollout.velocities[k], float(rollout.cost_integrals[k])
        )
        out[k] = estimator.update(obs)
        if k < len(rollout.inputs):
            estimator.hold(rollout.inputs[k])
    return out

"""The explicit, reported safety layer of the team learner (``--safety-filter``), off by default.

Not part of the learned policy: :class:`SafetyFilter` changes the inputs of pairs about to come
closer than ``r_s`` and the controller reports how many periods it changed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mtepp.irl.pair_term import PairTermError
from mtepp.problem import TeamProblem

__all__ = ["SafetyFilter"]


@dataclass(frozen=True)
class SafetyFilter:
    """The explicit, reported safety layer (``--safety-filter``): not part of the learned policy.

    For each pair closer than ``r_s + trigger`` (surfaces) and closing, the component of each
    robot's input along the line of centres is raised so that the closing speed decays before
    ``r_s`` is reached (a discrete CBF ``d_dot >= -gain (d - r_s)`` shared equally), then the
    input is clipped to ``U_M``. The number of periods it changed an input is reported.

    Parameters
    ----------
    trigger : float
        Metres beyond ``r_s`` where the filter starts acting.
    gain : float
        ``1/s`` of the barrier ``d_dot >= -gain (d - r_s)``.
    """

    trigger: float = 10.0
    gain: float = 0.5

    def __post_init__(self) -> None:
        for name in ("trigger", "gain"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise PairTermError(f"SafetyFilter.{name} must be a positive number; got {value}")

    def apply(
        self,
        inputs: np.ndarray,
        positions: np.ndarray,
        ground_velocities: np.ndarray,
        problem: TeamProblem,
        period: float,
    ) -> tuple[np.ndarray, bool]:
        """Filtered inputs ``(n_robots, 2)`` and whether any input changed."""
        u = inputs.copy()
        changed = False
        gain = problem.input_gain
        pairs = problem.pairs
        offsets = positions[pairs[:, 0]] - positions[pairs[:, 1]]
        centres = np.linalg.norm(offsets, axis=1)
        gaps = centres - problem.robot_radius[pairs[:, 0]] - problem.robot_radius[pairs[:, 1]]
        margins = gaps - problem.safety_distance
        near = np.flatnonzero((centres != 0) & (margins <= self.trigger))
        # in pair order: a pair's correction sees the inputs the pairs before it corrected
        for k in near:
            i, j = pairs[k]
            n = offsets[k] / centres[k]
            margin = margins[k]
            rate = float(np.dot(ground_velocities[i] - ground_velocities[j], n))
            # next-period rate after the inputs: rate + period * n.(B_i u_i - B_j u_j)
            accel = float(np.dot(gain[i] * u[i] - gain[j] * u[j], n))
            need = (-self.gain * max(margin, 0.0) - rate) / period - accel
            if need > 0:
                u[i] = u[i] + 0.5 * need * n / gain[i]
                u[j] = u[j] - 0.5 * need * n / gain[j]
                changed = True
        return np.clip(u, -problem.input_bound, problem.input_bound), changed

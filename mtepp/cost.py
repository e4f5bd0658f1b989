"""The approximate cost of eq. 4 and the exact cost of eq. 3.

Terms of the running cost ``r(X, U)`` (eq. 4):

* time: ``rho * tanh(|L - L_f|^2)`` over the stacked team error (``time_cost="team"``, the
  paper's printed form) or ``rho * sum_i tanh(|L_i - L_if|^2)`` (``"per-robot"``); an optional
  goal width ``w`` replaces ``|e|^2`` by ``|e|^2 / w^2`` (the paper is ``w = 1`` m);
* energy: the non-quadratic functional ``Phi(U)`` of eqs. 5-7 with ``R`` from eq. 8;
* collision: ``Omega_R^T f_R(D)`` with the Gaussian repulsor of eq. 9 and the weights of eq. 11.

Two of the paper's formulas are misprinted (see ``DESIGN.md``); both printed forms stay
available through ``form="paper"``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from mtepp.problem import ProblemError, TeamProblem
from mtepp.shapes import input_cost, repulsor

__all__ = [
    "CostTerms",
    "RunningCost",
    "arrival_cost",
]

TimeCost = Literal["team", "per-robot"]


@dataclass(frozen=True)
class CostTerms:
    """The three terms of eq. 4's integrand, each ``(...,)``."""

    time: np.ndarray
    energy: np.ndarray
    collision: np.ndarray

    @property
    def total(self) -> np.ndarray:
        """``r(X, U)``."""
        return self.time + self.energy + self.collision


@dataclass(frozen=True, eq=False)
class RunningCost:
    """The running cost ``r(X, U)`` of eq. 4 that a controller declares.

    Build it with :meth:`from_problem`. The harness integrates the declared cost and hands
    the integral to the controller (eq. 16); the run's reported ``V`` always uses
    ``RunningCost.from_problem(problem)`` (the paper's form).

    Parameters
    ----------
    problem : TeamProblem
    time_cost : {"team", "per-robot"}
        ``rho tanh(|L - L_f|^2)`` over the stacked team error (eq. 4 as printed), or the sum of
        per-robot terms.
    goal_width : float
        ``w`` in ``tanh(|e|^2 / w^2)``; the paper is 1 m.
    collision_weight : float or None
        ``beta`` of eq. 11; ``None`` takes the problem's.
    """

    problem: TeamProblem
    time_cost: TimeCost = "team"
    goal_width: float = 1.0
    collision_weight: float | None = None

    def __post_init__(self) -> None:
        if self.time_cost not in ("team", "per-robot"):
            raise ProblemError(f"time_cost must be 'team' or 'per-robot'; got {self.time_cost!r}")
        if not np.isfinite(self.goal_width) or self.goal_width <= 0:
            raise ProblemError(f"goal_width must be a positive number; got {self.goal_width}")
        if self.collision_weight is not None and not self.collision_weight > 0:
            raise ProblemError(
                f"collision_weight must be positive or None; got {self.collision_weight}"
            )

    @classmethod
    def from_problem(
        cls,
        problem: TeamProblem,
        *,
        time_cost: TimeCost = "team",
        goal_width: float = 1.0,
        collision_weight: float | None = None,
    ) -> RunningCost:
        """The running cost of eq. 4 for ``problem``; the defaults are the paper's form."""
        return cls(
            problem, time_cost=time_cost, goal_width=goal_width, collision_weight=collision_weight
        )

    @property
    def beta(self) -> float:
        """The collision weight in use."""
        return self.problem.beta if self.collision_weight is None else float(self.collision_weight)

    def describe(self) -> dict[str, object]:
        """The options, for reports."""
        return {
            "time_cost": self.time_cost,
            "goal_width": self.goal_width,
            "collision_weight": self.beta,
        }

    def terms(self, positions: np.ndarray, inputs: np.ndarray) -> CostTerms:
        """The terms of eq. 4's integrand.

        Parameters
        ----------
        positions : (..., n_robots, 2) array
        inputs : (..., n_robots, 2) array

        Returns
        -------
        CostTerms
            each of shape ``(...,)``.
        """
        time, collision = self.state_terms(positions)
        return CostTerms(time=time, energy=self.energy(inputs), collision=collision)

    def energy(self, inputs: np.ndarray) -> np.ndarray:
        """``Phi(U)`` summed over the team (eqs. 5-7), ``(...,)`` for ``(..., n_robots, 2)``."""
        problem = self.problem
        return np.sum(input_cost(inputs, problem.input_bound, problem.input_weight), axis=-1)

    def state_terms(
        self, positions: np.ndarray, *, pairs: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The time and collision terms of eq. 4, each ``(...,)`` for ``(..., n_robots, 2)``.

        ``pairs`` ``(m, 2)``: the pairs of eq. 11's sum to evaluate (default: all of them); a
        caller may leave out pairs farther apart than :func:`mtepp.shapes.repulsor_reach`,
        whose terms are exactly 0.
        """
        error_sq = self._goal_error_sq(positions)
        return self._time_term(error_sq), self._collision_term(positions, error_sq, pairs)

    def time_term(self, positions: np.ndarray) -> np.ndarray:
        """``rho tanh(|L - L_f|^2 / w^2)`` (team) or its per-robot sum, ``(...,)``."""
        return self._time_term(self._goal_error_sq(positions))

    def collision_term(
        self, positions: np.ndarray, *, pairs: np.ndarray | None = None
    ) -> np.ndarray:
        """``Omega_R^T f_R(D)`` (eqs. 9-11), ``(...,)``; ``pairs`` as :meth:`state_terms`."""
        return self._collision_term(positions, self._goal_error_sq(positions), pairs)

    def _goal_error_sq(self, positions: np.ndarray) -> np.ndarray:
        positions = np.asarray(positions, dtype=float)
        return np.sum((positions - self.problem.goals) ** 2, axis=-1)

    def _time_term(self, raw_error_sq: np.ndarray) -> np.ndarray:
        error_sq = raw_error_sq / self.goal_width**2
        if self.time_cost == "team":
            return self.problem.rho * np.tanh(np.sum(error_sq, axis=-1))
        return self.problem.rho * np.sum(np.tanh(error_sq), axis=-1)

    def _collision_term(
        self, positions: np.ndarray, raw_error_sq: np.ndarray, pairs: np.ndarray | None
    ) -> np.ndarray:
        problem = self.problem
        pairs = problem.pairs if pairs is None else pairs
        if not len(pairs):
            return np.zeros(raw_error_sq.shape[:-1])
        positions = np.asarray(positions, dtype=float)
        i, j = pairs[:, 0], pairs[:, 1]
        distance = np.linalg.norm(positions[..., i, :] - positions[..., j, :], axis=-1)
        distance = distance - problem.robot_radius[i] - problem.robot_radius[j]
        c, sigma = problem.repulsor_shape
        # eq. 11 uses the unscaled goal errors: it cancels the repulsor's tail at the goals.
        weights = self.beta * np.tanh(raw_error_sq[..., i] + raw_error_sq[..., j])
        return np.sum(weights * repulsor(distance, c, sigma), axis=-1)

    def __call__(self, positions: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """``r(X, U)`` of eq. 4, ``(...,)``."""
        return self.terms(positions, inputs).total


def arrival_cost(
    times: np.ndarray,
    inputs: np.ndarray,
    arrival_times: np.ndarray,
    *,
    rho: float,
    energy_weight: np.ndarray,
) -> tuple[float, float | None]:
    """The exact cost of eq. 3 in its two accountings.

    ``J_team = rho T + int_0^T U^T P U dt`` with ``T`` the last arrival (eq. 3 as printed), and
    ``J_per_robot = sum_i int_0^{T_i} (rho + U_i^T P_i U_i) dt``.

    Parameters
    ----------
    times : (n_steps + 1,) array
        Boundaries of the intervals over which ``inputs`` were held.
    inputs : (n_steps, n_robots, 2) array
        Input held on ``[times[k], times[k+1])``.
    arrival_times : (n_robots,) array
        Arrival time of each robot, ``nan`` if it never arrived.
    rho : float
    energy_weight : (n_robots, 2) array
        Diagonal of ``P``.

    Returns
    -------
    (J_team, J_per_robot)
        ``J_team`` uses the end of the run for ``T`` when a robot never arrives (a lower bound
        then); ``J_per_robot`` is ``None`` unless every robot arrived.
    """
    times = np.asarray(times, dtype=float)
    inputs = np.asarray(inputs, dtype=float)
    arrival = np.asarray(arrival_times, dtype=float)
    power = np.sum(energy_weight * inputs**2, axis=-1)  # (n_steps, n_robots)
    starts, ends = times[:-1], times[1:]

    def energy_until(horizon: float) -> np.ndarray:
        overlap = np.clip(np.minimum(ends, horizon) - starts, 0.0, None)
        return overlap @ power  # (n_robots,)

    all_arrived = bool(np.all(np.isfinite(arrival)))
    team_horizon = float(np.max(arrival)) if all_arrived else float(times[-1])
    j_team = rho * team_horizon + float(np.sum(energy_until(team_horizon)))
    if not all_arrived:
        return j_team, None
    j_per_robot = sum(rho * t_i + float(energy_until(t_i)[k]) for k, t_i in enumerate(arrival))
    return j_team, float(j_per_robot)

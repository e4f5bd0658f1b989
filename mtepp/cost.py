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
from scipy import integrate
from scipy.special import xlogy

from mtepp.problem import ProblemError, TeamProblem

__all__ = [
    "CostTerms",
    "RunningCost",
    "arrival_cost",
    "fit_input_weight",
    "input_cost",
    "input_cost_shape",
    "repulsor",
    "repulsor_parameters",
    "saturation",
]

Form = Literal["corrected", "paper"]
TimeCost = Literal["team", "per-robot"]


def saturation(xi: np.ndarray, input_bound: np.ndarray) -> np.ndarray:
    """``phi(xi) = U_M tanh(xi / U_M)``, the bounded odd function of eq. 6."""
    return input_bound * np.tanh(xi / input_bound)


def input_cost_shape(s: np.ndarray) -> np.ndarray:
    """``l(u) / U_M^2`` of eq. 7 as a function of ``s = u / U_M``.

    ``l(u) = 2 U_M u atanh(u/U_M) + U_M^2 ln(1 - u^2/U_M^2)
    = U_M^2 [(1+s) ln(1+s) + (1-s) ln(1-s)]``, finite (``2 ln 2``) at ``|s| = 1`` and
    infinite beyond.
    """
    s = np.asarray(s, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        value = xlogy(1 + s, 1 + s) + xlogy(1 - s, 1 - s)
    return np.where(np.abs(s) > 1, np.inf, value)


def input_cost(inputs: np.ndarray, input_bound: np.ndarray, input_weight: np.ndarray) -> np.ndarray:
    """``Phi(U)`` of eqs. 5-7 per robot.

    Parameters
    ----------
    inputs : (..., n_robots, 2) array
    input_bound, input_weight : (n_robots, 2) arrays
        ``U_M`` and the diagonal of ``R``.

    Returns
    -------
    (..., n_robots) array
        ``sum over axes of R * l(u)``.
    """
    shape = input_cost_shape(np.asarray(inputs) / input_bound)
    return np.sum(input_weight * input_bound**2 * shape, axis=-1)


def fit_input_weight(energy_weight: np.ndarray, *, form: Form = "corrected") -> np.ndarray:
    """``R`` so that ``R l(u)`` fits ``P u^2`` in least squares over ``|u| <= U_M`` (eq. 8).

    The least-squares optimum is ``R = P int u^2 l du / int l^2 du`` and does not depend on
    ``U_M``; it gives ``R = 0.829`` for ``P = 1``, the paper's 0.83. The printed eq. 8 has an
    extra factor 2 in the denominator (``form="paper"``, giving 0.415).
    """
    numerator = integrate.quad(lambda s: s**2 * input_cost_shape(s), -1, 1)[0]
    denominator = integrate.quad(lambda s: input_cost_shape(s) ** 2, -1, 1)[0]
    if form == "paper":
        denominator *= 2
    elif form != "corrected":
        raise ProblemError(f"form must be 'corrected' or 'paper'; got {form!r}")
    return np.asarray(energy_weight, dtype=float) * numerator / denominator


def repulsor_parameters(
    *, safety_distance: float, delta: float, kappa: tuple[float, float], form: Form = "corrected"
) -> tuple[float, float]:
    """Steepness ``c`` and range ``sigma`` of the repulsor so that eq. 9 holds.

    Solving ``f_R(r_s) = kappa_1`` and ``f_R(r_s + Delta) = kappa_2`` gives

    .. math::

        c = \\frac{\\ln(\\log_{\\kappa_1} \\kappa_2)}{2 \\ln(1 + \\Delta / r_s)}, \\qquad
        \\sigma = \\exp\\Big(\\ln r_s - \\frac{\\ln(-2 \\ln \\kappa_1)}{2c}\\Big).

    The printed eq. 10 has ``Delta / kappa_2`` for ``Delta / r_s`` (``form="paper"``). With
    ``kappa = (0.95, 0.2)``, ``r_s = 30``, ``Delta = 1`` the corrected form gives the paper's
    ``c = 52.5``, ``sigma = 30.66``.
    """
    kappa_1, kappa_2 = kappa
    if not 0 < kappa_2 < kappa_1 < 1:
        raise ProblemError(f"kappa must satisfy 0 < kappa_2 < kappa_1 < 1; got {kappa}")
    if form == "corrected":
        ratio = delta / safety_distance
    elif form == "paper":
        ratio = delta / kappa_2
    else:
        raise ProblemError(f"form must be 'corrected' or 'paper'; got {form!r}")
    c = np.log(np.log(kappa_2) / np.log(kappa_1)) / (2 * np.log1p(ratio))
    sigma = np.exp(np.log(safety_distance) - np.log(-2 * np.log(kappa_1)) / (2 * c))
    return float(c), float(sigma)


def repulsor(distance: np.ndarray, c: float, sigma: float) -> np.ndarray:
    """Gaussian repulsor of eq. 9 (section III-A.3).

    .. math::

        f_R(d) = \\exp\\big(-\\tfrac12 (d^2 / \\sigma^2)^c\\big) \\text{ for } d > 0,
        \\qquad f_R(d) = 1 \\text{ for } d \\le 0.

    ``d`` is the surface distance of a pair; ``d <= 0`` means the robots' surfaces touch or
    overlap, where the repulsor takes its maximum 1 (the formula gives ``1`` at ``d = 0``; for
    ``d < 0`` a non-integer power of the negative ratio would be NaN). The value is continuous
    at 0 and its derivative, ``-c (d/sigma)^(2c) f_R(d) / d`` for ``d > 0``, tends to 0 there
    for ``c > 1/2`` (the paper's ``c = 52.5``): finite everywhere.

    Parameters
    ----------
    distance : array
        Surface distances ``d`` (m), any shape.
    c, sigma : float
        Steepness and range (:func:`repulsor_parameters`).

    Returns
    -------
    array
        ``f_R(d)`` in ``[0, 1]``, the shape of ``distance``.
    """
    ratio = np.maximum(np.asarray(distance, dtype=float), 0.0) / sigma
    with np.errstate(over="ignore"):  # far pairs: ratio**(2c) = inf, f_R = 0 exactly
        return np.exp(-0.5 * ratio ** (2 * c))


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

    def state_terms(self, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The time and collision terms of eq. 4, each ``(...,)`` for ``(..., n_robots, 2)``."""
        error_sq = self._goal_error_sq(positions)
        return self._time_term(error_sq), self._collision_term(positions, error_sq)

    def time_term(self, positions: np.ndarray) -> np.ndarray:
        """``rho tanh(|L - L_f|^2 / w^2)`` (team) or its per-robot sum, ``(...,)``."""
        return self._time_term(self._goal_error_sq(positions))

    def collision_term(self, positions: np.ndarray) -> np.ndarray:
        """``Omega_R^T f_R(D)`` (eqs. 9-11), ``(...,)``."""
        return self._collision_term(positions, self._goal_error_sq(positions))

    def _goal_error_sq(self, positions: np.ndarray) -> np.ndarray:
        positions = np.asarray(positions, dtype=float)
        return np.sum((positions - self.problem.goals) ** 2, axis=-1)

    def _time_term(self, raw_error_sq: np.ndarray) -> np.ndarray:
        error_sq = raw_error_sq / self.goal_width**2
        if self.time_cost == "team":
            return self.problem.rho * np.tanh(np.sum(error_sq, axis=-1))
        return self.problem.rho * np.sum(np.tanh(error_sq), axis=-1)

    def _collision_term(self, positions: np.ndarray, raw_error_sq: np.ndarray) -> np.ndarray:
        problem = self.problem
        pairs = problem.pairs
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

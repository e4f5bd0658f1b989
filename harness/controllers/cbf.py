"""A control-barrier-function QP safety filter around a nominal controller (the PD+APF baseline).

For each pair ``(i, j)`` with relative position ``p = L_i - L_j`` and relative ground velocity
``v = g_i - g_j`` (``g = V + w``, the sensed-state wind estimate of
:class:`mtepp.pd.WindEstimator`), the barrier is

.. math::

    h = |p|^2 - D^2, \\qquad D = r_s + \\mathrm{radius}_i + \\mathrm{radius}_j,

of relative degree two for the double integrator ``dg/dt = B U`` (eq. 1, constant wind). The
exponential (high-order) CBF condition [Ames2019]_, [Nguyen2016]_ with poles ``alpha_1, alpha_2``,

.. math::

    \\ddot h + (\\alpha_1 + \\alpha_2) \\dot h + \\alpha_1 \\alpha_2 h \\ge 0, \\qquad
    \\dot h = 2 p^T v, \\quad \\ddot h = 2 |v|^2 + 2 p^T (B_i U_i - B_j U_j),

is linear in the inputs. Each control period the filter solves

.. math::

    \\min_{U, \\delta \\ge 0} |U - U_{nom}|^2 + M \\textstyle\\sum \\delta + \\epsilon |\\delta|^2
    \\quad \\text{s.t.}\\quad \\hat n^T (B_i U_i - B_j U_j) + \\delta_{ij} \\ge b_{ij},
    \\quad |U| \\le U_M,

with every row divided by ``2 |p|`` (units m/s^2, ``n = p / |p|``).

Obstacles (``TeamProblem.obstacles``, the map) add one row per robot ``i`` and obstacle ``k``
whose clearance is within ``activation_distance`` of ``r_s``: with the signed distance
``d_k(L_i)`` to the obstacle's surface and its unit gradient ``n_k`` (:mod:`mtepp.geometry`),

.. math::

    h = d_k(L_i) - r_s - \\mathrm{radius}_i, \\qquad \\dot h = n_k^T g_i, \\qquad
    \\ddot h = g_i^T \\nabla^2 d_k\\, g_i + n_k^T B_i U_i \\ge n_k^T B_i U_i,

since the distance to a convex set is convex outside it; the row ``n_k^T B_i U_i \\ge -(\\alpha_1
+ \\alpha_2) \\dot h - \\alpha_1 \\alpha_2 h`` (m/s^2) drops the curvature term, which only makes
it stricter. The robot counts as its bounding disc (``TeamProblem.robot_radius``).

The slack ``delta`` makes the QP always feasible; the linear penalty ``M`` is exact
(``delta = 0`` whenever the hard problem is feasible and ``M`` exceeds its multipliers), so a
positive slack means the barrier condition could not be met within ``|U| <= U_M``: such periods
are counted in ``summary()``.

``osqp`` is fast but stops at ``eps_abs = eps_rel = 1e-3`` by default, so constraints slip by
about that much (``max_constraint_slip``); ``clarabel`` (interior point) is exact to ~1e-8.
Inputs are clipped to the box after the solve, so the bound always holds.

References
----------
.. [Ames2019] A. D. Ames et al., "Control barrier functions: theory and applications", ECC 2019.
.. [Nguyen2016] Q. Nguyen, K. Sreenath, "Exponential control barrier functions for enforcing high
   relative-degree safety-critical constraints", ACC 2016.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from harness.controllers.peers import PeerUnavailable, import_peer
from mtepp.cost import RunningCost
from mtepp.estimation.wind import WindEstimator
from mtepp.interface import Controller, ControllerReport, EpisodeSetup, Observation, Simulator
from mtepp.pd import PDController, PDGains
from mtepp.problem import ProblemError, TeamProblem

__all__ = ["NOMINAL_GAINS", "SOLVERS", "CBFController", "CBFParameters"]

SOLVERS = ("clarabel", "osqp")
"""QP solvers the filter supports through ``qpsolvers``."""

NOMINAL_GAINS = PDGains(position_gain=0.3, velocity_gain=1.2, max_speed=7.0, repulsion_gain=3.0)
"""The nominal PD+APF's gains: the best admissible of the ``cbf`` and ``cbf-fine`` sweeps of
``bench/compare.py`` on the paper scenario (``J_per_robot`` 219.5 against 243.4 with the
foundation's default :class:`~mtepp.pd.PDGains`)."""

_RELAXED = 1e-2
"""Slack (m/s^2) above which a period counts as relaxed (the barrier condition not met); well
above OSQP's default tolerance (1e-3), whose slips are reported separately."""


@dataclass(frozen=True)
class CBFParameters:
    """Settings of :class:`CBFController` (defaults: the sweeps' best on the paper scenario,
    with the nominal gains :data:`NOMINAL_GAINS`).

    Attributes
    ----------
    alpha_1, alpha_2 : float
        Poles (1/s) of the exponential CBF condition; larger lets robots approach faster and
        brake later (harder to honour with bounded inputs).
    solver : {"clarabel", "osqp"}
        QP solver through ``qpsolvers``.
    slack_weight : float
        ``M``, linear penalty on each slack (exact above the constraint multipliers).
    slack_regularisation : float
        ``epsilon``, small quadratic weight on the slacks (strict convexity).
    activation_distance : float
        Pairs whose surface distance exceeds ``r_s`` by more than this (m) are left out of the
        QP (their constraint cannot be active in one period at these speeds).
    solver_options : dict
        Extra keyword arguments for the solver (e.g. ``{"eps_abs": 1e-6}`` for OSQP).
    """

    alpha_1: float = 0.3
    alpha_2: float = 0.3
    solver: str = "clarabel"
    slack_weight: float = 100.0
    slack_regularisation: float = 1.0
    activation_distance: float = 150.0
    solver_options: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("alpha_1", "alpha_2", "slack_weight", "slack_regularisation"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ProblemError(f"CBFParameters.{name} must be positive; got {value}")
        if not self.activation_distance > 0:
            raise ProblemError(
                "CBFParameters.activation_distance must be positive; "
                f"got {self.activation_distance}"
            )
        if self.solver not in SOLVERS:
            raise ProblemError(
                f"CBFParameters.solver must be one of {', '.join(SOLVERS)}; got {self.solver!r}"
            )


class CBFController:
    """A CBF-QP safety filter around ``nominal``; implements
    :class:`mtepp.interface.Controller`.

    Parameters
    ----------
    parameters : CBFParameters, optional
    nominal : Controller, optional
        The controller whose inputs are filtered; default the PD+APF baseline
        (:class:`mtepp.pd.PDController` with ``nominal_gains``). Any controller works, e.g.
        the IRL policy (an explicit, reported safety filter); it is then named
        ``"<nominal>+cbf"``.
    nominal_gains : PDGains, optional
        Gains of the default nominal PD+APF (default :data:`NOMINAL_GAINS`; ignored when
        ``nominal`` is given).
    wind_time_constant : float
        Low-pass time constant (s) of the filter's own :class:`~mtepp.pd.WindEstimator`.

    Raises
    ------
    harness.controllers.peers.PeerUnavailable
        ``qpsolvers`` or the chosen solver is not installed.
    """

    def __init__(
        self,
        parameters: CBFParameters | None = None,
        *,
        nominal: Controller | None = None,
        nominal_gains: PDGains | None = None,
        wind_time_constant: float = 1.0,
    ) -> None:
        self._qpsolvers = import_peer("qpsolvers", controller="cbf")
        self._sparse = import_peer("scipy.sparse", controller="cbf", package="scipy")
        self.parameters = parameters or CBFParameters()
        import_peer(self.parameters.solver, controller="cbf")
        if self.parameters.solver not in self._qpsolvers.available_solvers:
            raise PeerUnavailable(
                f"the cbf controller's solver {self.parameters.solver!r} is not available to "
                f"qpsolvers (available: {', '.join(self._qpsolvers.available_solvers)})"
            )
        self.nominal = nominal or PDController(nominal_gains or NOMINAL_GAINS)
        self.name = "cbf" if nominal is None else f"{self.nominal.name}+cbf"
        self.control_period = self.nominal.control_period
        self.wind = WindEstimator(time_constant=wind_time_constant)
        self.problem: TeamProblem | None = None
        self.running_cost: RunningCost
        self._stats = _Statistics()

    def reset(
        self,
        problem: TeamProblem,
        *,
        rng: np.random.Generator,
        simulator: Simulator | None = None,
    ) -> EpisodeSetup:
        """Start an episode; the nominal controller is reset with the same arguments."""
        setup = self.nominal.reset(problem, rng=rng, simulator=simulator)
        self.control_period = setup.control_period
        self.running_cost = setup.running_cost
        self.problem = problem
        self.wind.reset()
        self._stats = _Statistics()
        return setup

    def barrier_constraints(
        self, positions: np.ndarray, ground_velocities: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The normalised CBF rows of the active pairs.

        Parameters
        ----------
        positions, ground_velocities : (n_robots, 2) arrays

        Returns
        -------
        rows : (n_active, 2 * n_robots) array
            ``row @ U.ravel() >= bound`` is the exponential CBF condition of one pair.
        bounds : (n_active,) array
        barriers : (n_active,) array
            ``h = |p|^2 - D^2`` (m^2) of each active pair.
        """
        if self.problem is None:
            raise RuntimeError("CBFController used before reset(problem)")
        problem, par = self.problem, self.parameters
        n = problem.n_robots
        gain = problem.input_gain
        i, j = problem.pairs[:, 0], problem.pairs[:, 1]
        reach = problem.safety_distance + problem.robot_radius[i] + problem.robot_radius[j]
        offset = positions[i] - positions[j]
        distance = np.sqrt(np.add.reduce(offset * offset, axis=1))  # np.linalg.norm
        active = (distance - reach <= par.activation_distance) & (distance != 0)
        i, j, reach, offset, distance = (
            i[active],
            j[active],
            reach[active],
            offset[active],
            distance[active],
        )
        relative = ground_velocities[i] - ground_velocities[j]
        barriers = distance**2 - reach**2
        rate = 2 * np.add.reduce(offset * relative, axis=1)
        bounds = -(
            2 * np.add.reduce(relative * relative, axis=1)
            + (par.alpha_1 + par.alpha_2) * rate
            + par.alpha_1 * par.alpha_2 * barriers
        )
        normal = offset / distance[:, None]
        rows = np.zeros((len(i), n, 2))
        active_rows = np.arange(len(i))
        rows[active_rows, i] = normal * gain[i]
        rows[active_rows, j] = -normal * gain[j]
        return rows.reshape(-1, 2 * n), bounds / (2 * distance), barriers

    def obstacle_constraints(
        self, positions: np.ndarray, ground_velocities: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The CBF rows of the robot-obstacle pairs within ``activation_distance`` of ``r_s``.

        Parameters
        ----------
        positions, ground_velocities : (n_robots, 2) arrays

        Returns
        -------
        rows : (n_active, 2 * n_robots) array
            ``row @ U.ravel() >= bound`` (module docstring), m/s^2.
        bounds : (n_active,) array
        barriers : (n_active,) array
            ``h = d - r_s - radius_i`` (m) of each active robot-obstacle pair.
        """
        if self.problem is None:
            raise RuntimeError("CBFController used before reset(problem)")
        problem, par = self.problem, self.parameters
        n = problem.n_robots
        rows, bounds, barriers = [], [], []
        reach = problem.safety_distance + problem.robot_radius
        for obstacle in problem.obstacles:
            distance, normal = obstacle.distance_and_gradient(positions)
            barrier = distance - reach
            active = np.flatnonzero(barrier <= par.activation_distance)
            for i in active:
                row = np.zeros((n, 2))
                row[i] = normal[i] * problem.input_gain[i]
                rate = float(normal[i] @ ground_velocities[i])
                rows.append(row.ravel())
                bounds.append(
                    -(par.alpha_1 + par.alpha_2) * rate - par.alpha_1 * par.alpha_2 * barrier[i]
                )
                barriers.append(barrier[i])
        if not rows:
            return np.zeros((0, 2 * n)), np.zeros(0), np.zeros(0)
        return np.array(rows), np.array(bounds), np.array(barriers)

    def act(self, observation: Observation) -> np.ndarray:
        """The filtered inputs ``(n_robots, 2)``, ``|U| <= U_M``."""
        if self.problem is None:
            raise RuntimeError("CBFController.act called before reset(problem)")
        problem = self.problem
        nominal = np.asarray(self.nominal.act(observation), dtype=float)
        ground = observation.velocities + self.wind.update(observation)
        rows, bounds, barriers = self.barrier_constraints(observation.positions, ground)
        stats = self._stats
        stats.periods += 1
        if barriers.size:
            stats.min_barrier = min(stats.min_barrier, float(barriers.min()))
        if problem.obstacles:
            more, more_bounds, obstacle_barriers = self.obstacle_constraints(
                observation.positions, ground
            )
            rows, bounds = np.vstack([rows, more]), np.concatenate([bounds, more_bounds])
            if obstacle_barriers.size:
                stats.min_obstacle_barrier = min(
                    stats.min_obstacle_barrier, float(obstacle_barriers.min())
                )
        if rows.shape[0] == 0 or np.all(rows @ nominal.ravel() >= bounds):
            return np.clip(nominal, -problem.input_bound, problem.input_bound)
        started = time.perf_counter()
        solution = self._solve(nominal.ravel(), rows, bounds)
        stats.solve_time_s += time.perf_counter() - started
        stats.solves += 1
        n_inputs = nominal.size
        if solution is None:
            stats.solver_failures += 1
            return np.clip(nominal, -problem.input_bound, problem.input_bound)
        inputs, slack = solution[:n_inputs], solution[n_inputs:]
        bound = problem.input_bound.ravel()
        slip = float(np.max(bounds - rows @ inputs - slack, initial=0.0))
        stats.max_constraint_slip = max(stats.max_constraint_slip, slip)
        stats.max_box_slip = max(stats.max_box_slip, float(np.max(np.abs(inputs) - bound)))
        stats.max_slack = max(stats.max_slack, float(slack.max(initial=0.0)))
        applied = np.clip(inputs, -bound, bound)
        shortfall = float(np.max(bounds - rows @ applied, initial=0.0))
        stats.max_condition_shortfall = max(stats.max_condition_shortfall, shortfall)
        if slack.max(initial=0.0) > _RELAXED:
            stats.relaxed_periods += 1
        return applied.reshape(nominal.shape)

    def _solve(
        self, nominal: np.ndarray, rows: np.ndarray, bounds: np.ndarray
    ) -> np.ndarray | None:
        """Solve the relaxed QP; ``None`` if the solver reports failure."""
        par, sparse = self.parameters, self._sparse
        n_inputs, n_rows = nominal.size, rows.shape[0]
        cost = sparse.diags(
            np.concatenate([np.full(n_inputs, 2.0), np.full(n_rows, 2 * par.slack_regularisation)])
        ).tocsc()
        linear = np.concatenate([-2.0 * nominal, np.full(n_rows, par.slack_weight)])
        # The box and the slack signs go into G directly: qpsolvers' own conversion of
        # lb/ub is slower than the solve on problems this small.
        identity, zeros = np.eye(n_inputs), np.zeros((n_inputs, n_rows))
        inequality = np.block(
            [
                [-rows, -np.eye(n_rows)],
                [identity, zeros],
                [-identity, zeros],
                [zeros.T, -np.eye(n_rows)],
            ]
        )
        bound = self.problem.input_bound.ravel()
        limits = np.concatenate([-bounds, bound, bound, np.zeros(n_rows)])
        qp = self._qpsolvers.Problem(cost, linear, sparse.csc_matrix(inequality), limits)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            solution = self._qpsolvers.solve_problem(qp, solver=par.solver, **par.solver_options)
        if not solution.found or solution.x is None or not np.all(np.isfinite(solution.x)):
            return None
        return np.asarray(solution.x, dtype=float)

    def summary(self) -> ControllerReport:
        """Parameters, the nominal's own summary and the filter's statistics: QP solves,
        relaxed periods (barrier condition not met within the input box), solver failures
        (nominal used), the largest constraint and box slips of the raw solver output, and the
        largest shortfall of the applied inputs on the CBF condition (slack plus slip), m/s^2.
        """
        details = {
            "filter": "cbf-qp",
            "parameters": asdict(self.parameters),
            "nominal": self.nominal.name,
            "nominal_summary": self.nominal.summary().to_dict(),
            **{
                key: (None if value == float("inf") else value)
                for key, value in asdict(self._stats).items()
            },
        }
        return ControllerReport(mode="none", details=details)


@dataclass
class _Statistics:
    periods: int = 0
    solves: int = 0
    relaxed_periods: int = 0
    solver_failures: int = 0
    max_slack: float = 0.0
    max_constraint_slip: float = 0.0
    max_condition_shortfall: float = 0.0
    max_box_slip: float = 0.0
    min_barrier: float = float("inf")
    min_obstacle_barrier: float = float("inf")
    solve_time_s: float = 0.0

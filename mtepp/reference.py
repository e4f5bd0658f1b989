"""The offline optimum of Problem 1 (eq. 3) with the wind known: the yardstick for every planner.

Direct multiple shooting with the exact discretisation of eq. 1 (``A_s = E_s = I``) under an
input held constant over each interval:

.. math::

    V_{k+1} = V_k + B_s U_k h_k, \\qquad
    L_{k+1} = L_k + (V_k + W) h_k + \\tfrac12 B_s U_k h_k^2,

so the shooting is exact and only the input parametrisation is approximate. The final time is
free (each interval length is a decision variable through the phase durations), ``|U| <= U_M``
are box bounds, ``L(T) = L_f`` and ``dL/dt(T) = 0`` (``V(T) = -W``) are bounds on the last node,
and ``d_ij >= r_s + radius_i + radius_j`` holds at every node and at ``collision_substeps``
points inside every interval. Between those points the exact separation is evaluated afterwards
(the relative position is quadratic in time inside an interval) and reported.

Two accountings of time (see ``DESIGN.md``):

* ``"team"``: eq. 3 as printed, :math:`J = \\rho T + \\int_0^T U^T P U\\,dt`;
* ``"per-robot"``: :math:`J = \\sum_i \\int_0^{T_i} (\\rho + U_i^T P_i U_i)\\,dt`. The horizon is
  split into ``n_robots`` phases; at the end of phase ``k`` the ``k``-th robot of an arrival
  order arrives and then sits at its goal (``V = -W``, ``U = 0``), still counted for collisions.
  Phase ``k`` is paid by the ``n_robots - k`` robots still moving. Phase durations are ``>= 0``, so
  one order covers all solutions whose arrival times are sorted that way; orders are enumerated
  (or sampled for large teams) together with the passing sides.

Locally optimal solutions differ by the side on which each pair passes (the winding of the pair).
Every start first solves with a side constraint for each conflicting pair at its closest approach
in the initial guess, then releases it and re-solves warm-started. The starts run on a coarse
search grid (``search_nodes``); the distinct local optima within 1 % of the best are re-solved on
the full grid (``nodes``, warm-started by exact resampling) and the best is reported with the
number of starts that reached it (``best_hits``, within 1e-3 relative on the search grid).

References
----------
.. [1] Paper of ``seed/000_7e8159ce7b81467a.txt``, Problem 1 (eq. 3).
.. [2] J. A. E. Andersson et al., "CasADi: a software framework for nonlinear optimization and
   optimal control", Math. Prog. Comp. 11, 2019.
"""

from __future__ import annotations

import itertools
import math
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from mtepp.problem import TeamProblem

__all__ = [
    "ReferenceError",
    "ReferenceResult",
    "ReferenceUnavailable",
    "minimum_time_closed_form",
    "solve_reference",
]

Accounting = Literal["team", "per-robot"]

_INSTALL_HINT = "the offline optimum needs CasADi: pip install 'mtepp[reference]'"
_HIT_TOLERANCE = 1e-3
_REFINE_BAND = 0.01  # refine search optima within 1 % of the best on the full grid
_MAX_REFINED = 4


class ReferenceError(ValueError):
    """An argument of the reference solver is invalid."""


class ReferenceUnavailable(RuntimeError):
    """CasADi (the optional extra ``reference``) is not installed."""


def _import_casadi() -> Any:
    try:
        import casadi
    except ImportError as error:
        raise ReferenceUnavailable(_INSTALL_HINT) from error
    return casadi


# --------------------------------------------------------------------------- closed form
def _axis_minimum_time(offset: float, ground_velocity: float, bound: float) -> float:
    """Minimum time to bring ``(p, g) = (offset, ground_velocity)`` to ``(0, 0)``, ``|g'| <= a``."""
    p, g, a = offset, ground_velocity, bound
    switch = p + g * abs(g) / (2 * a)
    if switch > 0:  # first decelerate (u = -a), then accelerate back (u = +a)
        return (g + 2 * math.sqrt(g * g / 2 + a * p)) / a
    if switch < 0:
        return (-g + 2 * math.sqrt(g * g / 2 - a * p)) / a
    return abs(g) / a


def minimum_time_closed_form(
    start: np.ndarray, goal: np.ndarray, wind: np.ndarray, input_bound: np.ndarray | float
) -> float:
    """Minimum arrival time of one robot (no energy term), bang-bang per axis.

    With the ground velocity :math:`g = V + W` each axis is a double integrator
    :math:`\\dot x = g`, :math:`\\dot g = u`, :math:`|u| \\le a` (``a = B_s U_M``, the input
    after gain) from :math:`(x_0, W)` to :math:`(x_f, 0)` (eq. 3's terminal conditions). With
    :math:`p = x_0 - x_f` and the switching function :math:`s = p + g|g|/(2a)`,

    .. math::

        T = \\frac{g + 2\\sqrt{g^2/2 + a p}}{a} \\;(s > 0), \\qquad
        T = \\frac{-g + 2\\sqrt{g^2/2 - a p}}{a} \\;(s < 0), \\qquad T = |g|/a \\;(s = 0).

    The target ``(x_f, 0)`` is an equilibrium, so the faster axis can wait there: the robot's
    minimum time is the larger of the two axes'.

    Parameters
    ----------
    start, goal, wind : (2,) arrays
        Metres, metres, m/s.
    input_bound : float or (2,) array
        Bound on the acceleration per axis, m/s^2 (``B_s U_M``).

    Returns
    -------
    float
        Seconds.
    """
    start, goal, wind = (
        _pair(name, v) for name, v in (("start", start), ("goal", goal), ("wind", wind))
    )
    bound = np.broadcast_to(np.asarray(input_bound, dtype=float), (2,))
    if not np.all(bound > 0):
        raise ReferenceError(f"input_bound must be positive; got {bound.tolist()}")
    return max(
        _axis_minimum_time(float(start[k] - goal[k]), float(wind[k]), float(bound[k]))
        for k in range(2)
    )


def _pair(name: str, value: object) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != (2,) or not np.all(np.isfinite(array)):
        raise ReferenceError(f"{name} must be a finite pair (x, y); got {np.shape(value)}")
    return array


# --------------------------------------------------------------------------- result
@dataclass(frozen=True, eq=False)
class ReferenceResult:
    """The offline optimum and how it was found.

    Attributes
    ----------
    accounting : {"team", "per-robot"}
    J : float
        The optimal cost in the chosen accounting.
    T : float or None
        Final time of the team (``"team"``), else ``None``.
    arrival_times : (n_robots,) array or None
        ``T_i`` (``"per-robot"``), else ``None``.
    energy : float
        :math:`\\sum_i \\int U_i^T P_i U_i\\,dt` up to each robot's paid horizon.
    min_separation : float
        Exact smallest surface-to-surface distance over the whole trajectory, metres (``inf``
        for a lone robot; ``None`` in :meth:`to_dict`).
    node_min_separation : float
        The same at the constrained points only (nodes and substeps).
    max_abs_u : float
        Largest ``|u|`` component.
    solve_time_s : float
        Wall time of all starts.
    converged : bool
        IPOPT succeeded on the best start.
    message : str
        IPOPT's return status of the best start (and notes).
    starts : int
        Number of starts tried.
    best_hits : int
        Starts whose ``J`` is within 1e-3 (relative) of the best.
    grid : dict
        Intervals per phase, collision substeps, largest interval, worst between-node dip.
    wind : (n_robots, 2) array
    order : tuple of int
        Arrival order of the best start (``"per-robot"``; all robots at once for ``"team"``).
    times : (n_intervals + 1,) array
        Node times, seconds.
    positions, velocities : (n_intervals + 1, n_robots, 2) arrays
        ``L`` and ``V`` at the nodes.
    inputs : (n_intervals, n_robots, 2) array
        ``U`` held on ``[times[k], times[k+1])``.
    """

    accounting: str
    J: float
    T: float | None
    arrival_times: np.ndarray | None
    energy: float
    min_separation: float
    node_min_separation: float
    max_abs_u: float
    solve_time_s: float
    converged: bool
    message: str
    starts: int
    best_hits: int
    grid: dict
    wind: np.ndarray
    order: tuple[int, ...]
    times: np.ndarray = field(repr=False)
    positions: np.ndarray = field(repr=False)
    velocities: np.ndarray = field(repr=False)
    inputs: np.ndarray = field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (no trajectory)."""
        out: dict[str, Any] = {"accounting": self.accounting, "J": self.J}
        if self.T is not None:
            out["T"] = self.T
        if self.arrival_times is not None:
            out["arrival_times"] = [float(t) for t in self.arrival_times]
        finite = np.isfinite(self.min_separation)  # inf: a lone robot has no pairs
        out.update(
            energy=self.energy,
            min_separation=self.min_separation if finite else None,
            node_min_separation=self.node_min_separation if finite else None,
            max_abs_u=self.max_abs_u,
            solve_time_s=self.solve_time_s,
            converged=self.converged,
            message=self.message,
            starts=self.starts,
            best_hits=self.best_hits,
            grid=dict(self.grid),
            wind=self.wind.tolist(),
            order=list(self.order),
        )
        return out

    def save_trajectory(self, path: str | Path) -> Path:
        """Write ``times, positions, velocities, inputs, wind`` to a ``.npz`` file."""
        path = Path(path)
        np.savez(
            path,
            times=self.times,
            positions=self.positions,
            velocities=self.velocities,
            inputs=self.inputs,
            wind=self.wind,
        )
        return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")


# --------------------------------------------------------------------------- solver
@dataclass(frozen=True)
class _Layout:
    """Index map of the decision vector ``[tau (phases), L, V (nodes), U (intervals)]``."""

    n_robots: int
    phase_intervals: tuple[int, ...]

    @property
    def n_phases(self) -> int:
        return len(self.phase_intervals)

    @property
    def n_intervals(self) -> int:
        return sum(self.phase_intervals)

    @property
    def phase_of_interval(self) -> np.ndarray:
        return np.repeat(np.arange(self.n_phases), self.phase_intervals)

    @property
    def phase_end_node(self) -> np.ndarray:
        return np.cumsum(self.phase_intervals)

    def split(self, w: Any) -> tuple[Any, Any, Any, Any]:
        """``tau (P,), L (K+1, 2n), V (K+1, 2n), U (K, 2n)`` views of a flat vector."""
        p, k, m = self.n_phases, self.n_intervals, 2 * self.n_robots
        tau = w[:p]
        nodes = (k + 1) * m
        pos = w[p : p + nodes]
        vel = w[p + nodes : p + 2 * nodes]
        inp = w[p + 2 * nodes : p + 2 * nodes + k * m]
        return tau, pos, vel, inp

    @property
    def size(self) -> int:
        k, m = self.n_intervals, 2 * self.n_robots
        return self.n_phases + 2 * (k + 1) * m + k * m


def _pack(layout: _Layout, tau, pos, vel, inp) -> np.ndarray:
    return np.concatenate([np.ravel(tau), np.ravel(pos), np.ravel(vel), np.ravel(inp)])


def _unpack(layout: _Layout, w: np.ndarray):
    n, k = layout.n_robots, layout.n_intervals
    tau, pos, vel, inp = layout.split(np.asarray(w, dtype=float).ravel())
    return (
        tau.copy(),
        pos.reshape(k + 1, n, 2),
        vel.reshape(k + 1, n, 2),
        inp.reshape(k, n, 2),
    )


@dataclass(frozen=True, eq=False)
class _Structure:
    """What every NLP of one call shares: the problem, the wind, the cost weights, options."""

    problem: TeamProblem
    wind: np.ndarray
    phase_weights: np.ndarray
    substeps: int
    options: dict
    collision_avoidance: bool = True
    final_time: float | None = None


@dataclass(frozen=True, eq=False)
class _Nlp:
    layout: _Layout
    guide: Any
    polish: Any
    n_dynamics: int
    n_collision: int
    side_limits: np.ndarray

    def constraint_bounds(self, sides: tuple[int, ...] | None) -> tuple[np.ndarray, np.ndarray]:
        """Bounds on ``g``: dynamics = 0, scaled squared distances >= 1, and the side
        constraints (``+1``: pass on the normal's side, ``-1``: the other, ``None``: free)."""
        n_sides = len(self.side_limits)
        if sides is None:
            side_lb, side_ub = np.full(n_sides, -np.inf), np.full(n_sides, np.inf)
        else:
            side = np.asarray(sides, dtype=float)
            side_lb = np.where(side > 0, self.side_limits, -np.inf)
            side_ub = np.where(side > 0, np.inf, -self.side_limits)
        lower = np.concatenate([np.zeros(self.n_dynamics), np.ones(self.n_collision), side_lb])
        upper = np.concatenate(
            [np.zeros(self.n_dynamics), np.full(self.n_collision, np.inf), side_ub]
        )
        return lower, upper


def _build_nlp(
    ca: Any, build: _Structure, layout: _Layout, side_nodes: list[tuple[int, int, int, Any]]
) -> _Nlp:
    """The NLP shared by all starts on one grid; starts differ by bounds and guesses."""
    problem, substeps = build.problem, build.substeps
    k_total, m = layout.n_intervals, 2 * layout.n_robots
    w = ca.SX.sym("w", layout.size)
    tau, pos, vel, inp = layout.split(w)
    gain = problem.input_gain.ravel()
    weight = problem.energy_weight.ravel()
    wind_flat = build.wind.ravel()
    steps = layout.phase_of_interval
    counts = np.asarray(layout.phase_intervals, dtype=float)
    radius = problem.robot_radius
    pairs = [tuple(p) for p in problem.pairs.tolist()] if build.collision_avoidance else []
    scale = {p: 1.0 / (problem.safety_distance + radius[p[0]] + radius[p[1]]) ** 2 for p in pairs}

    def node(array: Any, k: int) -> Any:
        return array[k * m : (k + 1) * m]

    def separations(points: Any) -> list[Any]:
        out = []
        for i, j in pairs:
            d = points[2 * i : 2 * i + 2] - points[2 * j : 2 * j + 2]
            out.append(ca.dot(d, d) * scale[(i, j)])
        return out

    dynamics, collision = [], []
    energy = 0
    for k in range(k_total):
        h = tau[int(steps[k])] / counts[steps[k]]
        lk, vk, uk = node(pos, k), node(vel, k), node(inp, k)
        acc = gain * uk
        dynamics.append(node(vel, k + 1) - vk - acc * h)
        dynamics.append(node(pos, k + 1) - lk - (vk + wind_flat) * h - 0.5 * acc * h**2)
        energy += h * ca.dot(weight * uk, uk)
        for s in range(1, substeps + 1):
            sh = h * s / (substeps + 1)
            collision += separations(lk + (vk + wind_flat) * sh + 0.5 * acc * sh**2)
    for k in range(k_total + 1):
        collision += separations(node(pos, k))
    sides = []
    for i, j, k, normal in side_nodes:
        lk = node(pos, k)
        sides.append(ca.dot(ca.DM(normal), lk[2 * i : 2 * i + 2] - lk[2 * j : 2 * j + 2]))
    objective = problem.rho * ca.dot(ca.DM(build.phase_weights), tau) + energy
    nlp = {"x": w, "f": objective, "g": ca.vertcat(*dynamics, *collision, *sides)}
    guide_options = dict(build.options, **{"ipopt.tol": 1e-5, "ipopt.acceptable_tol": 1e-3})
    limits = [problem.safety_distance + radius[i] + radius[j] for i, j, _, _ in side_nodes]
    return _Nlp(
        layout=layout,
        guide=ca.nlpsol("reference_guide", "ipopt", nlp, guide_options) if side_nodes else None,
        polish=ca.nlpsol("reference", "ipopt", nlp, build.options),
        n_dynamics=int(sum(x.shape[0] for x in dynamics)),
        n_collision=len(collision),
        side_limits=np.asarray(limits, dtype=float),
    )


def _variable_bounds(
    build: _Structure, layout: _Layout, order: tuple[int, ...]
) -> tuple[np.ndarray, np.ndarray]:
    """Box bounds: inputs, start state, and each robot parked at its goal from its arrival on."""
    problem, wind = build.problem, build.wind
    n, k_total = layout.n_robots, layout.n_intervals
    inf = np.inf
    tau_lb, tau_ub = np.zeros(layout.n_phases), np.full(layout.n_phases, inf)
    if build.final_time is not None:
        tau_lb[:] = tau_ub[:] = build.final_time
    pos_lb = np.full((k_total + 1, n, 2), -inf)
    pos_ub = np.full((k_total + 1, n, 2), inf)
    vel_lb, vel_ub = pos_lb.copy(), pos_ub.copy()
    bound = problem.input_bound
    inp_lb = np.broadcast_to(-bound, (k_total, n, 2)).copy()
    inp_ub = np.broadcast_to(bound, (k_total, n, 2)).copy()
    pos_lb[0] = pos_ub[0] = problem.starts
    vel_lb[0] = vel_ub[0] = 0.0
    ends = layout.phase_end_node
    for rank, robot in enumerate(order):
        end = int(ends[rank]) if layout.n_phases > 1 else int(ends[0])
        pos_lb[end:, robot] = pos_ub[end:, robot] = problem.goals[robot]
        vel_lb[end:, robot] = vel_ub[end:, robot] = -wind[robot]
        inp_lb[end:, robot] = inp_ub[end:, robot] = 0.0
    return (
        _pack(layout, tau_lb, pos_lb, vel_lb, inp_lb),
        _pack(layout, tau_ub, pos_ub, vel_ub, inp_ub),
    )


def _guess(
    problem: TeamProblem,
    wind: np.ndarray,
    layout: _Layout,
    phase_guess: np.ndarray,
    order: tuple[int, ...],
) -> tuple[np.ndarray, np.ndarray]:
    """Straight-line smooth-step paths, each robot arriving at the end of its phase.

    Returns the flat guess and the node positions ``(K+1, n, 2)``.
    """
    n = layout.n_robots
    steps = layout.phase_of_interval
    h = phase_guess[steps] / np.asarray(layout.phase_intervals)[steps]
    times = np.concatenate([[0.0], np.cumsum(h)])
    ends = np.cumsum(phase_guess)
    arrival = np.empty(n)
    for rank, robot in enumerate(order):
        arrival[robot] = ends[rank] if layout.n_phases > 1 else ends[0]
    s = np.clip(times[:, None] / arrival[None, :], 0.0, 1.0)  # (K+1, n)
    shape, rate = 3 * s**2 - 2 * s**3, (6 * s - 6 * s**2) / arrival
    accel = (6 - 12 * s) / arrival**2 * (s < 1)
    delta = problem.goals - problem.starts
    pos = problem.starts + shape[..., None] * delta
    vel = rate[..., None] * delta - wind
    inp = np.clip(
        accel[:-1, :, None] * delta / problem.input_gain, -problem.input_bound, problem.input_bound
    )
    vel[0] = 0.0
    return _pack(layout, phase_guess, pos, vel, inp), pos


def _side_constraints(
    problem: TeamProblem, wind: np.ndarray, positions: np.ndarray
) -> list[tuple[int, int, int, np.ndarray]]:
    """Pairs whose guessed paths conflict: node of closest approach and the passing normal."""
    out = []
    for i, j in problem.pairs.tolist():
        rel = positions[:, i] - positions[:, j]
        dist = np.linalg.norm(rel, axis=1)
        k = int(np.argmin(dist))
        limit = problem.safety_distance + problem.robot_radius[i] + problem.robot_radius[j]
        if dist[k] >= 2 * limit:
            continue
        lo, hi = max(k - 1, 0), min(k + 1, len(rel) - 1)
        direction = rel[hi] - rel[lo]
        if np.linalg.norm(direction) < 1e-9:
            direction = (problem.goals[i] - problem.goals[j]) - (
                problem.starts[i] - problem.starts[j]
            )
        if np.linalg.norm(direction) < 1e-9:
            direction = np.array([1.0, 0.0])
        normal = np.array([-direction[1], direction[0]]) / np.linalg.norm(direction)
        out.append((i, j, k, normal))
    return out


def _segment_min_distance(a: np.ndarray, b: np.ndarray, c: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Exact ``min over [0, h] of |a + b t + c t^2|`` for rows of ``(M, 2)`` coefficients."""
    out = np.minimum(
        np.linalg.norm(a, axis=1), np.linalg.norm(a + b * h[:, None] + c * h[:, None] ** 2, axis=1)
    )
    coeffs = np.stack(
        [
            4 * np.sum(c * c, 1),
            6 * np.sum(b * c, 1),
            2 * (np.sum(b * b, 1) + 2 * np.sum(a * c, 1)),
            2 * np.sum(a * b, 1),
        ],
        axis=1,
    )
    for row in range(len(a)):
        if h[row] <= 0:
            continue
        for root in np.roots(coeffs[row]) if np.any(coeffs[row]) else ():
            if abs(root.imag) < 1e-9 and 0 < root.real < h[row]:
                t = root.real
                out[row] = min(out[row], np.linalg.norm(a[row] + b[row] * t + c[row] * t * t))
    return out


def _separations(problem: TeamProblem, wind: np.ndarray, times, pos, vel, inp, substeps: int):
    """Exact minimum separation, the minimum at constrained points, and the worst dip."""
    h = np.diff(times)
    pairs = problem.pairs
    if len(pairs) == 0:
        return math.inf, math.inf, 0.0
    i, j = pairs[:, 0], pairs[:, 1]
    offset = problem.robot_radius[i] + problem.robot_radius[j]
    ground = vel + wind
    acc = 0.5 * problem.input_gain * inp
    a = (pos[:-1, i] - pos[:-1, j]).reshape(-1, 2)
    b = (ground[:-1, i] - ground[:-1, j]).reshape(-1, 2)
    c = (acc[:, i] - acc[:, j]).reshape(-1, 2)
    hh = np.repeat(h, len(pairs))
    exact = _segment_min_distance(a, b, c, hh).reshape(len(h), len(pairs)) - offset
    sampled = np.full_like(exact, np.inf)
    for s in range(substeps + 2):
        t = (hh * s / (substeps + 1))[:, None]
        d = np.linalg.norm(a + b * t + c * t * t, axis=1).reshape(len(h), len(pairs)) - offset
        sampled = np.minimum(sampled, d)
    return float(exact.min()), float(sampled.min()), float(np.max(sampled - exact))


def _normalise_wind(wind: object, n_robots: int) -> np.ndarray:
    try:
        array = np.asarray(wind, dtype=float)
    except (TypeError, ValueError):
        array = np.full((0,), np.nan)
    if array.shape == (2,):
        array = np.broadcast_to(array, (n_robots, 2))
    if array.shape != (n_robots, 2) or not np.all(np.isfinite(array)):
        raise ReferenceError(
            f"wind must be a finite constant pair (W_x, W_y) in m/s or an array of shape "
            f"({n_robots}, 2); got {wind!r}"
        )
    return np.array(array, dtype=float)


def _check_geometry(problem: TeamProblem) -> None:
    for i, j in problem.pairs.tolist():
        limit = problem.safety_distance + problem.robot_radius[i] + problem.robot_radius[j]
        for what, points in (("starts", problem.starts), ("goals", problem.goals)):
            d = float(np.linalg.norm(points[i] - points[j]))
            if d < limit:
                raise ReferenceError(
                    f"{what} of {problem.robot_names[i]} and {problem.robot_names[j]} are "
                    f"{d:.3f} m apart, below the safety distance {limit:.3f} m: the problem is "
                    f"infeasible (move them apart or lower safety_distance)"
                )


def _normalise_rng(rng: int | np.random.Generator | None) -> np.random.Generator:
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


def _phase_intervals(nodes: int, durations: np.ndarray, floor: int) -> tuple[int, ...]:
    share = durations / durations.sum()
    counts = np.maximum(floor, np.round(share * nodes)).astype(int)
    return tuple(int(c) for c in counts)


def _start_plan(
    n_robots: int,
    guessed_arrival: np.ndarray,
    n_conflicts: int,
    per_robot: bool,
    starts: int,
    rng: np.random.Generator,
) -> list[tuple[tuple[int, ...], tuple[int, ...]]]:
    """(order, sides) of every start; the guessed order and all-positive sides come first.

    Side ``+1`` puts pair ``(i, j)`` left of its relative motion (``-1``: right), so all ``+1``
    is one coherent sense of rotation for every pair, all ``-1`` the other.
    """
    natural = tuple(int(i) for i in np.argsort(guessed_arrival, kind="stable"))
    n_orders = math.factorial(n_robots) if per_robot else 1
    total = n_orders * 2**n_conflicts

    def sides_of(index: int) -> tuple[int, ...]:
        return tuple(1 if (index >> b) & 1 == 0 else -1 for b in range(n_conflicts))

    if total <= starts:
        orders = [natural]
        if per_robot:
            orders += [p for p in itertools.permutations(range(n_robots)) if p != natural]
        return [(o, sides_of(s)) for s in range(2**n_conflicts) for o in orders]
    # too many to enumerate: both coherent patterns (every pair passing the same way round, a
    # roundabout in either sense), then random orders and sides.
    positive = tuple([1] * n_conflicts)
    negative = tuple([-1] * n_conflicts)
    plan = [(natural, positive), (natural, negative)][:starts]
    seen = set(plan)
    while len(plan) < starts:
        order = tuple(int(i) for i in rng.permutation(n_robots)) if per_robot else natural
        candidate = (order, tuple(int(v) for v in rng.choice([-1, 1], size=n_conflicts)))
        if candidate not in seen:
            seen.add(candidate)
            plan.append(candidate)
    return plan


def solve_reference(
    problem: TeamProblem,
    *,
    wind: np.ndarray | tuple[float, float],
    accounting: Accounting = "team",
    nodes: int = 120,
    starts: int = 64,
    collision_substeps: int = 1,
    search_nodes: int | None = None,
    collision_avoidance: bool = True,
    final_time: float | None = None,
    rng: int | np.random.Generator | None = None,
    max_iter: int = 3000,
    time_budget: float | None = None,
) -> ReferenceResult:
    """Solve Problem 1 (eq. 3) offline with the wind known, multi-start over passing sides.

    .. math::

        \\min_{U, T} J \\quad \\text{s.t. eq. 1}, \\; |U| \\le U_M, \\; L(0) = L_0, \\; V(0) = 0,
        \\; L(T) = L_f, \\; \\dot L(T) = 0, \\; d_{ij} \\ge r_s.

    Parameters
    ----------
    problem : TeamProblem
        Starts, goals, ``U_M``, ``B_s``, ``rho``, ``P``, ``r_s`` and radii (surface distances).
    wind : (2,) or (n_robots, 2) array
        The constant wind ``W`` in m/s, known to this solver.
    accounting : {"team", "per-robot"}
        ``rho T`` with one team time (eq. 3 as printed) or ``rho sum_i T_i``.
    nodes : int
        Total number of shooting intervals (split over the phases in ``"per-robot"``).
    starts : int
        Largest number of starts; all (order, sides) combinations are tried if they fit, else
        a sample drawn with ``rng``.
    collision_substeps : int
        Extra collision points inside each interval (0: nodes only).
    search_nodes : int or None
        Intervals of the multi-start search grid; the optima within 1 % of the best are then
        re-solved on ``nodes`` intervals. ``None``: ``min(nodes, 40)``.
    collision_avoidance : bool
        ``False`` drops ``d_ij >= r_s`` (a check of the constraint's price).
    final_time : float or None
        Fix the team's final time ``T`` (``"team"`` only), e.g. the paper's 40 s.
    rng : int, numpy.random.Generator or None
        Seeds the sampling of starts (only used when not all combinations fit).
    max_iter : int
        IPOPT's iteration limit per solve.
    time_budget : float or None
        Wall-time budget of the whole call, seconds. No new start begins once it is spent (the
        first always runs), only the best search optimum is refined after that, and every IPOPT
        solve is capped at ``time_budget`` (``ipopt.max_wall_time``). A soft bound: the solves
        under way when it runs out finish. ``grid`` reports ``planned_starts``,
        ``budget_exhausted``, ``combinations`` (arrival orders times passing-side patterns) and
        ``orders_searched`` of ``orders_total``; with fewer starts than combinations the result
        is the best local optimum found, an upper bound on the optimum. ``None``: no budget.

    Returns
    -------
    ReferenceResult
        ``converged=False`` (with a warning) if IPOPT failed on every start.

    Raises
    ------
    ReferenceUnavailable
        CasADi is not installed.
    ReferenceError
        A bad argument (wind shape, accounting, grid) or an infeasible geometry.
    """
    if accounting not in ("team", "per-robot"):
        raise ReferenceError(f"accounting must be 'team' or 'per-robot'; got {accounting!r}")
    if not isinstance(problem, TeamProblem):
        raise ReferenceError(f"problem must be a TeamProblem; got {type(problem).__name__}")
    wind = _normalise_wind(wind, problem.n_robots)
    n = problem.n_robots
    per_robot = accounting == "per-robot" and n > 1
    phases = n if per_robot else 1
    if int(nodes) != nodes or nodes < 4 * phases:
        raise ReferenceError(f"nodes must be an integer >= {4 * phases}; got {nodes!r}")
    if search_nodes is not None and (
        int(search_nodes) != search_nodes or search_nodes < 4 * phases
    ):
        raise ReferenceError(
            f"search_nodes must be None or an integer >= {4 * phases}; got {search_nodes!r}"
        )
    if int(starts) != starts or starts < 1:
        raise ReferenceError(f"starts must be a positive integer; got {starts!r}")
    if int(collision_substeps) != collision_substeps or collision_substeps < 0:
        raise ReferenceError(
            f"collision_substeps must be a non-negative integer; got {collision_substeps!r}"
        )
    if time_budget is not None and not (
        isinstance(time_budget, (int, float)) and math.isfinite(time_budget) and time_budget > 0
    ):
        raise ReferenceError(
            f"time_budget must be None or a positive number of seconds; got {time_budget!r}"
        )
    if final_time is not None:
        if accounting != "team" and n > 1:
            raise ReferenceError(
                "final_time fixes the team's T: use accounting='team' or final_time=None"
            )
        final_time = float(final_time)
        if not np.isfinite(final_time) or final_time <= 0:
            raise ReferenceError(
                f"final_time must be a positive number of seconds; got {final_time}"
            )
    if collision_avoidance:
        _check_geometry(problem)
    ca = _import_casadi()
    generator = _normalise_rng(rng)
    clock = time.perf_counter()

    bound = problem.input_bound * problem.input_gain
    fastest = np.array(
        [
            minimum_time_closed_form(problem.starts[i], problem.goals[i], wind[i], bound[i])
            for i in range(n)
        ]
    )
    guessed_arrival = 1.4 * np.maximum(fastest, 1e-3)
    if per_robot:
        ranked = np.sort(guessed_arrival)
        phase_guess = np.diff(np.concatenate([[0.0], ranked]))
        phase_guess = np.maximum(phase_guess, 0.05 * ranked[-1])
        phase_weights = np.arange(n, 0, -1, dtype=float)
    else:
        phase_guess = np.array([1.1 * guessed_arrival.max()])
        phase_weights = np.array([float(n) if accounting == "per-robot" else 1.0])
    search = min(int(nodes), 40) if search_nodes is None else int(search_nodes)
    search_layout = _Layout(n, _phase_intervals(search, phase_guess, 4))
    layout = _Layout(n, _phase_intervals(int(nodes), phase_guess, max(4, int(nodes) // 20)))
    options = {
        "ipopt.print_level": 0,
        "print_time": False,
        "ipopt.sb": "yes",
        "ipopt.max_iter": int(max_iter),
        "ipopt.tol": 1e-9,
        "ipopt.acceptable_tol": 1e-6,
    }
    if time_budget is not None:
        options["ipopt.max_wall_time"] = float(time_budget)
    deadline = math.inf if time_budget is None else clock + float(time_budget)
    build = _Structure(
        problem,
        wind,
        phase_weights,
        int(collision_substeps),
        options,
        collision_avoidance=bool(collision_avoidance),
        final_time=final_time,
    )

    natural = tuple(int(i) for i in np.argsort(guessed_arrival, kind="stable"))
    _, guess_positions = _guess(problem, wind, search_layout, phase_guess, natural)
    side_nodes = _side_constraints(problem, wind, guess_positions) if collision_avoidance else []
    plan = _start_plan(n, guessed_arrival, len(side_nodes), per_robot, int(starts), generator)
    n_orders = math.factorial(n) if per_robot else 1
    outcomes = _search(ca, build, search_layout, phase_guess, side_nodes, plan, deadline)
    good = [o for o in outcomes if o.success]
    pool = sorted(good or outcomes, key=lambda o: o.cost)
    hits = sum(1 for o in good if o.cost - pool[0].cost <= _HIT_TOLERANCE * abs(pool[0].cost))

    if layout.phase_intervals == search_layout.phase_intervals:
        best = pool[0]
        refined = 0
    else:  # refine every distinct local optimum close to the best on the full grid
        candidates, seen = [], set()
        for outcome in pool:
            key = (outcome.order, round(outcome.cost, 3))
            if outcome.cost > (1 + _REFINE_BAND) * pool[0].cost or key in seen:
                continue
            seen.add(key)
            candidates.append(outcome)
            if len(candidates) == _MAX_REFINED:
                break
        nlp = _build_nlp(ca, build, layout, [])
        g_lb, g_ub = nlp.constraint_bounds(None)
        fine = []
        for outcome in candidates:
            if fine and time.perf_counter() > deadline:
                break  # out of budget: the best search optimum is refined, no more
            lbx, ubx = _variable_bounds(build, layout, outcome.order)
            x0 = np.clip(_resample(problem, wind, search_layout, outcome.x, layout), lbx, ubx)
            solution = nlp.polish(x0=x0, lbx=lbx, ubx=ubx, lbg=g_lb, ubg=g_ub)
            stats = nlp.polish.stats()
            fine.append(
                _Outcome(
                    float(solution["f"]),
                    bool(stats["success"]),
                    str(stats["return_status"]),
                    np.array(solution["x"]).ravel(),
                    outcome.order,
                )
            )
        refined = len(fine)
        best = min([o for o in fine if o.success] or fine, key=lambda o: o.cost)
    solve_time = time.perf_counter() - clock
    if not best.success:
        warnings.warn(
            f"reference: IPOPT did not converge ({best.status}) on the best of "
            f"{len(outcomes)} starts; the result is an unconverged iterate",
            RuntimeWarning,
            stacklevel=2,
        )
    return _result(
        build,
        accounting,
        layout,
        best,
        hits=hits,
        n_starts=len(outcomes),
        solve_time=solve_time,
        per_robot=per_robot,
        extra_grid={
            "search_intervals": search_layout.n_intervals,
            "planned_starts": len(plan),
            "time_budget_s": None if time_budget is None else float(time_budget),
            "budget_exhausted": len(outcomes) < len(plan) or time.perf_counter() > deadline,
            "combinations": n_orders * 2 ** len(side_nodes),
            "orders_total": n_orders,
            "orders_searched": len({o.order for o in outcomes}),
            "refined_candidates": refined,
            "conflicting_pairs": [list(p[:2]) for p in side_nodes],
        },
    )


@dataclass(frozen=True)
class _Outcome:
    cost: float
    success: bool
    status: str
    x: np.ndarray
    order: tuple[int, ...]


def _search(
    ca: Any,
    build: _Structure,
    layout: _Layout,
    phase_guess: np.ndarray,
    side_nodes: list,
    plan: list,
    deadline: float = math.inf,
) -> list[_Outcome]:
    """Every start: solve with its passing sides imposed, then released (warm-started); no new
    start after ``deadline`` (``time.perf_counter()`` seconds), the first always runs."""
    problem, wind = build.problem, build.wind
    nlp = _build_nlp(ca, build, layout, side_nodes)
    g_lb, g_ub = nlp.constraint_bounds(None)
    outcomes = []
    for order, sides in plan:
        if outcomes and time.perf_counter() > deadline:
            break
        x0, _ = _guess(problem, wind, layout, phase_guess, order)
        lbx, ubx = _variable_bounds(build, layout, order)
        x0 = np.clip(x0, lbx, ubx)
        if nlp.guide is not None:
            side_lb, side_ub = nlp.constraint_bounds(sides)
            x0 = np.array(nlp.guide(x0=x0, lbx=lbx, ubx=ubx, lbg=side_lb, ubg=side_ub)["x"])
        solution = nlp.polish(x0=x0, lbx=lbx, ubx=ubx, lbg=g_lb, ubg=g_ub)
        stats = nlp.polish.stats()
        outcomes.append(
            _Outcome(
                float(solution["f"]),
                bool(stats["success"]),
                str(stats["return_status"]),
                np.array(solution["x"]).ravel(),
                order,
            )
        )
    return outcomes


def _resample(
    problem: TeamProblem, wind: np.ndarray, coarse: _Layout, x: np.ndarray, fine: _Layout
) -> np.ndarray:
    """A coarse solution on a finer grid with the same phases (exact states, held inputs)."""
    tau, pos, vel, inp = _unpack(coarse, x)
    tau = np.maximum(tau, 0.0)
    c_steps = coarse.phase_of_interval
    c_h = tau[c_steps] / np.asarray(coarse.phase_intervals)[c_steps]
    c_times = np.concatenate([[0.0], np.cumsum(c_h)])
    f_steps = fine.phase_of_interval
    f_h = tau[f_steps] / np.asarray(fine.phase_intervals)[f_steps]
    f_times = np.concatenate([[0.0], np.cumsum(f_h)])
    k = np.clip(np.searchsorted(c_times, f_times, side="right") - 1, 0, coarse.n_intervals - 1)
    s = (f_times - c_times[k])[:, None, None]
    acc = problem.input_gain * inp[k]
    f_vel = vel[k] + acc * s
    f_pos = pos[k] + (vel[k] + wind) * s + 0.5 * acc * s**2
    mid = 0.5 * (f_times[:-1] + f_times[1:])
    km = np.clip(np.searchsorted(c_times, mid, side="right") - 1, 0, coarse.n_intervals - 1)
    return _pack(fine, tau, f_pos, f_vel, inp[km])


def _result(
    build: _Structure,
    accounting: str,
    layout: _Layout,
    best: _Outcome,
    *,
    hits: int,
    n_starts: int,
    solve_time: float,
    per_robot: bool,
    extra_grid: dict,
) -> ReferenceResult:
    problem, wind, substeps = build.problem, build.wind, build.substeps
    cost, success, status, x, order = best.cost, best.success, best.status, best.x, best.order
    tau, pos, vel, inp = _unpack(layout, x)
    tau = np.maximum(tau, 0.0)
    # IPOPT relaxes bounds by ~1e-8; report inputs inside the box.
    inp = np.clip(inp, -problem.input_bound, problem.input_bound)
    steps = layout.phase_of_interval
    h = tau[steps] / np.asarray(layout.phase_intervals)[steps]
    times = np.concatenate([[0.0], np.cumsum(h)])
    ends = np.cumsum(tau)
    n = problem.n_robots
    if per_robot:
        arrival = np.empty(n)
        for rank, robot in enumerate(order):
            arrival[robot] = ends[rank]
    else:
        arrival = np.full(n, ends[0])
    power = np.sum(problem.energy_weight * inp**2, axis=-1)  # (K, n)
    energy = float(np.sum(h @ power))
    exact, sampled, dip = _separations(problem, wind, times, pos, vel, inp, substeps)
    grid = {
        "method": "direct multiple shooting, exact zero-order-hold discretisation",
        "intervals": layout.n_intervals,
        "phase_intervals": list(layout.phase_intervals),
        "collision_substeps": substeps,
        "max_interval_s": float(h.max()),
        "worst_between_node_dip_m": dip,
        "collision_avoidance": build.collision_avoidance,
        **extra_grid,
    }
    team = accounting == "team" or not per_robot
    return ReferenceResult(
        accounting=accounting,
        J=cost,
        T=float(ends[0]) if accounting == "team" else None,
        arrival_times=None if accounting == "team" else arrival,
        energy=energy,
        min_separation=exact,
        node_min_separation=sampled,
        max_abs_u=float(np.max(np.abs(inp))) if inp.size else 0.0,
        solve_time_s=solve_time,
        converged=success,
        message=status,
        starts=n_starts,
        best_hits=hits,
        grid=grid,
        wind=wind,
        order=tuple(order) if not team else tuple(range(n)),
        times=times,
        positions=pos,
        velocities=vel,
        inputs=inp,
    )

"""The transcription of Problem 1 (eq. 3) for the offline optimum: direct multiple shooting.

The exact discretisation of eq. 1 (``A_s = E_s = I``) under an input held constant over each
interval:

.. math::

    V_{k+1} = V_k + B_s U_k h_k, \\qquad
    L_{k+1} = L_k + (V_k + W) h_k + \\tfrac12 B_s U_k h_k^2,

so the shooting is exact and only the input parametrisation is approximate. Problem 1
[Paper]_ is transcribed for CasADi [CasADi]_; the final time is free (each interval length is a
decision variable through the phase durations), ``|U| <= U_M`` are box bounds,
``L(T) = L_f`` and ``dL/dt(T) = 0`` (``V(T) = -W``) are bounds on the last node, and
``d_ij >= r_s + radius_i + radius_j`` holds at every node and at ``collision_substeps`` points
inside every interval (:mod:`mtepp.optimum.result` evaluates the exact separation between
those points afterwards).

Obstacles (``TeamProblem.obstacles``) add, at the same points, one smooth constraint per robot
and obstacle that keeps the robot's centre outside a smooth set holding the obstacle grown by
``D = r_s + radius_i`` (:func:`obstacle_barrier`, ``>= 1``): a disc grown by ``D`` (exact);
a box as the superellipse ``||(q_x / (h_x + D), q_y / (h_y + D))||_16`` (exact on the box's
axes, its corners scaled out until it holds the rounded box); a capsule as the box that holds
it; an ellipse scaled by ``1 + D / min(a, b)`` (conservative along its long axis). The exact
clearance along the solution is evaluated afterwards (:mod:`mtepp.optimum.result`).

This module holds the decision vector's layout, the CasADi NLP shared by all starts on one grid
(with the optional passing-side constraints), the box bounds, the initial guesses and the exact
resampling of a coarse solution onto a finer grid. CasADi is imported lazily, only when a solve
is asked for (:func:`_import_casadi`): the ``reference`` extra is optional. The multi-start search
that drives it is :func:`mtepp.optimum.reference.solve_reference`.

References
----------
.. [Paper] Paper of ``seed/000_7e8159ce7b81467a.txt``, Problem 1 (eq. 3).
.. [CasADi] J. A. E. Andersson et al., "CasADi: a software framework for nonlinear optimization and
   optimal control", Math. Prog. Comp. 11, 2019.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mtepp.problem import TeamProblem

__all__ = ["ReferenceUnavailable", "obstacle_barrier"]

_SUPERELLIPSE = 16  # the even power of the box's smooth outline

_INSTALL_HINT = "the offline optimum needs CasADi: pip install 'mtepp[reference]'"


class ReferenceUnavailable(RuntimeError):
    """CasADi (the optional extra ``reference``) is not installed."""


def _import_casadi() -> Any:
    try:
        import casadi
    except ImportError as error:
        raise ReferenceUnavailable(_INSTALL_HINT) from error
    return casadi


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
        constraints (``+1``: pass on the normal's side, ``-1``: the other, ``None``: free).
        """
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
    if build.collision_avoidance and problem.obstacles:
        barriers = [
            (i, obstacle_barrier(obstacle, problem.safety_distance + radius[i], ca))
            for obstacle in problem.obstacles
            for i in range(layout.n_robots)
        ]

        def clearances(points: Any) -> list[Any]:
            return [barrier(points[2 * i : 2 * i + 2]) for i, barrier in barriers]

        for k in range(k_total):
            h = tau[int(steps[k])] / counts[steps[k]]
            lk, vk, acc = node(pos, k), node(vel, k), gain * node(inp, k)
            for s in range(1, substeps + 1):
                sh = h * s / (substeps + 1)
                collision += clearances(lk + (vk + wind_flat) * sh + 0.5 * acc * sh**2)
        for k in range(k_total + 1):
            collision += clearances(node(pos, k))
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


def obstacle_barrier(obstacle: Any, distance: float, ca: Any = None):
    """A smooth function of a point, ``>= 1`` outside a set that holds ``obstacle`` grown by
    ``distance`` metres (module docstring).

    Parameters
    ----------
    obstacle : mtepp.geometry.Obstacle
    distance : float
        ``D``, m.
    ca : module, optional
        CasADi (the function then takes and returns CasADi expressions); ``None``: numpy,
        for points ``(n, 2)``.

    Returns
    -------
    callable
    """
    cosine, sine = np.cos(obstacle.angle), np.sin(obstacle.angle)
    cx, cy = obstacle.centre
    sizes = obstacle.sizes

    def local(point: Any) -> tuple[Any, Any]:
        if ca is None:
            point = np.asarray(point, dtype=float)
            x, y = point[..., 0] - cx, point[..., 1] - cy
        else:
            x, y = point[0] - cx, point[1] - cy
        return cosine * x + sine * y, -sine * x + cosine * y

    if obstacle.kind == "disc":
        reach = sizes[0] + distance
        return lambda point: _square_sum(*local(point)) / reach**2
    if obstacle.kind == "ellipse":
        scale = 1 + distance / min(sizes)
        a, b = sizes[0] * scale, sizes[1] * scale
        return lambda point: _square_sum(local(point)[0] / a, local(point)[1] / b)
    if obstacle.kind == "box":
        half = (sizes[0] + distance, sizes[1] + distance)
    else:  # capsule: the box that holds it
        half = (sizes[0] + sizes[1] + distance, sizes[1] + distance)
    power = _SUPERELLIPSE

    def norm(qx: Any, qy: Any) -> Any:
        # + 1e-6: smooth at the centre too (a straight guess through a wall's middle)
        return ((qx / half[0]) ** power + (qy / half[1]) ** power + 1e-6) ** (1.0 / power)

    # scale the superellipse out until it holds the exactly grown shape: the points
    # support(u) + D u over directions u, in the obstacle's frame
    phi = np.linspace(0.0, 2 * np.pi, 1440, endpoint=False)
    ux, uy = np.cos(phi), np.sin(phi)
    if obstacle.kind == "box":
        gx = np.sign(ux) * sizes[0] + distance * ux
        gy = np.sign(uy) * sizes[1] + distance * uy
    else:
        gx = np.sign(ux) * sizes[0] + (sizes[1] + distance) * ux
        gy = (sizes[1] + distance) * uy
    fit = max(1.0, float(np.max(norm(gx, gy))) * (1 + 1e-9))
    return lambda point: norm(*local(point)) / fit


def _square_sum(x: Any, y: Any) -> Any:
    return x * x + y * y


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


@dataclass(frozen=True)
class _Outcome:
    cost: float
    success: bool
    status: str
    x: np.ndarray
    order: tuple[int, ...]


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

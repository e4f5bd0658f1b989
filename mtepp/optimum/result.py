"""What the offline optimum returns: :class:`ReferenceResult`, built from the best start.

The result of :func:`mtepp.optimum.reference.solve_reference` (and the argument error of the
reference solvers, :class:`ReferenceError`). Building it decodes the decision vector of the direct
multiple shooting (:mod:`mtepp.optimum.shooting`), reports the energy and the grid, and evaluates
the exact smallest separation of every pair: inside an interval the relative position is quadratic
in time, so its minimum is found from the roots of a cubic, not only at the constrained points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mtepp.optimum.shooting import _Layout, _Outcome, _Structure, _unpack
from mtepp.problem import TeamProblem

__all__ = ["ReferenceError", "ReferenceResult"]


class ReferenceError(ValueError):
    """An argument of the reference solver is invalid."""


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


def _obstacle_clearance(problem: TeamProblem, wind: np.ndarray, times, pos, vel, inp) -> float:
    """Smallest surface clearance of any robot from any obstacle along the solution (each
    interval sampled at 16 points of the exact quadratic path), m; ``inf`` without obstacles.
    """
    if not problem.obstacles:
        return math.inf
    from mtepp.geometry import clearance

    h = np.diff(times)[:, None, None]
    ground = vel[:-1] + wind
    acc = 0.5 * problem.input_gain * inp
    points = [pos[:-1] + ground * (h * s) + acc * (h * s) ** 2 for s in np.linspace(0, 1, 17)]
    flat = np.concatenate([p.reshape(-1, 2) for p in points])
    distance, _ = clearance(problem.obstacles, flat)
    radius = np.tile(problem.robot_radius, len(flat) // problem.n_robots)
    return float(np.min(distance - radius))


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
        "min_obstacle_clearance_m": (
            None
            if not problem.obstacles
            else _obstacle_clearance(problem, wind, times, pos, vel, inp)
        ),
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

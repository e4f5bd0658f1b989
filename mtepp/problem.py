"""The team problem of the paper's eqs. 1-3.

Each robot is a planar double integrator whose position moves with its own velocity
relative to the medium plus the (unknown) wind, eq. 1 with ``A_s = E_s = I``:

.. math::

    \\dot L_i = V_i + W_i, \\qquad \\dot V_i = B_s U_i, \\qquad |U_i| \\le U_{iM}.

The learner knows everything in :class:`TeamProblem`; it never knows ``W``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from mtepp.errors import ProblemError
from mtepp.geometry import Obstacle
from mtepp.shapes import fit_input_weight, repulsor_parameters

__all__ = ["ProblemError", "TeamProblem"]


def _per_input(name: str, value: object, n_robots: int) -> np.ndarray:
    """Broadcast a scalar, a per-axis pair or a full ``(n_robots, 2)`` array."""
    array = np.asarray(value, dtype=float)
    if array.ndim == 0 or array.shape == (2,):
        array = np.broadcast_to(array, (n_robots, 2))
    elif array.shape == (2 * n_robots,):
        array = array.reshape(n_robots, 2)
    if array.shape != (n_robots, 2):
        raise ProblemError(
            f"{name} must be a number, a pair (x, y) or an array of shape ({n_robots}, 2); "
            f"got shape {np.shape(value)}"
        )
    return _frozen(name, array)


def _frozen(name: str, array: np.ndarray) -> np.ndarray:
    if not np.all(np.isfinite(array)):
        raise ProblemError(f"{name} must be finite; got {array.tolist()}")
    array = np.array(array, dtype=float)
    array.setflags(write=False)
    return array


def _positive_number(name: str, value: float) -> float:
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise ProblemError(f"{name} must be a positive finite number; got {value}")
    return value


@dataclass(frozen=True, eq=False)
class TeamProblem:
    """Problem 1 (eq. 3) and the parameters of its approximate cost (eq. 4).

    Parameters
    ----------
    starts : (n_robots, 2) array
        Initial positions ``L_i0`` in metres; initial own velocities are zero.
    goals : (n_robots, 2) array
        Destinations ``L_if`` in metres.
    input_bound : number, pair or (n_robots, 2) array
        ``U_M``, the bound on each input component (m/s^2 after ``input_gain``).
    input_gain : number, pair or (n_robots, 2) array
        The diagonal of ``B_s`` (actuator gear / mass).
    rho : float
        Weight of travel time (eq. 3).
    beta : float
        Weight of collision avoidance (eq. 11).
    energy_weight : number, pair or (n_robots, 2) array
        The diagonal of ``P`` (eq. 3).
    safety_distance : float
        ``r_s`` in metres.
    repulsor_kappa : (float, float)
        ``(kappa_1, kappa_2)`` of eq. 9, ``0 < kappa_2 < kappa_1 < 1``.
    repulsor_delta : float
        ``Delta`` of eq. 9 in metres.
    robot_radius : number or (n_robots,) array
        Physical radius; safety is measured between surfaces (0: point masses).
    robot_names : tuple of str
        Names used in reports; default ``robot_1 .. robot_N``.
    obstacles : tuple of :class:`mtepp.geometry.Obstacle`
        The static obstacles of the map (default none). The scenario loader fills it from the
        scenario's geoms; the cost of eq. 4 does not use it yet.
    """

    starts: np.ndarray
    goals: np.ndarray
    input_bound: np.ndarray = 1.0  # type: ignore[assignment]
    input_gain: np.ndarray = 1.0  # type: ignore[assignment]
    rho: float = 1.0
    beta: float = 1.0
    energy_weight: np.ndarray = 1.0  # type: ignore[assignment]
    safety_distance: float = 30.0
    repulsor_kappa: tuple[float, float] = (0.95, 0.2)
    repulsor_delta: float = 1.0
    robot_radius: np.ndarray = 0.0  # type: ignore[assignment]
    robot_names: tuple[str, ...] = field(default=())
    obstacles: tuple[Obstacle, ...] = field(default=())

    def __post_init__(self) -> None:
        starts = np.asarray(self.starts, dtype=float)
        goals = np.asarray(self.goals, dtype=float)
        if starts.ndim != 2 or starts.shape[1] != 2 or starts.shape[0] < 1:
            raise ProblemError(f"starts must have shape (n_robots, 2); got {starts.shape}")
        if goals.shape != starts.shape:
            raise ProblemError(
                f"goals must have the shape of starts {starts.shape}; got {goals.shape}"
            )
        n = starts.shape[0]
        setattr_ = object.__setattr__
        setattr_(self, "starts", _frozen("starts", starts))
        setattr_(self, "goals", _frozen("goals", goals))
        for name in ("input_bound", "input_gain", "energy_weight"):
            array = _per_input(name, getattr(self, name), n)
            if np.any(array <= 0):
                raise ProblemError(f"{name} must be positive; got {array.tolist()}")
            setattr_(self, name, array)
        setattr_(self, "rho", _positive_number("rho", self.rho))
        setattr_(self, "beta", _positive_number("beta", self.beta))
        setattr_(self, "safety_distance", _positive_number("safety_distance", self.safety_distance))
        setattr_(self, "repulsor_delta", _positive_number("repulsor_delta", self.repulsor_delta))
        kappa = tuple(float(k) for k in np.ravel(self.repulsor_kappa))
        if len(kappa) != 2 or not 0 < kappa[1] < kappa[0] < 1:
            raise ProblemError(
                f"repulsor_kappa must be two numbers with 0 < kappa_2 < kappa_1 < 1 (eq. 9); "
                f"got {list(kappa)}"
            )
        setattr_(self, "repulsor_kappa", kappa)
        radius = np.broadcast_to(np.asarray(self.robot_radius, dtype=float), (n,))
        if np.any(radius < 0):
            raise ProblemError(f"robot_radius must be >= 0; got {radius.tolist()}")
        setattr_(self, "robot_radius", _frozen("robot_radius", radius))
        names = tuple(self.robot_names) or tuple(f"robot_{k + 1}" for k in range(n))
        if len(names) != n:
            raise ProblemError(f"robot_names must have {n} names; got {len(names)}")
        setattr_(self, "robot_names", names)
        obstacles = tuple(self.obstacles)
        for index, obstacle in enumerate(obstacles):
            if not isinstance(obstacle, Obstacle):
                raise ProblemError(
                    f"obstacles[{index}] must be an mtepp.geometry.Obstacle; "
                    f"got {type(obstacle).__name__}"
                )
        setattr_(self, "obstacles", obstacles)

    @property
    def n_robots(self) -> int:
        """Number of robots ``N``."""
        return self.starts.shape[0]

    @cached_property
    def input_weight(self) -> np.ndarray:
        """``R`` of eq. 5 fitted to ``P`` by least squares (eq. 8, corrected), ``(n_robots, 2)``."""
        return fit_input_weight(self.energy_weight)

    @cached_property
    def repulsor_shape(self) -> tuple[float, float]:
        """``(c, sigma)`` of the Gaussian repulsor from eq. 10 (corrected)."""
        return repulsor_parameters(
            safety_distance=self.safety_distance,
            delta=self.repulsor_delta,
            kappa=self.repulsor_kappa,
        )

    @cached_property
    def pairs(self) -> np.ndarray:
        """Index pairs ``(i, j)``, ``i < j``, in the order of ``D`` (eq. 11), ``(n_pairs, 2)``."""
        i, j = np.triu_indices(self.n_robots, k=1)
        pairs = np.stack([i, j], axis=1)
        pairs.setflags(write=False)
        return pairs

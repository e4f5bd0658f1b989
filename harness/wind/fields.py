"""Wind fields: the wind ``W(L, t)`` of eq. 1 a world queries every physics step.

:class:`Wind` is the protocol; :class:`ConstantWind`, :class:`ShearWind`, :class:`VortexWind`
and :class:`GustWind` are the fields :func:`harness.wind.parse_disturbance` draws (the spec
grammar and its ranges are in :mod:`harness.wind.spec`).

Notes
-----
``gust`` starts from a draw of its stationary distribution, so its statistics do not depend on
time, and steps with the exact discretisation of the Ornstein-Uhlenbeck process,

.. math::

    W_{t+\\Delta t} = \\bar W + (W_t - \\bar W) e^{-\\Delta t / \\tau}
        + \\sigma \\sqrt{1 - e^{-2 \\Delta t / \\tau}} \\, \\xi, \\qquad \\xi \\sim N(0, I),

holding ``W`` between steps.

The vortex's tangential speed is :math:`v_\\theta(r) = \\frac{\\Gamma}{2 \\pi r}
(1 - e^{-r^2 / r_c^2})`: smooth, zero at the centre, at most about
:math:`0.638 \\, \\Gamma / (2 \\pi r_c)` (at :math:`r \\approx 1.12 \\, r_c`). The shear grows
linearly away from ``y0``; it is finite everywhere but unbounded.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = [
    "ConstantWind",
    "DisturbanceError",
    "GustWind",
    "ShearWind",
    "VortexWind",
    "Wind",
]


class DisturbanceError(ValueError):
    """A disturbance spec is malformed, or a wind was used out of order."""


@runtime_checkable
class Wind(Protocol):
    """A drawn disturbance: the medium velocity ``W`` of eq. 1 at the robots."""

    def velocity(self, time: float, positions: np.ndarray) -> np.ndarray:
        """Return ``W`` at each robot, ``(n_robots, 2)`` m/s, for ``(n_robots, 2)`` positions."""
        ...

    def advance(self, time: float, dt: float) -> None:
        """Step internal random state from ``time`` to ``time + dt`` (no-op if deterministic)."""
        ...

    def describe(self) -> dict[str, object]:
        """Return the drawn parameters as JSON-ready plain data."""
        ...


def _check_positions(positions: np.ndarray) -> np.ndarray:
    points = np.asarray(positions, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2:
        raise DisturbanceError(
            f"wind positions must have shape (n_robots, 2); got shape {points.shape}"
        )
    return points


def _uniform(vector: tuple[float, float], positions: np.ndarray) -> np.ndarray:
    points = _check_positions(positions)
    velocity = np.empty_like(points)
    velocity[:, 0] = vector[0]
    velocity[:, 1] = vector[1]
    return velocity


@dataclass(frozen=True)
class ConstantWind:
    """The same wind everywhere, always (``none``, ``constant``, ``random-constant``).

    Parameters
    ----------
    wx, wy : float
        Wind, m/s.
    details : mapping
        Extra JSON-ready entries for :meth:`describe` (the kind and how it was drawn).
    """

    wx: float
    wy: float
    details: Mapping[str, object] = field(default_factory=dict, compare=False)

    def velocity(self, time: float, positions: np.ndarray) -> np.ndarray:
        """Return ``(wx, wy)`` for every robot, ``(n_robots, 2)`` m/s."""
        return _uniform((self.wx, self.wy), positions)

    def advance(self, time: float, dt: float) -> None:
        """Do nothing: a constant wind has no state."""

    def describe(self) -> dict[str, object]:
        """Return ``{"kind": ..., "wx": ..., "wy": ..., **details}``."""
        return {"kind": "constant", **self.details, "wx": self.wx, "wy": self.wy}


@dataclass(frozen=True)
class ShearWind:
    """``W = (wx + rate (y - y0), wy)``: a linear shear of the x-wind across y.

    Parameters
    ----------
    rate : float
        ``dW_x / dy``, 1/s.
    wx, wy : float
        Wind on the line ``y = y0``, m/s.
    y0 : float
        Reference line, m.
    """

    rate: float
    wx: float = 0.0
    wy: float = 0.0
    y0: float = 0.0

    def velocity(self, time: float, positions: np.ndarray) -> np.ndarray:
        """Return the shear wind at each robot, ``(n_robots, 2)`` m/s."""
        points = _check_positions(positions)
        velocity = np.empty_like(points)
        velocity[:, 0] = self.wx + self.rate * (points[:, 1] - self.y0)
        velocity[:, 1] = self.wy
        return velocity

    def advance(self, time: float, dt: float) -> None:
        """Do nothing: the shear does not change in time."""

    def describe(self) -> dict[str, object]:
        """Return the shear's parameters."""
        return {"kind": "shear", "rate": self.rate, "wx": self.wx, "wy": self.wy, "y0": self.y0}


@dataclass(frozen=True)
class VortexWind:
    """A Lamb-Oseen vortex plus a uniform wind.

    Parameters
    ----------
    cx, cy : float
        Centre, m.
    strength : float
        Circulation ``Gamma``, m^2/s; positive turns counter-clockwise.
    core : float
        Core radius ``r_c`` > 0, m.
    wx, wy : float
        Uniform wind added everywhere, m/s.
    """

    cx: float
    cy: float
    strength: float
    core: float
    wx: float = 0.0
    wy: float = 0.0

    def velocity(self, time: float, positions: np.ndarray) -> np.ndarray:
        """Return ``W`` at each robot, ``(n_robots, 2)`` m/s.

        With ``(dx, dy)`` the offset from the centre and ``r^2 = dx^2 + dy^2``,
        ``W = (wx, wy) + Gamma / (2 pi r^2) (1 - exp(-r^2 / r_c^2)) (-dy, dx)``; the factor tends
        to ``Gamma / (2 pi r_c^2)`` at the centre.
        """
        points = _check_positions(positions)
        dx = points[:, 0] - self.cx
        dy = points[:, 1] - self.cy
        ratio = (dx * dx + dy * dy) / (self.core * self.core)
        # (1 - exp(-q)) / q, with its limit 1 at q = 0
        safe = np.where(ratio > 1e-12, ratio, 1.0)
        factor = np.where(ratio > 1e-12, -np.expm1(-safe) / safe, 1.0 - ratio / 2)
        scale = self.strength / (2 * math.pi * self.core * self.core) * factor
        velocity = np.empty_like(points)
        velocity[:, 0] = self.wx - scale * dy
        velocity[:, 1] = self.wy + scale * dx
        return velocity

    def advance(self, time: float, dt: float) -> None:
        """Do nothing: the vortex does not change in time."""

    def describe(self) -> dict[str, object]:
        """Return the vortex's parameters."""
        return {
            "kind": "vortex",
            "cx": self.cx,
            "cy": self.cy,
            "strength": self.strength,
            "core": self.core,
            "wx": self.wx,
            "wy": self.wy,
        }


class GustWind:
    """Ornstein-Uhlenbeck gusts around a mean wind, uniform in space.

    Each axis is an independent OU process with stationary standard deviation ``sigma`` and
    correlation time ``tau`` (autocorrelation ``exp(-|lag| / tau)``). The state starts at a draw
    of the stationary distribution, advances with the exact discretisation (module notes) and is
    held between calls to :meth:`advance`.

    Parameters
    ----------
    sigma : float
        Stationary standard deviation per axis, m/s, >= 0.
    tau : float
        Correlation time, s, > 0.
    wx, wy : float
        Mean wind, m/s.
    seed : int
        Seed of the process's own generator.
    """

    def __init__(self, *, sigma: float, tau: float, wx: float, wy: float, seed: int) -> None:
        self.sigma = float(sigma)
        self.tau = float(tau)
        self.mean = (float(wx), float(wy))
        self.seed = int(seed)
        self._rng = np.random.default_rng(self.seed)
        self._time = 0.0
        self._state = np.array(self.mean) + self.sigma * self._rng.standard_normal(2)

    @property
    def time(self) -> float:
        """The time the current state belongs to, s (starts at 0)."""
        return self._time

    def velocity(self, time: float, positions: np.ndarray) -> np.ndarray:
        """Return the current gust wind for every robot, ``(n_robots, 2)`` m/s."""
        return _uniform((self._state[0], self._state[1]), positions)

    def advance(self, time: float, dt: float) -> None:
        """Step the process from ``time`` to ``time + dt``.

        Raises
        ------
        DisturbanceError
            If ``time`` is not the end of the previous step (the process would skip or repeat
            time), or ``dt`` is negative or not finite.
        """
        if not math.isfinite(dt) or dt < 0:
            raise DisturbanceError(f"gust advance: dt must be finite and >= 0; got {dt}")
        if abs(time - self._time) > 1e-6:
            raise DisturbanceError(
                f"gust advance: time {time} does not continue the process at {self._time} "
                "(advance once per step, from the time the last step ended)"
            )
        decay = math.exp(-dt / self.tau)
        spread = self.sigma * math.sqrt(-math.expm1(-2 * dt / self.tau))
        mean = np.array(self.mean)
        self._state = mean + (self._state - mean) * decay + spread * self._rng.standard_normal(2)
        self._time = time + dt

    def describe(self) -> dict[str, object]:
        """Return the gust's parameters and seed (which fixes its whole sequence)."""
        return {
            "kind": "gust",
            "sigma": self.sigma,
            "tau": self.tau,
            "wx": self.mean[0],
            "wy": self.mean[1],
            "seed": self.seed,
        }

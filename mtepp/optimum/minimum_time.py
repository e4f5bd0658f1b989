"""The closed-form minimum time of one robot under a constant wind (no energy term).

Each axis is a double integrator in the ground frame with a bounded acceleration, so the
minimum time is bang-bang with one switch (:func:`minimum_time_closed_form`). It is the lower
bound on every robot's arrival time that :func:`mtepp.optimum.reference.solve_reference` uses for
its initial guesses, and an analytic answer the tests hold the numerical optimum to.
"""

from __future__ import annotations

import math

import numpy as np

from mtepp.optimum.result import ReferenceError

__all__ = ["minimum_time_closed_form"]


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

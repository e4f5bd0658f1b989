r"""The stop barrier of the team learner: room to avoid a neighbour that stops responding.

The pair term (:mod:`mtepp.irl.pair_term`) predicts a pair's closest approach at constant
velocities and shares the avoidance between the two robots, so a robot may pass close behind a
neighbour that is crossing its path (the prediction says it will be gone), and a robot at its
goal leaves the swerving to the other (:func:`mtepp.irl.pair_term.responsibility`). A
neighbour that stops responding breaks both: one that holds its place (``--fault
stop:mode=hold``) is suddenly on the path a few seconds ahead, where bounded inputs may no
longer keep ``r_s``; one that coasts (``mode=drift``) does not swerve for the parked robot it
drifts into. The stop barrier, off by default (``TeamConfig.stop_barrier``, ``mtepp run
--stop-barrier``), covers the two.

**Room to brake.** For each robot ``i`` and each neighbour ``j`` within the pair term's range it
takes the hypothesis that ``j`` stands at its present position from now on, and asks the wall
barrier's question (:func:`mtepp.irl.obstacle_term.wall_values`) of that point: with
``d = |L_i - L_j|``, ``h = d - D`` (``D = r_s + margin`` plus the radii), ``n`` the unit vector
from ``j`` to ``i``, ``c = -n . g_i`` the speed of ``i`` towards the point and ``m`` the miss
distance of the ray ``L_i + g_i t`` past it, the excess closing speed is

.. math::

    s_{ij} = G_{ij}\, \big(c - c_{max}(h)\big)_+, \qquad
    G_{ij} = S\Big(\frac{a_{sw} / a_{max} - \sigma_0}{\sigma_f}\Big), \qquad
    a_{sw} = \frac{2 (D - m)_+}{t_c^2}, \quad t_c = \frac{c\, d}{|g_i|^2},

``c_max`` the stopping profile (:func:`mtepp.irl.obstacle_term.stopping_speed`, deceleration
``braking`` times the robot's own ``a_max``), ``a_sw`` the sideways acceleration that would open
the ray's miss distance to ``D`` by the time ``t_c`` it reaches the point's abeam, and ``S`` the
smoothstep: where a swerve alone would still do (``a_sw`` below ``sigma_0 a_max``) the barrier
does not brake, so it leaves alone robots passing wide or far off. Where ``s_ij > 0`` the part
of the robot's argument of ``phi`` towards ``j`` is removed in proportion
``min(1, s_ij / hold_speed)``, the rest of the argument too in proportion
``clip((s_ij - hold_speed) / (brake_only_above - hold_speed), 0, 1)`` (``phi`` saturates axis
by axis, so the own value's pull across ``n`` would otherwise leave little input along it), and
the push ``K s_ij n`` (times ``1/2 R^-1 B``) is added. Each robot keeps its own room: the
hypothesis is that the other no longer acts. Parked robots are left alone.

**Evading** (``evade``): a robot that the yield rule exempts (near or at its goal, share
``< 1``) takes the pair's urgency term in full (share 1), so a parked robot steps aside from a
neighbour that coasts or drifts into it; the yield rule's sharing is unchanged for the barrier.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mtepp.errors import check_flags
from mtepp.geometry import row_norms
from mtepp.irl.obstacle_term import stopping_speed
from mtepp.irl.pair_term import PairTermError, _smooth
from mtepp.irl.scaling import at_safety_distance, check_reference

__all__ = ["StopBarrier", "apply_stop_barrier", "stop_excess"]


@dataclass(frozen=True)
class StopBarrier:
    """Settings of the stop barrier (module docstring).

    Parameters
    ----------
    price : float
        ``K``: the push along ``n`` per m/s of excess closing speed (as the wall barrier's).
    margin : float
        Metres added to ``r_s`` (and the radii) for ``D``. Scaled with ``r_s``.
    braking : float
        ``a_b / a_max`` in ``(0, 1]``: the deceleration the stopping profile assumes.
    reaction_time : float
        ``t_b``, seconds (the profile's slope at ``D``).
    swerve : float
        ``sigma_0``: the barrier brakes only where the swerve that would clear the point needs
        more than this fraction of ``a_max`` ...
    swerve_fade : float
        ... fully ``sigma_f`` above it.
    evade : bool
        A robot the yield rule leaves still takes the pair's urgency term in full.
    brake_only_above : float
        m/s of excess at which the argument across ``n`` is removed too (braking first).
        ``inf``: never.
    hold_speed : float
        m/s of excess at which the argument's component towards the neighbour is removed in
        full (in proportion below).
    reference_safety_distance : float or None
        The ``r_s`` at which ``margin`` is given (``None``: as written).
    """

    price: float = 5.0
    margin: float = 3.0
    braking: float = 1.0
    reaction_time: float = 0.5
    swerve: float = 0.5
    swerve_fade: float = 0.5
    evade: bool = True
    brake_only_above: float = 3.0
    hold_speed: float = 0.5
    reference_safety_distance: float | None = 30.0

    def __post_init__(self) -> None:
        check_flags(self, PairTermError)
        for name in ("price", "margin", "swerve"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise PairTermError(f"StopBarrier.{name} must be a number >= 0; got {value}")
        if not (np.isfinite(self.braking) and 0 < self.braking <= 1):
            raise PairTermError(f"StopBarrier.braking must be in (0, 1]; got {self.braking}")
        for name in ("reaction_time", "hold_speed", "swerve_fade"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise PairTermError(f"StopBarrier.{name} must be a positive number; got {value}")
        if not (self.brake_only_above > self.hold_speed):
            raise PairTermError(
                f"StopBarrier.brake_only_above must be above hold_speed ({self.hold_speed} m/s; "
                f"inf: never); got {self.brake_only_above}"
            )
        check_reference("StopBarrier", self.reference_safety_distance, PairTermError)

    def at_safety_distance(self, safety_distance: float) -> StopBarrier:
        """The settings with ``margin`` in metres for ``r_s``."""
        return at_safety_distance(self, safety_distance, ("margin",), PairTermError)


def stop_excess(
    positions: np.ndarray,
    ground_velocities: np.ndarray,
    pairs: np.ndarray,
    edge: np.ndarray,
    acceleration: np.ndarray,
    barrier: StopBarrier,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The excess closing speeds ``s`` of both robots of every pair (module docstring).

    Parameters
    ----------
    positions, ground_velocities : (n_robots, 2) arrays
    pairs : (n_pairs, 2) int array
    edge : (n_pairs,) array
        ``D = r_s + margin + radius_i + radius_j``, m.
    acceleration : (n_robots,) array
        Each robot's ``a_max``, m/s^2.
    barrier : StopBarrier
        Lengths in metres (:meth:`StopBarrier.at_safety_distance`).

    Returns
    -------
    rows : (2 n_pairs,) int array
        The robot each excess is of (``i`` of every pair, then ``j``).
    excess : (2 n_pairs,) array
        m/s.
    normal : (2 n_pairs, 2) array
        Unit vectors from the neighbour to the robot.
    """
    i, j = pairs[:, 0], pairs[:, 1]
    p = positions[i] - positions[j]
    dist = np.maximum(row_norms(p), 1e-9)
    n = p / dist[:, None]
    rows = np.concatenate([i, j])
    normal = np.concatenate([n, -n])
    g = ground_velocities[rows]
    d = np.concatenate([dist, dist])
    d_edge = np.concatenate([edge, edge])
    closing = -np.sum(normal * g, axis=1)
    speed2 = np.sum(g * g, axis=1)
    # the ray's miss distance past the point, d sin(angle between g and the line of sight),
    # and the time to its closest point: the sideways acceleration that would open it to D
    miss = d * np.sqrt(np.maximum(1 - closing**2 / np.maximum(speed2, 1e-12), 0.0))
    t_close = np.maximum(closing, 0.0) * d / np.maximum(speed2, 1e-12)
    a_max = acceleration[rows]
    swerve = 2 * np.maximum(d_edge - miss, 0.0) / np.maximum(t_close, 1e-9) ** 2 / a_max
    gate = _smooth((swerve - barrier.swerve) / barrier.swerve_fade)
    limit, _ = stopping_speed(d - d_edge, barrier.braking * a_max, barrier.reaction_time)
    excess = np.where(closing > 0, gate * np.maximum(closing - limit, 0.0), 0.0)
    return rows, excess, normal


def apply_stop_barrier(
    arguments: np.ndarray,
    positions: np.ndarray,
    ground_velocities: np.ndarray,
    pairs: np.ndarray,
    edge: np.ndarray,
    acceleration: np.ndarray,
    barrier: StopBarrier,
    *,
    parked: np.ndarray,
    input_gain: np.ndarray,
    input_weight: np.ndarray,
) -> np.ndarray:
    """The argument of ``phi`` with the stop barrier applied, ``(n_robots, 2)``."""
    arguments = np.asarray(arguments, dtype=float)
    if len(pairs) == 0 or barrier.price == 0:
        return arguments
    rows, excess, normal = stop_excess(
        positions, ground_velocities, pairs, edge, acceleration, barrier
    )
    act = (excess > 0) & ~parked[rows]
    if not np.any(act):
        return arguments
    rows, excess, normal = rows[act], excess[act], normal[act]
    out = arguments.copy()
    weight = np.minimum(excess / barrier.hold_speed, 1.0)
    along = np.sum(out[rows] * normal, axis=1)
    into = np.minimum(along, 0.0)
    removal = np.zeros_like(out)
    np.add.at(removal, rows, (weight * into)[:, None] * normal)
    if np.isfinite(barrier.brake_only_above):
        # far above the profile, braking first: phi saturates axis by axis, so a large
        # argument across n (the own value's pull) would leave little input along n
        across = out[rows] - along[:, None] * normal
        strong = np.clip(
            (excess - barrier.hold_speed)
            / max(barrier.brake_only_above - barrier.hold_speed, 1e-9),
            0.0,
            1.0,
        )
        np.add.at(removal, rows, strong[:, None] * across)
    push = np.zeros_like(out)
    np.add.at(push, rows, (barrier.price * excess)[:, None] * normal)
    return out - removal + 0.5 * push * input_gain / input_weight

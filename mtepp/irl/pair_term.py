"""The pairwise conflict value of the team learner: ``V_ij`` and its gradient.

The team value (:mod:`mtepp.irl.team`) is decomposed as

.. math::

    V(X) = \\sum_i w_i^T \\psi(z_i) + \\sum_{i<j} V_{ij}(X),

with ``w_i^T psi(z_i)`` each robot's learned time-energy value in its ground frame
``z_i = (L_i - L_if, V_i + w_hat_i)`` (:mod:`mtepp.irl.controller`, eqs. 16-20) and ``V_ij`` a
pairwise term that carries the collision part of eq. 4. The policy of eq. 15 reads only
``dV/dV_i``, so the pair term is built from the *relative ground velocity* ``q = g_i - g_j`` and
the offset ``p = L_i - L_j``. Under constant relative velocity the closest approach is at

.. math::

    t^* = -\\frac{p \\cdot q}{|q|^2 + \\epsilon^2}, \\qquad
    d^2 = |p|^2 - (|q|^2 + \\epsilon^2) \\max(t^*, 0)^2

(``d`` is ``d_cpa`` while the pair closes, the current distance once it opens), and

.. math::

    V_{ij} = K\\, \\Gamma_{ij}\\, G_{ij}\\, \\Big(1 - \\frac{d^2}{R^2}\\Big)_+^3
             \\big(1 - \\chi\\, \\sigma e^{(1 - \\sigma^2)/2}\\big), \\qquad
    \\sigma = \\frac{p \\times q}{|p|\\, v_s},

a smooth compact barrier of the predicted miss distance (``R = r_s + margin`` plus the radii)
tilted by the relative velocity across the line of centres ``q_perp = p x q / |p|``: the tilt is
odd in ``q_perp`` (positive when both robots keep right), so a head-on pair (``q_perp = 0``) gets a
push to the right and the symmetry of identical policies is broken, and it returns to 1 for pairs
crossing fast, which keep the full barrier. ``G_ij`` is 1 while the pair closes, fades over
``fade`` seconds after the closest approach, and fades out with *distance* (``range``; a gate in
``t*`` would reward delaying the conflict). It also holds the *horizon*: only conflicts whose
closest approach is less than ``horizon`` seconds ahead are priced, through the weight
``S((horizon - t*) / horizon_fade)`` held fixed in the gradient (as a value it would reward
delaying the conflict too). A constant-velocity prediction half a minute ahead is mostly wrong
(robots turn, brake for their goals, swerve for others), and pricing it sent robots on wide
early detours and waits for conflicts that never came. With ``stop_at_goals`` (the default) the
miss distance is that of robots that stop at their goals (:func:`stopping_approach`), for stops
at most ``stop_within`` seconds ahead (:func:`trusted_stop_times`), and a neighbour that will
stand at its goal is not pushed past on the side the mover's goal line does not take
(:func:`standing_side_weights`), by the barrier nor, where that line clears the neighbour and
the far side is still in reach, by the urgency term below (:func:`far_side_reach`).
``Gamma_ij = tanh((|e_i|^2 + |e_j|^2) / goal_gate^2)`` switches the term off when both robots are
home (eq. 11's weights, with a width). ``K`` is the price of a conflict (a setting, like the
paper's ``beta``; ``docs/learner.md`` says why it is not learned). The gradient
``dV_ij/dg_i = -dV_ij/dg_j`` (analytic, the horizon's weight held fixed) enters eq. 15 next to
the robot's own value gradient, shared by :func:`responsibility` (a robot at its goal
keeps still), so each robot of a conflicting pair swerves by an input that grows with the time
left to the conflict (cheap early corrections).

A second pair term prices *urgency*, what the soft barrier cannot: its gradient in ``q`` vanishes
as ``t* -> 0`` (the miss distance no longer depends on the velocity), so robots squeezed between
neighbours, or caught late, drift inside ``r_s``. With ``D = r_s + urgency_margin`` (plus radii),
the deficit ``Delta = (D - d)_+`` and the time ``t_in`` until the pair would enter the disc of
radius ``D`` (0 once inside),

.. math::

    r_{ij} = \\frac{a_{req}}{a_{max}} = \\frac{2\\,\\Delta}{a_{max}\\,(t_{in} + t_r)^2}, \\qquad
    V^u_{ij} = K_u\\, \\Gamma_{ij}\\, f(r_{ij}), \\quad f(r) = r^2 \\ (r \\le 1),\\ 2r - 1
    \\ (r > 1),

the sideways relative acceleration the pair needs to open the miss distance to ``D`` in time, over
the acceleration it has (``a_max = U_M b_i + U_M b_j``), ``t_r`` a reaction time. Its gradient
swerves *and* brakes (``t_in`` grows when the pair closes more slowly) harder the later the
conflict is caught, which the bounded soft barrier cannot. It is timed by the entry ``t_in``, not
by ``t*``: at a fixed sideways speed ``t*`` grows with the closing speed, so ``1/t*^2`` rewarded
closing, and two robots caught inside ``D`` side by side pulled each other along (in one run of
the eight-robot swap they fled 400 m together). Like ``K``, ``K_u`` is a setting
(``docs/learner.md``, part 2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mtepp.errors import check_flags
from mtepp.geometry import row_norms
from mtepp.irl.scaling import at_safety_distance, check_reference

__all__ = [
    "SCALED_LENGTHS",
    "SCALED_PRICES",
    "PairTerm",
    "PairTermError",
    "conflict_geometry",
    "crossing_shares",
    "far_side_reach",
    "pair_values",
    "responsibility",
    "standing_side_weights",
    "stop_times",
    "stopping_approach",
    "trusted_stop_times",
]


class PairTermError(ValueError):
    """A pair-term or team setting is out of range."""


SCALED_LENGTHS = (
    "margin",
    "goal_gate",
    "yield_gate",
    "near_margin",
    "urgency_margin",
    "static_margin",
    "standing_side",
    "urgency_stop_clear",
)
"""The :class:`PairTerm` lengths that :meth:`PairTerm.at_safety_distance` scales with ``r_s``
(``range`` and ``range_fade`` are look-ahead distances, set by how fast robots close and brake,
and are not scaled)."""

SCALED_PRICES = ("price", "near_price")
"""The barrier weights it scales by the same factor: the gradient of ``K (1 - d^2/R^2)^3`` in
the velocity is about ``6 K t* (1 - d^2/R^2)^2 d / R^2``, ``K / R`` times a function of ``d / R``
and ``t*``, so with ``K`` in proportion to ``R`` a conflict the same fraction of ``R`` deep and as
many seconds away asks for the same swerve at every ``r_s`` (with ``K`` fixed, a smaller disc
asks for larger inputs, from far-away pairs too)."""


_SIDE_FADE = 0.1
"""Over how much of ``c`` (:attr:`PairTerm.side_from_goals`) the preference turns over."""


def _smoothstep(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``S(x) = 3x^2 - 2x^3`` on ``[0, 1]`` (0 below, 1 above) and ``S'(x)``."""
    c = np.clip(x, 0.0, 1.0)
    return c * c * (3 - 2 * c), np.where((x > 0) & (x < 1), 6 * c * (1 - c), 0.0)


def _smooth(x: np.ndarray) -> np.ndarray:
    """:func:`_smoothstep`'s value alone (the same numbers), for weights held fixed in the
    gradient.
    """
    c = np.clip(x, 0.0, 1.0)
    return c * c * (3 - 2 * c)


@dataclass(frozen=True)
class PairTerm:
    """Settings of the pairwise conflict value ``V_ij`` (module docstring).

    Parameters
    ----------
    price : float
        ``K``, the value of a head-on conflict; 0 disables the pair term (robots then ignore
        each other: the per-robot learner alone).
    margin : float
        Metres added to ``r_s`` (and the radii) for the barrier's outer edge ``R``.
    bias : float
        ``chi`` in ``[0, 1)``: the barrier is scaled by ``1 - chi s exp((1 - s^2) / 2)`` with
        ``s = q_perp / side_speed``: odd in ``q_perp``, so a head-on pair gets a push to the
        right, largest (``1 - chi``) at ``q_perp = side_speed`` and back to 1 for pairs already
        crossing fast (the full barrier then still acts); 0 keeps a symmetric barrier
        (head-on pairs then rely on noise to separate).
    side_speed : float
        m/s scale of the side preference.
    range : float
        Metres (centre to centre) beyond which the pair term is off.
    range_fade : float
        Metres over which it fades in inside ``range``.
    fade : float
        Seconds after the closest approach (``t* < 0``) over which the gate fades out.
    goal_gate : float
        Metres: ``Gamma_ij = tanh((|e_i|^2 + |e_j|^2) / goal_gate^2)``.
    near_price : float
        Weight of a second, short-range barrier on the distance predicted ``near_lookahead``
        seconds ahead, ``(1 - |p + q tau|^2 / (r_s + near_margin)^2)_+^3`` (its gradient brakes
        the approach along the line of centres); 0 disables it.
    near_lookahead, near_margin : float
        ``tau`` in seconds and the metres added to ``r_s`` for that barrier.
    urgency_price : float
        Weight ``K_u`` of the urgency term ``K_u Gamma (a_req / a_max)^2`` (:func:`pair_values`):
        the relative acceleration the pair needs to open its predicted miss distance to
        ``r_s + urgency_margin`` before it would enter that disc, over the one it has (module
        docstring; ``f`` is ``r^2`` up to 1, its tangent beyond); 0 disables it.
    urgency_margin : float
        Metres added to ``r_s`` (and the radii) for the urgency term's disc.
    reaction_time : float
        Seconds added to the entry time ``t_in`` (``a_req = 2 deficit / (t_in + reaction)^2``),
        so that the term stays finite once the pair is inside the disc.
    yield_gate : float
        Metres: a robot this close to its goal leaves the swerving to the other
        (:func:`responsibility`); 0 shares equally.
    speed_floor : float
        ``epsilon`` (m/s) regularising ``t*`` and ``s`` when the relative velocity vanishes.
    detour_speed : bool
        Read each robot's own speed preference on the heading the pair term holds
        (:meth:`mtepp.irl.input_law.InputLaw.detour_speed`): the barrier of the miss distance
        only turns the velocity, and the own value, unaware of the detour, otherwise brakes a
        robot held off its goal direction to ``|g_des| cos(theta)`` (a robot crawling around a
        parked neighbour). False restores the plain sum of the two arguments.
    detour_heading : float
        How far off its goal direction a robot may head and still keep its speed on a detour:
        the rule acts in proportion to ``clip((cos(theta) + h) / (1 + h), 0, 1)``, ``theta``
        the angle between the robot's ground velocity and its goal direction. ``0``: only
        while heading towards the goal (``cos(theta) > 0``); ``0.5``: up to 120 degrees off,
        which covers circling a parked neighbour whose tangent is across the goal direction.
    reference_safety_distance : float or None
        The ``r_s`` (metres) at which the lengths (``SCALED_LENGTHS``: ``margin``,
        ``goal_gate``, ``yield_gate``, ``near_margin``, ``urgency_margin``, ``static_margin``,
        ``standing_side``, ``urgency_stop_clear``) are given. A
        scenario with safety distance ``r_s`` uses each of them times
        ``r_s / reference_safety_distance`` (:meth:`at_safety_distance`), and so are the
        barrier weights ``price`` and ``near_price`` (``SCALED_PRICES``: the swerve the barrier
        asks for at a given time to the conflict then stays the same); ``range`` and
        ``range_fade`` (look-ahead distances) are used as written. The defaults were designed
        at the paper's ``r_s = 30`` m, where the factor is exactly 1. ``None``: every setting
        is used as written at every ``r_s`` (absolute metres, the printed form).
    plan_around : bool
        A moving robot whose straight path passes within ``r_s + static_margin`` (plus the
        radii) of a parked neighbour or an obstacle of the map reads its own value on the
        heading of the shortest path around them instead of on its goal direction
        (:mod:`mtepp.irl.plan_around`); without it the barrier and the own value can cancel in
        front of a parked robot and the robot crawls (``generated_n5_s110``). False: the goal
        direction always.
    static_margin : float
        Metres added to ``r_s`` (and the radii) for what does not move: in place of ``margin``
        for a pair with a parked robot (the barrier's outer edge ``R`` of that pair), and the
        clearance the plan keeps from parked robots and obstacles. A parked robot holds its
        goal, so there is no motion to predict and the wide ``margin`` of a pair of movers is
        not needed; with it two parked robots closer than ``2 (r_s + margin)`` wall off the gap
        between them. Scaled with ``r_s`` like the other lengths (``SCALED_LENGTHS``).
    plan_progress : float
        m/s: a robot whose straight path a parked robot blocks (an obstacle of the map: at
        once) takes the planned heading once its progress
        towards its goal, ``-e . g / |e|``, falls below this (it is stuck: the barrier and its
        own value cancel), and keeps it until its straight path is clear (the leave condition
        of a Bug planner). A robot that gets round by the barrier alone keeps its own way.
        ``inf``: every blocked robot takes the plan at once; ``0``: only a robot that stops or
        backs away.
    stop_at_goals : bool
        The barrier's miss distance predicts each robot moving at its ground velocity only
        until it would be at its goal at its present progress towards it (:func:`stop_times`),
        and standing there after (:func:`stopping_approach`), instead of moving on for ever: a
        robot that will stop short of a neighbour's path no longer looks like a crossing
        conflict, and one that will stop *on* it does. The urgency term keeps the
        constant-velocity prediction. False: constant velocity for both.
    stop_within : float
        Seconds: with ``stop_at_goals``, a stop is predicted only for a robot that will be at
        its goal within this time at its present progress (a stop further ahead is as
        unreliable as the straight line: the robot has neighbours to swerve for first). Beyond
        it the stop time is stretched to infinity over ``fade`` seconds
        (:func:`trusted_stop_times`), so that the prediction turns continuously into the
        constant-velocity one. ``inf``: every stop time as it is.
    standing_side : float
        Metres; with ``stop_at_goals``, 0 turns it off. A neighbour that will stand at its
        goal by the closest approach is passed on the side the mover's straight line to its
        own goal passes it: where the mover's velocity ray passes that goal on the other side
        (the mover is still turning back from a swerve), the barrier does not push the ray
        further that way, against the own value (:func:`standing_side_weights`); the
        suppression fades in over this many metres of the goal line's offset from the
        standing robot, so it is off where the goal line passes close to it (the side is
        unclear) and the barrier is as before.
    standing_side_urgency : bool
        With ``standing_side``: the urgency term's push on the mover to the side its goal line
        does not take is dropped too, where that line clears the neighbour's urgency disc
        (``r_s + urgency_margin``, the suppression fading in over the next ``standing_side``
        metres of the offset: a goal line that passes inside the disc asks for a detour either
        way, and the side the mover is on is kept) and where the mover alone can still open
        the miss distance on the far side (:func:`far_side_reach`). Otherwise the urgency,
        priced on the constant-velocity miss vector, brakes a mover whose ray passes a
        standing robot on the wrong side and pushes it round that side against its own value,
        and it stalls or goes the long way round (``generated_n3_s101``,
        ``generated_n7_s112``). False: the urgency
        term pushes to the side of the present miss vector for every pair.
    urgency_stop_clear : float
        Metres; with ``stop_at_goals``, 0 turns it off. The urgency term keeps the
        constant-velocity prediction, so it prices crossings that a robot about to stop at
        its goal will never make (``generated_n2_s400``: a robot braked for 20 s in a head
        wind for a neighbour whose goal is 53 m from its line). Where one of the pair will
        stand at its goal by the stopping approach's closest point (the trusted stops of
        ``stop_within``) and that approach clears the urgency disc, the urgency term is
        faded out over this many metres of the clearance: a weight ``1 - s S((d_stop - D) /
        w)``, ``s`` how far the earlier-stopping robot stands by then, held fixed in the
        gradient like the horizon.
    horizon : float
        Seconds: the barrier prices a conflict only if its closest approach is at most this
        far ahead (``t*``, or the time of the stopping approach with ``stop_at_goals``), faded
        in over ``horizon_fade`` seconds below it; a weight, held fixed in the gradient (as a
        value it would reward delaying the conflict beyond the horizon). ``inf``: no horizon.
    horizon_fade : float
        Seconds over which the horizon fades the barrier in.
    side_for_movers : bool
        The side preference (``bias``) only for pairs that will both still be moving at their
        closest approach: it is there to break the symmetry of two robots running the same
        policy head-on, and a robot that will have stopped at its goal by then
        (:func:`stop_times`; by more than ``fade`` seconds) is an obstacle to pass on its
        nearer side, not a partner to agree a side with. A weight ``1 - S((t* - tau)/fade)``
        on ``chi`` (``tau`` the earlier stop time of the two), held fixed in the gradient like
        the horizon. False: the preference for every pair.
    side_from_goals : float
        The side preference points the way the goals say where they say it clearly: a pair
        whose line of centres ``p = L_i - L_j`` must turn clockwise to reach the goals' offset
        ``L_if - L_jf`` the short way, by enough (``c = p x (L_if - L_jf) / (|p| |L_if - L_jf|)
        < -w``, ``w`` this threshold in ``[0, 1)``), prefers passing that way, keep left,
        instead of keep right (a sign ``1 - 2 S((-w - c) / 0.1)`` on ``chi``, held fixed in the
        gradient); elsewhere, and where the offset is nearly opposite the line of centres (a
        swap), keep right as before. 0: keep right for every pair.
    give_way : float
        The crossing rule of the sea, in ``[0, 1)``: of two moving robots on crossing courses,
        the one that has the other on its right gives way and the other stands on; the
        stand-on robot's weight in the shares of :func:`responsibility` is multiplied by
        ``1 - give_way s`` (:func:`crossing_shares`; ``s`` in ``[0, 1]`` how clearly the pair
        is crossing that way, faded out below 1 m/s), so the give-way robot swerves for both.
        0: off (the shares of the yield rule alone).
    """

    price: float = 18.0
    margin: float = 24.0
    bias: float = 0.5
    side_speed: float = 1.5
    range: float = 250.0
    range_fade: float = 50.0
    fade: float = 2.0
    goal_gate: float = 5.0
    yield_gate: float = 40.0
    near_price: float = 0.0
    near_lookahead: float = 3.0
    near_margin: float = 6.0
    urgency_price: float = 150.0
    urgency_margin: float = 4.0
    reaction_time: float = 0.5
    speed_floor: float = 0.2
    detour_speed: bool = True
    detour_heading: float = 0.0
    reference_safety_distance: float | None = 30.0
    plan_around: bool = True
    static_margin: float = 12.0
    plan_progress: float = 0.5
    stop_at_goals: bool = True
    stop_within: float = 6.0
    standing_side: float = 10.0
    standing_side_urgency: bool = True
    urgency_stop_clear: float = 5.0
    horizon: float = 20.0
    horizon_fade: float = 10.0
    side_for_movers: bool = True
    side_from_goals: float = 0.6
    give_way: float = 0.0

    def __post_init__(self) -> None:
        check_flags(self, PairTermError)
        if not 0 <= self.bias < 1:
            raise PairTermError(f"PairTerm.bias must be in [0, 1); got {self.bias}")
        for name in (
            "price",
            "margin",
            "yield_gate",
            "near_price",
            "near_margin",
            "urgency_price",
            "urgency_margin",
            "detour_heading",
            "static_margin",
            "side_from_goals",
            "standing_side",
            "urgency_stop_clear",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise PairTermError(f"PairTerm.{name} must be a number >= 0; got {value}")
        for name in (
            "range",
            "range_fade",
            "fade",
            "near_lookahead",
            "goal_gate",
            "speed_floor",
            "side_speed",
            "horizon_fade",
            "reaction_time",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise PairTermError(f"PairTerm.{name} must be a positive number; got {value}")
        if not (0 <= self.give_way < 1):
            raise PairTermError(
                f"PairTerm.give_way must be in [0, 1) (0: off); got {self.give_way}"
            )
        if not (0 <= self.side_from_goals < 1):
            raise PairTermError(
                f"PairTerm.side_from_goals must be in [0, 1) (0: off); got {self.side_from_goals}"
            )
        if not (self.plan_progress >= 0):  # inf allowed: every blocked robot plans at once
            raise PairTermError(
                f"PairTerm.plan_progress must be a number >= 0; got {self.plan_progress} "
                "(m/s, or inf: every blocked robot plans at once)"
            )
        if not (self.stop_within > 0):  # inf allowed: every stop time as it is
            raise PairTermError(
                "PairTerm.stop_within must be a positive number of seconds or inf; "
                f"got {self.stop_within}"
            )
        if not (self.horizon > 0):  # inf allowed: no horizon
            raise PairTermError(
                f"PairTerm.horizon must be a positive number of seconds or inf; got {self.horizon}"
            )
        check_reference("PairTerm", self.reference_safety_distance, PairTermError)

    def at_safety_distance(self, safety_distance: float) -> PairTerm:
        """The term with its lengths in metres for a problem with safety distance ``r_s``.

        Each of ``SCALED_LENGTHS`` and ``SCALED_PRICES`` is multiplied by
        ``r_s / reference_safety_distance`` (exactly 1, so every setting unchanged, when
        ``r_s`` equals the reference); ``range`` and ``range_fade`` are kept. The result has
        ``reference_safety_distance=None`` (absolute lengths); a term that already has it is
        returned as is.

        Parameters
        ----------
        safety_distance : float
            ``r_s``, metres.

        Returns
        -------
        PairTerm
        """
        names = SCALED_PRICES + SCALED_LENGTHS
        return at_safety_distance(self, safety_distance, names, PairTermError)


def conflict_geometry(
    offsets: np.ndarray, relative_velocities: np.ndarray, speed_floor: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Predicted closest approach under constant relative ground velocity, with ``q``-gradients.

    .. math::

        t^* = -\\frac{p \\cdot q}{|q|^2 + \\epsilon^2}, \\qquad
        d^2 = |p|^2 - (|q|^2 + \\epsilon^2)\\,\\max(t^*, 0)^2, \\qquad
        q_\\perp = \\frac{p \\times q}{|p|}

    ``d`` is the miss distance ``d_cpa`` while the pair closes (``t* > 0``) and the current
    distance once it opens; ``q_perp`` is the relative velocity across the line of centres,
    positive when each robot keeps the other on its left (both keep right).

    Parameters
    ----------
    offsets : (n, 2) array
        ``p = L_i - L_j``.
    relative_velocities : (n, 2) array
        ``q = g_i - g_j`` (over ground).
    speed_floor : float
        ``epsilon``, m/s.

    Returns
    -------
    t_star, d2, q_perp : (n,) arrays
    dt_dq, dd2_dq, dqp_dq : (n, 2) arrays
    """
    p, q = offsets, relative_velocities
    n2 = np.sum(q * q, axis=1) + speed_floor**2
    pq = np.sum(p * q, axis=1)
    t_star = -pq / n2
    dt_dq = -p / n2[:, None] + (2 * pq / n2**2)[:, None] * q
    closing = t_star > 0
    t_c = np.where(closing, t_star, 0.0)
    d2 = np.sum(p * p, axis=1) - n2 * t_c**2
    dd2_dq = -(2 * t_c**2)[:, None] * q - (2 * n2 * t_c)[:, None] * dt_dq
    norm = np.maximum(row_norms(p), 1e-9)
    q_perp = (p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]) / norm
    dqp_dq = np.stack([-p[:, 1], p[:, 0]], axis=1) / norm[:, None]
    return t_star, np.maximum(d2, 0.0), q_perp, dt_dq, dd2_dq, dqp_dq


def stop_times(errors: np.ndarray, ground_velocities: np.ndarray, speed_floor: float) -> np.ndarray:
    """When each robot will be at its goal at its present progress towards it.

    ``tau_i = |e_i|^2 / max(-e_i * g_i, eps |e_i|)`` (``*`` the dot product): ``|e_i| / |g_i|``
    for a robot heading straight at its goal, ``|e_i| / eps`` (in effect never) for one drifting
    across or away from it, 0 at its goal.

    Parameters
    ----------
    errors, ground_velocities : (n, 2) arrays
        ``e_i = L_i - L_if`` and ``g_i``.
    speed_floor : float
        ``epsilon``, m/s.

    Returns
    -------
    (n,) array
        Seconds.
    """
    dist = row_norms(errors)
    toward = -np.sum(errors * ground_velocities, axis=1)
    return dist**2 / np.maximum(np.maximum(toward, speed_floor * dist), 1e-12)


_NEVER = 1e7
"""Seconds: a stop time this long is no stop within any horizon (:func:`trusted_stop_times`)."""


def trusted_stop_times(stop_times: np.ndarray, within: float, fade: float) -> np.ndarray:
    """Stop times trusted up to ``within`` seconds (``PairTerm.stop_within``).

    ``tau`` where ``tau <= within``; beyond, ``tau / S(1 - (tau - within) / fade)``, which grows
    to infinity (capped at ``_NEVER``) as ``tau`` reaches ``within + fade``: continuous in
    ``tau``, and a stop that far ahead leaves :func:`stopping_approach` the constant-velocity
    approach. ``within = inf`` returns the stop times unchanged.

    Parameters
    ----------
    stop_times : (n,) array
        ``tau`` (:func:`stop_times`), s.
    within, fade : float
        Seconds.

    Returns
    -------
    (n,) array
    """
    if not np.isfinite(within):
        return stop_times
    trust = _smooth(1 - np.maximum(stop_times - within, 0.0) / fade)
    finite = trust * _NEVER > stop_times
    return np.where(finite, stop_times / np.where(finite, trust, 1.0), _NEVER)


def standing_side_weights(
    positions: np.ndarray,
    ground_velocities: np.ndarray,
    goals: np.ndarray,
    movers: np.ndarray,
    standing: np.ndarray,
    width: float,
    clear: np.ndarray | float = 0.0,
) -> np.ndarray:
    """Weight on the barrier's push of each mover away from a neighbour that will stand at its
    goal (``PairTerm.standing_side``): ``1 - S((|o| - clear) / width)`` where the mover's
    velocity ray and its straight line to its goal pass the neighbour's goal on opposite sides
    and that goal is ahead on the line, 1 elsewhere; ``o`` is the line's signed offset from the
    neighbour's goal. Held fixed in the gradient, like the horizon.

    Parameters
    ----------
    positions, ground_velocities, goals : (n_robots, 2) arrays
    movers, standing : (n,) int arrays
        The robot pushed, and the neighbour it passes, of each pair.
    width : float
        Metres of ``|o|`` over which the suppression fades in.
    clear : float or (n,) array
        Metres of ``|o|`` below which there is no suppression (0 for the barrier; the urgency
        disc's radius for the urgency term, ``PairTerm.standing_side_urgency``).

    Returns
    -------
    (n,) array
        In ``[0, 1]``.
    """
    side = _standing_side(positions, ground_velocities, goals, movers, standing)
    return _side_weight(side, clear, width)


def _side_weight(
    side: tuple[np.ndarray, np.ndarray], clear: np.ndarray | float, width: float
) -> np.ndarray:
    """:func:`standing_side_weights` from the geometry of :func:`_standing_side`."""
    opposite, offset = side
    return 1 - opposite * _smooth((offset - clear) / width)


def _standing_side(
    positions: np.ndarray,
    ground_velocities: np.ndarray,
    goals: np.ndarray,
    movers: np.ndarray,
    standing: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`standing_side_weights`' geometry: whether the ray and the goal line pass the
    neighbour's goal on opposite sides (that goal ahead on the line), and ``|o|``.
    """
    here = positions[movers]
    to = goals[standing] - here
    line = goals[movers] - here
    ray = ground_velocities[movers]
    ray_side = ray[:, 0] * to[:, 1] - ray[:, 1] * to[:, 0]
    offset = (line[:, 0] * to[:, 1] - line[:, 1] * to[:, 0]) / np.maximum(row_norms(line), 1e-9)
    ahead = np.sum(line * to, axis=1) > 0
    return ahead & (np.sign(ray_side) * np.sign(offset) < 0), np.abs(offset)


def far_side_reach(
    inner: np.ndarray, miss: np.ndarray, acceleration: np.ndarray, entry_time: np.ndarray
) -> np.ndarray:
    """Whether a mover alone can still pass a standing neighbour on its far side (a weight).

    The weight (``PairTerm.standing_side_urgency``) is ``1 - S((r_far - 1/2) / (1/2))`` with

    .. math::

        r_{far} = \\frac{2\\,(D + d)}{(a_{max}/2)\\,(t_{in} + t_r)^2},

    the urgency term's ratio for opening the miss distance ``d`` through zero to ``D`` on the
    other side, with half the pair's acceleration (the neighbour stands): 1 while that needs at
    most half of what the mover has, 0 from all of it on. Held fixed in the gradient.

    Parameters
    ----------
    inner : (n,) array
        ``D = r_s + urgency_margin`` plus the radii, metres.
    miss : (n,) array
        ``d``, the constant-velocity miss distance, metres.
    acceleration : (n,) array
        ``a_max`` of the pair, m/s^2.
    entry_time : (n,) array
        ``t_in + t_r``, seconds (``t_r`` alone once the pair is inside the disc or opening).

    Returns
    -------
    (n,) array
        In ``[0, 1]``.
    """
    ratio = 2 * (inner + miss) / (0.5 * acceleration * entry_time**2)
    return 1 - _smooth((ratio - 0.5) / 0.5)


def stopping_approach(
    offsets: np.ndarray,
    velocities_i: np.ndarray,
    velocities_j: np.ndarray,
    tau_i: np.ndarray,
    tau_j: np.ndarray,
    speed_floor: float,
    fade: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Closest approach of two robots that each move at their ground velocity until their stop
    time and stand still after (``PairTerm.stop_at_goals``), with its gradients.

    The offset ``r(t) = p + g_i min(t, tau_i) - g_j min(t, tau_j)`` is piecewise linear: with
    relative velocity ``q = g_i - g_j`` until the first stop ``tau_a``, the velocity of the one
    still moving until the second ``tau_b``, constant after. ``d^2 = min_t |r(t)|^2`` over
    ``t >= 0`` (the minimum of each piece in closed form), and, the stop times held fixed, by the
    envelope theorem

    .. math::

        \\frac{\\partial d^2}{\\partial g_i} = 2 \\min(t_m, \\tau_i)\\, r(t_m), \\qquad
        \\frac{\\partial d^2}{\\partial g_j} = -2 \\min(t_m, \\tau_j)\\, r(t_m),

    ``t_m`` the time of the closest approach. A robot that will stand at its goal by then
    cannot change the approach (it stops at its goal whatever its velocity; the stopping point
    ``L_i + g_i tau_i`` moves with ``g_i`` only in the model): its gradient is faded out,
    times ``S(1 - (t_m - tau_i)_+ / fade)``, and the robot still moving at the closest
    approach swerves for both (the exact gradient where ``t_m <= tau_i``).

    Parameters
    ----------
    offsets : (n, 2) array
        ``p = L_i - L_j``.
    velocities_i, velocities_j : (n, 2) arrays
        ``g_i`` and ``g_j``.
    tau_i, tau_j : (n,) arrays
        Stop times (:func:`stop_times`), s.
    speed_floor : float
        ``epsilon`` (m/s) regularising the closest-approach times.
    fade : float
        Seconds after its stop over which a robot's gradient fades out.

    Returns
    -------
    d2 : (n,) array
    dd2_dgi, dd2_dgj : (n, 2) arrays
    t_m : (n,) array
    moving_i, moving_j : (n,) arrays
        The fade of each robot's gradient, 1 while it still moves at ``t_m``.
    """
    p, gi, gj = offsets, velocities_i, velocities_j
    eps2 = speed_floor**2
    tau_a = np.minimum(tau_i, tau_j)
    tau_b = np.maximum(tau_i, tau_j)
    q = gi - gj
    t_a = np.clip(-np.sum(p * q, axis=1) / (np.sum(q * q, axis=1) + eps2), 0.0, tau_a)
    r_a = p + q * t_a[:, None]
    # after the first stop only the other moves: g_i if j stopped first, else -g_j
    v_b = np.where((tau_i > tau_j)[:, None], gi, -gj)
    start = p + q * tau_a[:, None]
    s = np.clip(
        -np.sum(start * v_b, axis=1) / (np.sum(v_b * v_b, axis=1) + eps2), 0.0, tau_b - tau_a
    )
    r_b = start + v_b * s[:, None]
    d2_a, d2_b = np.sum(r_a * r_a, axis=1), np.sum(r_b * r_b, axis=1)
    later = d2_b < d2_a
    t_m = np.where(later, tau_a + s, t_a)
    r_m = np.where(later[:, None], r_b, r_a)
    moving_i = _smooth(1 - np.maximum(t_m - tau_i, 0.0) / fade)
    moving_j = _smooth(1 - np.maximum(t_m - tau_j, 0.0) / fade)
    dd2_dgi = (2 * np.minimum(t_m, tau_i) * moving_i)[:, None] * r_m
    dd2_dgj = (-2 * np.minimum(t_m, tau_j) * moving_j)[:, None] * r_m
    return np.where(later, d2_b, d2_a), dd2_dgi, dd2_dgj, t_m, moving_i, moving_j


def pair_values(
    positions: np.ndarray,
    ground_velocities: np.ndarray,
    goals: np.ndarray,
    pairs: np.ndarray,
    outer_distance: np.ndarray,
    term: PairTerm,
    *,
    acceleration: np.ndarray,
    margins: np.ndarray | None = None,
    split: bool = False,
) -> tuple[np.ndarray, ...]:
    """``V_ij`` and ``dV_ij/dq`` for every pair (module docstring).

    Parameters
    ----------
    positions, ground_velocities, goals : (n_robots, 2) arrays
    pairs : (n_pairs, 2) int array
        ``(i, j)`` with ``i < j`` (``TeamProblem.pairs``).
    outer_distance : (n_pairs,) array
        ``R = r_s + margin + radius_i + radius_j``, centre to centre.
    term : PairTerm
    acceleration : (n_pairs,) array
        ``a_max``, m/s^2: the relative acceleration the pair has in any direction
        (``U_M b_i + U_M b_j``, the box bound's smaller side), for the urgency term.
    margins : (n_pairs,) array or None
        The margin each pair's ``outer_distance`` includes (``None``: ``term.margin`` for
        every pair; the input law uses ``term.static_margin`` for pairs with a parked robot),
        so that the near and urgency discs stay ``r_s`` plus their own margins.

    split : bool
        Return ``dV_ij/dg_i`` and ``dV_ij/dg_j`` separately (required with
        ``term.stop_at_goals``, whose barrier is not a function of ``q`` alone).

    Returns
    -------
    values : (n_pairs,) array
    dv_dq : (n_pairs, 2) array
        ``dV_ij/dq``: ``dV_ij/dg_i = dv_dq`` and ``dV_ij/dg_j = -dv_dq``. With ``split``, two
        arrays ``dV_ij/dg_i`` and ``dV_ij/dg_j`` instead.
    """
    if term.stop_at_goals and not split:
        raise PairTermError(
            "pair_values: PairTerm.stop_at_goals gives each robot of a pair its own gradient; "
            "call it with split=True"
        )
    i, j = pairs[:, 0], pairs[:, 1]
    margin = term.margin if margins is None else margins
    p = positions[i] - positions[j]
    g = ground_velocities
    q = g[i] - g[j]
    t_star, d2, q_perp, dt_dq, dd2_dq, dqp_dq = conflict_geometry(p, q, term.speed_floor)
    d2_urgency = d2  # the urgency term keeps the constant-velocity prediction
    if term.stop_at_goals or term.side_for_movers:
        tau = stop_times(positions - goals, g, term.speed_floor)
    if term.stop_at_goals:
        tau_stop = trusted_stop_times(tau, term.stop_within, term.fade)
        d2, dd2_dgi, dd2_dgj, t_meet, moving_i, moving_j = stopping_approach(
            p, g[i], g[j], tau_stop[i], tau_stop[j], term.speed_floor, term.fade
        )
        d2_stop = d2
        if term.standing_side > 0:
            # no push to the side of a standing neighbour the mover's goal line does not pass
            width = term.standing_side
            side_i = _standing_side(positions, g, goals, i, j)  # (opposite, |offset|)
            side_j = _standing_side(positions, g, goals, j, i)
            wrong_i = 1 - _side_weight(side_i, 0.0, width)
            wrong_j = 1 - _side_weight(side_j, 0.0, width)
            dd2_dgi = (1 - (1 - moving_j) * wrong_i)[:, None] * dd2_dgi
            dd2_dgj = (1 - (1 - moving_i) * wrong_j)[:, None] * dd2_dgj
    urgent_side = term.stop_at_goals and term.standing_side > 0 and term.standing_side_urgency
    barrier_edge = outer_distance
    if term.stop_at_goals:
        # an approach after one of the two has stopped is with a robot standing at its goal:
        # the static margin's disc (PairTerm.static_margin), as for a parked robot
        stopped = 1 - np.minimum(moving_i, moving_j)
        barrier_edge = outer_distance - stopped * (margin - term.static_margin)
    x = d2 / barrier_edge**2
    inside = x < 1
    base = np.where(inside, 1 - x, 0.0)
    b = base**3
    db_dd2 = np.where(inside, -3 * base**2 / barrier_edge**2, 0.0)
    sv = q_perp / term.side_speed
    bump = np.exp(0.5 * (1 - sv * sv))
    chi = term.bias
    if term.side_for_movers:
        # no side to agree with a robot that will stand at its goal by the closest approach: a
        # weight on chi (held fixed in the gradient, like the horizon's)
        stopped = _smooth((np.maximum(t_star, 0.0) - np.minimum(tau[i], tau[j])) / term.fade)
        chi = term.bias * (1 - stopped)
    if term.side_from_goals > 0:
        # the side that turns the line of centres towards the goals' offset the short way
        # (sign of p x (L_if - L_jf)); keep right where that is unclear (a swap): a sign on chi
        ends = goals[i] - goals[j]
        cross = (p[:, 0] * ends[:, 1] - p[:, 1] * ends[:, 0]) / np.maximum(
            row_norms(p) * row_norms(ends), 1e-9
        )
        threshold = term.side_from_goals
        other = _smooth((-threshold - cross) / _SIDE_FADE)
        chi = chi * (1 - 2 * other)
    tilt = 1 - chi * sv * bump  # odd in q_perp, peak chi at q_perp = side_speed, -> 1 beyond
    dtilt = -chi * (1 - sv * sv) * bump / term.side_speed
    on, d_on = _smoothstep((t_star + term.fade) / term.fade)
    # the range gate reads distance, not t*: a gate in t* would reward delaying the conflict
    far = _smooth((term.range - row_norms(p)) / term.range_fade)
    gate = on * far
    d_gate = d_on * far / term.fade
    if np.isfinite(term.horizon):
        # the horizon: a weight on conflicts further ahead, not a value (held fixed in the
        # gradient: as a value it would reward delaying the conflict beyond it)
        ahead = t_meet if term.stop_at_goals else np.maximum(t_star, 0.0)
        soon = _smooth((term.horizon - ahead) / term.horizon_fade)
        gate, d_gate = gate * soon, d_gate * soon
    err = np.sum((positions - goals) ** 2, axis=1)
    gamma = np.tanh((err[i] + err[j]) / term.goal_gate**2)
    scale = term.price * gamma
    values = scale * gate * b * tilt
    common = scale[:, None] * (
        (d_gate * b * tilt)[:, None] * dt_dq + (gate * b * dtilt)[:, None] * dqp_dq
    )
    if term.stop_at_goals:
        barrier = (scale * gate * db_dd2 * tilt)[:, None]
        # the tilt and the gate, functions of q, fade out too for a robot standing by then
        dv_i = moving_i[:, None] * common + barrier * dd2_dgi
        dv_j = -moving_j[:, None] * common + barrier * dd2_dgj
    else:
        dv_dq = scale[:, None] * (
            (d_gate * b * tilt)[:, None] * dt_dq
            + (gate * db_dd2 * tilt)[:, None] * dd2_dq
            + (gate * b * dtilt)[:, None] * dqp_dq
        )
    extra = np.zeros_like(p)  # the near and urgency terms, functions of q alone
    if term.near_price > 0:
        # short-lookahead barrier: the distance predicted near_lookahead seconds ahead
        tau = term.near_lookahead
        ahead = p + q * tau
        near = (outer_distance - margin + term.near_margin) ** 2
        y = np.sum(ahead * ahead, axis=1) / near
        inside_n = y < 1
        base_n = np.where(inside_n, 1 - y, 0.0)
        values = values + term.near_price * gamma * base_n**3
        extra = extra + (term.near_price * gamma * np.where(inside_n, -3 * base_n**2 / near, 0.0))[
            :, None
        ] * (2 * tau * ahead)
    if term.urgency_price > 0:
        # urgency: r = a_req / a_max, a_req = 2 deficit / (t_in + reaction)^2: the relative
        # acceleration across the line of sight that opens the miss distance to `inner` before the
        # pair would enter that disc (t_in; 0 once inside). Timing by the entry, not by t*: t*
        # grows with the closing speed at a fixed sideways speed, so 1/t*^2 would reward closing
        inner = outer_distance - margin + term.urgency_margin
        d2 = d2_urgency
        d = np.sqrt(d2)
        deficit = np.maximum(inner - d, 0.0)
        closing = t_star > 0
        n2 = np.sum(q * q, axis=1) + term.speed_floor**2
        chord = np.sqrt(np.maximum(inner**2 - d2, 0.0))
        t_in = t_star - chord / np.sqrt(n2)
        ahead = closing & (deficit > 0) & (t_in > 0)
        safe_chord = np.where(ahead, chord, 1.0)
        dtin_dq = np.where(
            ahead[:, None],
            dt_dq
            + dd2_dq / (2 * safe_chord * np.sqrt(n2))[:, None]
            + (safe_chord / n2**1.5)[:, None] * q,
            0.0,
        )
        t_eff = np.where(ahead, t_in, 0.0) + term.reaction_time
        r = 2 * deficit / (acceleration * t_eff**2)
        dd_dq = np.where(
            (deficit > 0)[:, None] & (d > 1e-9)[:, None],
            dd2_dq / (2 * np.maximum(d, 1e-9))[:, None],
            0.0,
        )
        dr_dq = (
            -(2 / (acceleration * t_eff**2))[:, None] * dd_dq - (2 * r / t_eff)[:, None] * dtin_dq
        )
        weight = term.urgency_price * gamma * far
        if term.stop_at_goals and term.urgency_stop_clear > 0:
            # a crossing that a stop at a goal removes: the stopping approach, with one of the
            # pair standing by then, clears the disc (a weight, held fixed in the gradient)
            stood = 1 - np.minimum(moving_i, moving_j)
            clear = _smooth((np.sqrt(d2_stop) - inner) / term.urgency_stop_clear)
            weight = weight * (1 - stood * clear)
        # r^2 up to r = 1 (infeasible), then its tangent 2r - 1: C1 and bounded in slope
        values = values + weight * np.where(r < 1, r**2, 2 * r - 1)
        push = (weight * 2 * np.minimum(r, 1.0))[:, None] * dr_dq
        if urgent_side:
            # no urgent push past a standing neighbour on the side the goal line does not take,
            # where that line clears the disc and the far side is in reach
            reach = far_side_reach(inner, d, acceleration, t_eff)
            away_i = 1 - _side_weight(side_i, inner, width)
            away_j = 1 - _side_weight(side_j, inner, width)
            dv_i = dv_i + (1 - (1 - moving_j) * away_i * reach)[:, None] * push
            dv_j = dv_j - (1 - (1 - moving_i) * away_j * reach)[:, None] * push
        else:
            extra = extra + push
    if term.stop_at_goals:
        return values, dv_i + extra, dv_j - extra
    dv_dq = dv_dq + extra
    return (values, dv_dq, -dv_dq) if split else (values, dv_dq)


def responsibility(
    errors: np.ndarray, pairs: np.ndarray, yield_gate: float
) -> tuple[np.ndarray, np.ndarray]:
    """How the pair gradient is shared: ``2 a_i / (a_i + a_j)`` with ``a_i = tanh(|e_i|^2 /
    yield_gate^2)`` (a priority rule: a robot at its goal keeps still, the other swerves for
    both). ``yield_gate = 0`` gives equal shares (1, 1), the gradient of ``V_ij`` itself.

    Parameters
    ----------
    errors : (n_robots, 2) array
        ``e_i = L_i - L_if``.
    pairs : (n_pairs, 2) int array
    yield_gate : float
        Metres.

    Returns
    -------
    share_i, share_j : (n_pairs,) arrays
    """
    if yield_gate == 0:
        ones = np.ones(len(pairs))
        return ones, ones
    a = np.tanh(np.sum(errors**2, axis=1) / yield_gate**2) + 1e-6
    ai, aj = a[pairs[:, 0]], a[pairs[:, 1]]
    return 2 * ai / (ai + aj), 2 * aj / (ai + aj)


def crossing_shares(
    positions: np.ndarray,
    ground_velocities: np.ndarray,
    pairs: np.ndarray,
    share_i: np.ndarray,
    share_j: np.ndarray,
    give_way: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The shares of :func:`responsibility` with the stand-on robot of a crossing relieved
    (:attr:`PairTerm.give_way`).

    ``b_i = (g_i x (L_j - L_i)) / (|g_i| |L_j - L_i|)``, the sine of the bearing of ``j`` off
    ``i``'s heading (positive: on its left). ``i`` stands on to the degree
    ``s_i = (b_i)_+ (-b_j)_+ min(|g_i|, 1) min(|g_j|, 1)`` (``j`` on its left, ``i`` on ``j``'s
    right, both moving); the shares become ``2 a_i / (a_i + a_j)`` with
    ``a_i = share_i (1 - give_way s_i)``, so that they still sum to 2.

    Parameters
    ----------
    positions, ground_velocities : (n_robots, 2) arrays
    pairs : (n_pairs, 2) int array
    share_i, share_j : (n_pairs,) arrays
    give_way : float
        In ``[0, 1)``.

    Returns
    -------
    share_i, share_j : (n_pairs,) arrays
    """
    i, j = pairs[:, 0], pairs[:, 1]
    d = positions[j] - positions[i]
    gi, gj = ground_velocities[i], ground_velocities[j]
    dist = np.maximum(row_norms(d), 1e-9)
    speed_i, speed_j = row_norms(gi), row_norms(gj)
    left_i = (gi[:, 0] * d[:, 1] - gi[:, 1] * d[:, 0]) / (np.maximum(speed_i, 1e-9) * dist)
    left_j = (gj[:, 1] * d[:, 0] - gj[:, 0] * d[:, 1]) / (np.maximum(speed_j, 1e-9) * dist)
    moving = np.minimum(speed_i, 1.0) * np.minimum(speed_j, 1.0)
    stand_i = np.maximum(left_i, 0.0) * np.maximum(-left_j, 0.0) * moving
    stand_j = np.maximum(left_j, 0.0) * np.maximum(-left_i, 0.0) * moving
    a_i = share_i * (1 - give_way * stand_i)
    a_j = share_j * (1 - give_way * stand_j)
    total = a_i + a_j
    return 2 * a_i / total, 2 * a_j / total

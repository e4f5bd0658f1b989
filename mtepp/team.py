"""Multi-robot IRL: per-robot learned values plus pairwise conflict values (issue 4).

The team value is decomposed as

.. math::

    V(X) = \\sum_i w_i^T \\psi(z_i) + \\sum_{i<j} V_{ij}(X),

with ``w_i^T psi(z_i)`` each robot's learned time-energy value in its ground frame
``z_i = (L_i - L_if, V_i + w_hat_i)`` (:mod:`mtepp.irl`, eqs. 16-20) and ``V_ij`` a pairwise term
that carries the collision part of eq. 4. The policy of eq. 15 reads only ``dV/dV_i``, so the pair
term is built from the *relative ground velocity* ``q = g_i - g_j`` and the offset
``p = L_i - L_j``. Under constant relative velocity the closest approach is at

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
``t*`` would reward delaying the conflict). ``Gamma_ij = tanh((|e_i|^2 + |e_j|^2) / goal_gate^2)``
switches the term off when both robots are home (eq. 11's weights, with a width). ``K`` is the
price of a conflict (a setting, like the paper's ``beta``; ``docs/learner.md``, part 2, says
why it is not learned). The gradient ``dV_ij/dg_i = -dV_ij/dg_j`` (analytic) enters eq. 15
next to the robot's own value gradient, shared by :func:`responsibility` (a robot at its goal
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

The per-robot values keep learning off-policy (eq. 19 with the correction term), the pair
term's deviation from each robot's own policy being part of the behaviour input.
"""

from __future__ import annotations

import time as wallclock
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from mtepp.cost import RunningCost, saturation
from mtepp.irl import IRLConfig, IRLController
from mtepp.problem import TeamProblem

__all__ = [
    "PairTerm",
    "PairTermError",
    "SafetyFilter",
    "TeamConfig",
    "TeamIRLController",
    "conflict_geometry",
    "pair_values",
    "responsibility",
]

TimeAccounting = Literal["per-robot", "team"]


class PairTermError(ValueError):
    """A pair-term or team setting is out of range."""


def _smoothstep(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``S(x) = 3x^2 - 2x^3`` on ``[0, 1]`` (0 below, 1 above) and ``S'(x)``."""
    c = np.clip(x, 0.0, 1.0)
    return c * c * (3 - 2 * c), np.where((x > 0) & (x < 1), 6 * c * (1 - c), 0.0)


@dataclass(frozen=True)
class PairTerm:
    """Settings of the pairwise conflict value ``V_ij`` (module docstring).

    Parameters
    ----------
    price : float
        ``K``, the value of a head-on conflict; 0 disables the pair term (robots then ignore
        each other, the per-robot design of issue 3).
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
        ``r_s + urgency_margin`` before the closest approach, over the one it has; 0 disables it.
    urgency_margin : float
        Metres added to ``r_s`` (and the radii) for the urgency term's miss distance.
    reaction_time : float
        Seconds added to ``t*`` in the urgency term (``a_req = 2 deficit / (t* + reaction)^2``),
        so that it stays finite at the closest approach.
    yield_gate : float
        Metres: a robot this close to its goal leaves the swerving to the other
        (:func:`responsibility`); 0 shares equally.
    speed_floor : float
        ``epsilon`` (m/s) regularising ``t*`` and ``s`` when the relative velocity vanishes.
    """

    price: float = 18.0
    margin: float = 24.0
    bias: float = 0.5
    side_speed: float = 1.5
    range: float = 250.0
    range_fade: float = 50.0
    fade: float = 2.0
    goal_gate: float = 5.0
    yield_gate: float = 20.0
    near_price: float = 0.0
    near_lookahead: float = 3.0
    near_margin: float = 6.0
    urgency_price: float = 150.0
    urgency_margin: float = 4.0
    reaction_time: float = 0.5
    speed_floor: float = 0.2

    def __post_init__(self) -> None:
        if not 0 <= self.bias < 1:
            raise PairTermError(f"PairTerm.bias must be in [0, 1); got {self.bias}")
        for name in ("price", "margin", "yield_gate", "near_price", "near_margin",
                     "urgency_price", "urgency_margin"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise PairTermError(f"PairTerm.{name} must be a number >= 0; got {value}")
        for name in ("range", "range_fade", "fade", "near_lookahead", "goal_gate", "speed_floor",
                     "side_speed", "reaction_time"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise PairTermError(f"PairTerm.{name} must be a positive number; got {value}")


def conflict_geometry(offsets: np.ndarray, relative_velocities: np.ndarray, speed_floor: float
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                 np.ndarray]:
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
    norm = np.maximum(np.linalg.norm(p, axis=1), 1e-9)
    q_perp = (p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]) / norm
    dqp_dq = np.stack([-p[:, 1], p[:, 0]], axis=1) / norm[:, None]
    return t_star, np.maximum(d2, 0.0), q_perp, dt_dq, dd2_dq, dqp_dq


def pair_values(positions: np.ndarray, ground_velocities: np.ndarray, goals: np.ndarray,
                pairs: np.ndarray, outer_distance: np.ndarray, term: PairTerm, *,
                acceleration: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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

    Returns
    -------
    values : (n_pairs,) array
    dv_dq : (n_pairs, 2) array
        ``dV_ij/dq``: ``dV_ij/dg_i = dv_dq`` and ``dV_ij/dg_j = -dv_dq``.
    """
    i, j = pairs[:, 0], pairs[:, 1]
    p = positions[i] - positions[j]
    q = ground_velocities[i] - ground_velocities[j]
    t_star, d2, q_perp, dt_dq, dd2_dq, dqp_dq = conflict_geometry(p, q, term.speed_floor)
    x = d2 / outer_distance**2
    inside = x < 1
    base = np.where(inside, 1 - x, 0.0)
    b = base**3
    db_dd2 = np.where(inside, -3 * base**2 / outer_distance**2, 0.0)
    sv = q_perp / term.side_speed
    bump = np.exp(0.5 * (1 - sv * sv))
    tilt = 1 - term.bias * sv * bump  # odd in q_perp, peak chi at q_perp = side_speed, -> 1 beyond
    dtilt = -term.bias * (1 - sv * sv) * bump / term.side_speed
    on, d_on = _smoothstep((t_star + term.fade) / term.fade)
    # the range gate reads distance, not t*: a gate in t* would reward delaying the conflict
    far, _ = _smoothstep((term.range - np.linalg.norm(p, axis=1)) / term.range_fade)
    gate = on * far
    d_gate = d_on * far / term.fade
    err = np.sum((positions - goals) ** 2, axis=1)
    gamma = np.tanh((err[i] + err[j]) / term.goal_gate**2)
    scale = term.price * gamma
    values = scale * gate * b * tilt
    dv_dq = scale[:, None] * (
        (d_gate * b * tilt)[:, None] * dt_dq
        + (gate * db_dd2 * tilt)[:, None] * dd2_dq
        + (gate * b * dtilt)[:, None] * dqp_dq
    )
    if term.near_price > 0:
        # short-lookahead barrier: the distance predicted near_lookahead seconds ahead
        tau = term.near_lookahead
        ahead = p + q * tau
        near = (outer_distance - term.margin + term.near_margin) ** 2
        y = np.sum(ahead * ahead, axis=1) / near
        inside_n = y < 1
        base_n = np.where(inside_n, 1 - y, 0.0)
        values = values + term.near_price * gamma * base_n**3
        dv_dq = dv_dq + (term.near_price * gamma * np.where(inside_n, -3 * base_n**2 / near, 0.0)
                         )[:, None] * (2 * tau * ahead)
    if term.urgency_price > 0:
        # urgency: r = a_req / a_max, a_req = 2 deficit / (t_in + reaction)^2: the relative
        # acceleration across the line of sight that opens the miss distance to `inner` before the
        # pair would enter that disc (t_in; 0 once inside). Timing by the entry, not by t*: t*
        # grows with the closing speed at a fixed sideways speed, so 1/t*^2 would reward closing
        inner = outer_distance - term.margin + term.urgency_margin
        d = np.sqrt(d2)
        deficit = np.maximum(inner - d, 0.0)
        closing = t_star > 0
        n2 = np.sum(q * q, axis=1) + term.speed_floor**2
        chord = np.sqrt(np.maximum(inner**2 - d2, 0.0))
        t_in = t_star - chord / np.sqrt(n2)
        ahead = closing & (deficit > 0) & (t_in > 0)
        safe_chord = np.where(ahead, chord, 1.0)
        dtin_dq = np.where(ahead[:, None],
                           dt_dq + dd2_dq / (2 * safe_chord * np.sqrt(n2))[:, None]
                           + (safe_chord / n2**1.5)[:, None] * q, 0.0)
        t_eff = np.where(ahead, t_in, 0.0) + term.reaction_time
        r = 2 * deficit / (acceleration * t_eff**2)
        dd_dq = np.where((deficit > 0)[:, None] & (d > 1e-9)[:, None],
                         dd2_dq / (2 * np.maximum(d, 1e-9))[:, None], 0.0)
        dr_dq = (-(2 / (acceleration * t_eff**2))[:, None] * dd_dq
                 - (2 * r / t_eff)[:, None] * dtin_dq)
        weight = term.urgency_price * gamma * far
        # r^2 up to r = 1 (infeasible), then its tangent 2r - 1: C1 and bounded in slope
        values = values + weight * np.where(r < 1, r**2, 2 * r - 1)
        dv_dq = dv_dq + (weight * 2 * np.minimum(r, 1.0))[:, None] * dr_dq
    return values, dv_dq


def responsibility(errors: np.ndarray, pairs: np.ndarray, yield_gate: float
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


@dataclass(frozen=True)
class SafetyFilter:
    """The explicit, reported safety layer (``--safety-filter``): not part of the learned policy.

    For each pair closer than ``r_s + trigger`` (surfaces) and closing, the component of each
    robot's input along the line of centres is raised so that the closing speed decays before
    ``r_s`` is reached (a discrete CBF ``d_dot >= -gain (d - r_s)`` shared equally), then the
    input is clipped to ``U_M``. The number of periods it changed an input is reported.

    Parameters
    ----------
    trigger : float
        Metres beyond ``r_s`` where the filter starts acting.
    gain : float
        ``1/s`` of the barrier ``d_dot >= -gain (d - r_s)``.
    """

    trigger: float = 10.0
    gain: float = 0.5

    def __post_init__(self) -> None:
        for name in ("trigger", "gain"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise PairTermError(f"SafetyFilter.{name} must be a positive number; got {value}")

    def apply(self, inputs: np.ndarray, positions: np.ndarray, ground_velocities: np.ndarray,
              problem: TeamProblem, period: float) -> tuple[np.ndarray, bool]:
        """Filtered inputs ``(n_robots, 2)`` and whether any input changed."""
        u = inputs.copy()
        changed = False
        gain = problem.input_gain
        for i, j in problem.pairs:
            offset = positions[i] - positions[j]
            centre = float(np.linalg.norm(offset))
            if centre == 0:
                continue
            n = offset / centre
            gap = centre - problem.robot_radius[i] - problem.robot_radius[j]
            margin = gap - problem.safety_distance
            if margin > self.trigger:
                continue
            rate = float(np.dot(ground_velocities[i] - ground_velocities[j], n))
            # next-period rate after the inputs: rate + period * n.(B_i u_i - B_j u_j)
            accel = float(np.dot(gain[i] * u[i] - gain[j] * u[j], n))
            need = (-self.gain * max(margin, 0.0) - rate) / period - accel
            if need > 0:
                u[i] = u[i] + 0.5 * need * n / gain[i]
                u[j] = u[j] - 0.5 * need * n / gain[j]
                changed = True
        return np.clip(u, -problem.input_bound, problem.input_bound), changed


@dataclass(frozen=True)
class TeamConfig:
    """Settings of :class:`TeamIRLController` beyond the per-robot learner's.

    Parameters
    ----------
    pair : PairTerm
        The pairwise conflict value.
    time_accounting : {"per-robot", "team"}
        Which time cost the learner optimises. ``"per-robot"``: each robot pays
        ``rho tanh(|e_i|^2 / w^2)`` (``sum_i T_i``). ``"team"``: eq. 4 as printed,
        ``rho tanh(sum_i |e_i|^2)`` (``max_i T_i``); decomposed by sharing ``rho`` among the robots
        (see :class:`TeamIRLController`).
    safety_filter : SafetyFilter or None
        The explicit safety layer; ``None`` (default) runs the learned policy alone.
    per_robot_acceptance : bool
        Online refits are accepted robot by robot (default) instead of all-or-nothing.
    """

    pair: PairTerm = PairTerm()
    time_accounting: TimeAccounting = "per-robot"
    safety_filter: SafetyFilter | None = None
    per_robot_acceptance: bool = True

    def __post_init__(self) -> None:
        if self.time_accounting not in ("per-robot", "team"):
            raise PairTermError(
                f"time_accounting must be 'per-robot' or 'team'; got {self.time_accounting!r}"
            )


class TeamIRLController(IRLController):
    """The IRL planner for a team: per-robot learned values plus pairwise conflict values.

    Implements :class:`mtepp.interface.Controller`. Everything the per-robot learner does
    (online or episodic, :class:`mtepp.irl.IRLConfig`) is unchanged; the inputs of eq. 15 add the
    pair-term gradients (:func:`pair_values`), and an optional :class:`SafetyFilter` (explicit,
    counted in :meth:`summary`) filters them.

    Parameters
    ----------
    config : IRLConfig, optional
        The per-robot learner's settings.
    team : TeamConfig, optional
    """

    name = "irl"

    def __init__(self, config: IRLConfig | None = None, *, team: TeamConfig | None = None,
                 **overrides: object) -> None:
        super().__init__(config, **overrides)
        self.team = team or TeamConfig()

    def reset(self, problem: TeamProblem, *, rng: np.random.Generator | int | None = None,
              simulator=None) -> None:
        """Start an episode; in ``episodic`` mode learn from ``simulator`` first."""
        pairs = problem.pairs
        self._pairs = pairs
        self._outer = (problem.safety_distance + self.team.pair.margin
                       + problem.robot_radius[pairs[:, 0]] + problem.robot_radius[pairs[:, 1]])
        # the acceleration each robot has in any direction (the box bound's smaller side)
        reach = np.min(problem.input_bound * problem.input_gain, axis=1)
        self._acceleration = reach[pairs[:, 0]] + reach[pairs[:, 1]]
        self.filter_periods = 0
        self.pair_active_periods = 0
        self.problem = problem
        self.time_shares = np.ones(problem.n_robots)
        self.team_time: float | None = None
        team = problem.n_robots > 1 and self.team.time_accounting == "team"
        # online: the shares wait for the first wind estimate (third observation); episodic
        # learning starts at once, so its shares come from the geometry alone (wind unknown)
        self._pending_shares = team and self.config.mode == "online"
        if team and self.config.mode == "episodic":
            self._set_shares(problem.starts - problem.goals, np.zeros_like(problem.starts),
                             rebuild=False)
        super().reset(problem, rng=rng, simulator=simulator)
        self.filter_periods = 0
        self.pair_active_periods = 0
        if problem.n_robots > 1 and self.team.time_accounting == "team":
            self.running_cost = RunningCost.from_problem(problem, time_cost="team",
                                                         goal_width=self.config.goal_width)

    def _set_shares(self, errors: np.ndarray, ground: np.ndarray, *, rebuild: bool = True
                    ) -> None:
        """Split ``rho`` so that the robots' predicted arrival times agree (team accounting).

        For the team cost ``rho max_i T_i + sum_i E_i`` the optimum has every robot arrive at
        the common ``T`` and, by the envelope theorem, ``rho = sum_i lambda_i`` with
        ``lambda_i = -dE_i/dT``. With the basis's time-to-go quartic (:mod:`mtepp.basis`) as
        the model of each robot, ``lambda_i(T) = c_E (4|g_i|^2 T^2 + kappa e_i.g_i T +
        36|e_i|^2) / T^4``; ``T`` solves ``sum_i lambda_i(T) = rho`` (bisection). Each robot
        then learns with time weight ``lambda_i`` (``time_shares = lambda_i / rho``).
        """
        problem = self.problem
        c_e = float(np.mean(problem.input_weight / problem.input_gain**2))
        kappa = self.config.cross_coefficient

        def lam(t: float) -> np.ndarray:
            quad = (4 * np.sum(ground**2, axis=1) * t**2
                    + kappa * np.sum(errors * ground, axis=1) * t
                    + 36 * np.sum(errors**2, axis=1))
            return np.maximum(c_e * quad / t**4, 1e-3 * problem.rho)

        lo, hi = 1e-2, 1e4
        for _ in range(200):
            mid = np.sqrt(lo * hi)
            lo, hi = (mid, hi) if lam(mid).sum() > problem.rho else (lo, mid)
        shares = lam(hi) / problem.rho
        self.time_shares = shares / shares.sum()
        self.team_time = float(hi)
        if rebuild:
            self._apply_shares()

    def _apply_shares(self) -> None:
        if not hasattr(self, "robots"):
            return
        for robot, share in zip(self.robots, self.time_shares):
            robot.basis = replace(robot.basis, rho=float(self.problem.rho * share))

    def act(self, observation):  # noqa: D102 - see IRLController.act
        estimate = self.estimator.estimate
        if (self._pending_shares and self._prev_obs is not None and estimate is not None
                and np.any(estimate)):
            self._set_shares(observation.positions - self.problem.goals,
                             observation.velocities + estimate)
            self._pending_shares = False
        return super().act(observation)

    def _state_cost(self, robot, cost0: float, cost1: float, states: np.ndarray,
                    inputs: np.ndarray) -> float:
        own = super()._state_cost(robot, cost0, cost1, states, inputs)
        return own * float(self.time_shares[robot.index]) if len(self.robots) > 1 else own

    def _fit_passes(self, robot, result) -> bool:
        """The base controller's online check for one robot's fit (mirrors
        :meth:`mtepp.irl.IRLController._online_fit`): finite, eq.-19 residual below
        ``max_residual``, and locally stable once the robot's time to go is below
        ``stability_horizon``."""
        cfg = self.config
        ok = bool(np.all(np.isfinite(result.weights)) and result.residual <= cfg.max_residual)
        horizon = getattr(cfg, "stability_horizon", None)
        if ok and horizon is not None and hasattr(robot, "locally_stable"):
            near = getattr(robot, "time_to_go_now", 0.0) < horizon
            ok = not near or bool(robot.locally_stable(result.weights))
        return ok

    def _online_fit(self, t: float) -> None:
        """Online refit with per-robot acceptance (``TeamConfig.per_robot_acceptance``).

        The base rule deploys a refit only if *every* robot's fit passes the online check
        (finite, eq.-19 residual below ``max_residual``, locally stable); with several robots one
        robot's early unstable fit then holds the whole team on the initial PD. Here each robot
        deploys its own passing fit; the team counts as settled after ``settle_fits`` refits in a
        row in which every robot passed with a weight change below ``settle_change``.
        """
        if not self.team.per_robot_acceptance:
            super()._online_fit(t)
            return
        cfg = self.config
        started = wallclock.perf_counter()
        self._last_fit = t
        changes, passed = [], []
        for robot in self.robots:
            res = robot.fit()
            self.fits += 1
            self.iterations += res.iterations
            ok = self._fit_passes(robot, res)
            passed.append(ok)
            if not ok:
                changes.append(np.inf)
                continue
            changes.append(np.inf if robot.weights is None else
                           np.linalg.norm(res.weights - robot.weights)
                           / max(np.linalg.norm(robot.weights), 1e-300))
            robot.weights = res.weights
        n_ok = sum(passed)
        if n_ok:
            self.accepted += 1
        if n_ok < len(passed):
            self.rejected += 1
        self.weight_change = float(max(changes))
        self._log_fit(t, accepted=n_ok == len(passed))
        settled = n_ok == len(passed) and self.weight_change < cfg.settle_change
        self._settle = self._settle + 1 if settled else 0
        self.reason = f"fit at t={t:.2f} s: {n_ok}/{len(passed)} robots accepted"
        if self._settle >= cfg.settle_fits:
            self.converged = True
            self.converged_at = float(t)
            self.learning = False
            self._probing = False
            self.reason = (f"converged at t={t:.2f} s: {self._settle} refits in a row with every "
                           f"robot accepted and weight change < {cfg.settle_change:g}")
        self.learning_wall += wallclock.perf_counter() - started

    def _pair_argument(self, z: np.ndarray) -> np.ndarray:
        """``1/2 R^-1 B^T dV_pair/dV_i`` per robot, ``(n_robots, 2)`` (to subtract inside phi)."""
        n = z.shape[0]
        out = np.zeros((n, 2))
        if n < 2 or self.team.pair.price == 0:
            return out
        goals = self.problem.goals
        positions = z[:, :2] + goals
        _, dv = pair_values(positions, z[:, 2:], goals, self._pairs, self._outer, self.team.pair,
                            acceleration=self._acceleration)
        share_i, share_j = responsibility(z[:, :2], self._pairs, self.team.pair.yield_gate)
        np.add.at(out, self._pairs[:, 0], share_i[:, None] * dv)
        np.add.at(out, self._pairs[:, 1], -share_j[:, None] * dv)
        if np.any(dv):
            self.pair_active_periods += 1
        return 0.5 * out * self.problem.input_gain / self.problem.input_weight

    def _own_arguments(self, z: np.ndarray, weights: list[np.ndarray | None]) -> np.ndarray:
        """Each robot's own eq.-20 argument, ``(n_robots, 2)``; one basis call when all robots
        share a basis (the usual case)."""
        robots = self.robots
        shared = all(r.basis == robots[0].basis for r in robots) and all(
            w is not None for w in weights)
        if not shared:
            return np.array([r.argument(z[i:i + 1], w)[0]
                             for i, (r, w) in enumerate(zip(robots, weights))])
        _, grad = robots[0].basis.evaluate(z)  # (n, k, 4)
        w = np.array(weights)  # (n, k)
        b_grad = np.array([grad[i].T @ w[i] for i in range(len(robots))]) @ robots[0].input_matrix
        weight = np.array([r.weight for r in robots])
        return -0.5 * b_grad / weight

    def _inputs(self, z: np.ndarray, t: float, *, probing: bool,
                weights: list[np.ndarray | None] | None = None) -> np.ndarray:
        weights = [r.weights for r in self.robots] if weights is None else weights
        arg = self._own_arguments(z, weights) - self._pair_argument(z)
        if probing:
            arg = arg + self.probe(t)
        bound = self.problem.input_bound
        u = saturation(arg, bound)
        if self.team.safety_filter is not None:
            u, changed = self.team.safety_filter.apply(
                u, z[:, :2] + self.problem.goals, z[:, 2:], self.problem, self.control_period)
            self.filter_periods += int(changed)
        return u

    def summary(self) -> dict[str, object]:
        """The JSON ``learner`` block, with the team's settings and counters."""
        out = super().summary()
        pair = self.team.pair
        out["time_cost"] = (self.team.time_accounting if getattr(self, "problem", None) is not None
                            and self.problem.n_robots > 1 else out.get("time_cost"))
        out["pair_term"] = {**vars(pair), "active_periods": int(self.pair_active_periods)}
        if hasattr(self, "time_shares"):
            out["time_shares"] = [float(s) for s in self.time_shares]
            out["team_time_s"] = self.team_time
        out["safety_filter"] = (None if self.team.safety_filter is None else
                                {**vars(self.team.safety_filter),
                                 "periods_changed": int(self.filter_periods)})
        return out


def _replace_pair(controller: TeamIRLController, **changes: object) -> TeamIRLController:
    """A copy of ``controller``'s settings with pair-term fields changed (experiments)."""
    team = replace(controller.team, pair=replace(controller.team.pair, **changes))
    return TeamIRLController(controller.config, team=team)

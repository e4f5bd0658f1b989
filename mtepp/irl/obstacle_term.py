"""The obstacle value of the team learner: ``V_ik`` of robot ``i`` and static obstacle ``k``.

The map is known (``TeamProblem.obstacles``, :mod:`mtepp.geometry`), the wind is not. Like the
pair term (:mod:`mtepp.irl.pair_term`) the obstacle term is a designed part of the value, built
from the sensed position ``L_i`` and the ground velocity ``g_i = V_i + w_hat_i``; the policy of
eq. 15 reads only ``dV/dg_i``, so that is what :func:`obstacle_values` returns with the values.

**Predicted clearance.** With ``h_k`` the obstacle's support function and ``theta_g`` the
heading of ``g_i``, the clearance of the ray ``L_i + g_i t``, ``t >= 0``, is the signed
distance from ``L_i`` to the obstacle swept to infinity along ``-g_i``:

.. math::

    m_{ik} = \\max_{|\\theta - \\theta_g| \\le \\pi/2}
    \\big(u(\\theta) \\cdot L_i - h_k(u(\\theta))\\big)

(:func:`predicted_clearance`, with its gradient). Positive, it is the smallest clearance the
ray reaches (the current one once the robot moves away); negative, how far the ray would have
to shift sideways to clear the obstacle, so it does not saturate inside a thin wall and its
gradient turns the velocity towards the obstacle's nearer end (a doorway's gap). It depends on
the heading only: like the pair term's miss distance it turns the velocity and never asks to
brake (the urgency term brakes). For a disc obstacle ``m + radius`` is the pair term's
predicted miss distance against a robot parked at its centre
(:func:`mtepp.irl.pair_term.conflict_geometry`).

**Soft barrier** on the predicted clearance, surface to surface, with ``M = r_s + margin +
radius_i`` and ``x = m / M``:

.. math::

    V^b_{ik} = K\\, \\Gamma_i\\, F_{ik}\\, \\beta(x)\\,
        \\big(1 - \\chi\\, \\sigma e^{(1 - \\sigma^2)/2}\\big), \\qquad
    \\beta(x) = (1 - x)^3 \\ (0 \\le x \\le 1), \\ 1 - 3x \\ (x < 0), \\ 0 \\ (x > 1),
    \\qquad \\sigma = \\frac{n_{ik} \\times g_i}{v_s},

``beta`` continued by its tangent inside (C1, bounded slope: a robot aimed at a wall keeps a
gradient), ``n_ik = grad d_k(L_i)`` the outward normal at the nearest point and the tilt the pair
term's (odd in the velocity across the normal: a robot aimed at the middle of a disc is pushed to
keep the obstacle on its left, as a robot keeps right of a parked neighbour).
``F_ik = S((range - d_k(L_i)) / range_fade)`` fades the term out with the current clearance
(``S`` the smoothstep; a function of position only), ``Gamma_i = tanh(|e_i|^2 / goal_gate^2)``
switches it off at the goal (a robot at its goal keeps still), ``K`` is the price (a setting).

**Urgency**, what a soft barrier cannot give late: with ``c = -n_ik . g_i`` the closing speed
along the normal and ``Delta = d_k(L_i) - D``, ``D = r_s + urgency_margin + radius_i``, the
deceleration needed to stop the approach before the disc of radius ``D`` is

.. math::

    a_{req} = \\frac{c_+^2}{2 (\\Delta_+ + c_+ t_r)}, \\qquad r = \\frac{a_{req}}{a_{max}},

.. math::

    V^u_{ik} = K_u \\Gamma_i F_{ik} f(r), \\quad f(r) = r^2\\ (r \\le 1),\\ 2r - 1\\ (r > 1)

``t_r`` a reaction time (finite once inside), ``a_max = min(U_M b_i)`` the acceleration the
robot has in any direction. Its gradient brakes the normal component only: a robot slides along
a wall. ``V_i = sum_k (V^b_ik + V^u_ik)``.

**Use**: ``TeamConfig(obstacle_term=ObstacleTerm())`` (off by default). The team's input law
(:class:`mtepp.irl.input_law.InputLaw`) subtracts the obstacle argument
``1/2 R^-1 B^T dV/dg_i`` inside ``phi`` with the pair argument (``arg = own - pair -
obstacle``; the robot's own value gradient is unchanged), and the run's ``learner`` block
reports the settings. :func:`obstacle_argument` returns zeros without obstacles, so scenarios
without obstacles are unchanged.

**Wall barrier** (:class:`WallBarrier`, :func:`wall_values`, on in the shipped learner as
``TeamConfig.wall_barrier``): a velocity-space barrier on the speed towards each obstacle's
nearest point, zero while the robot can still stop before ``r_s + margin``; it brakes only
that component, so it neither turns a robot nor closes a corridor it fits in.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mtepp.geometry import Obstacle
from mtepp.irl.scaling import at_safety_distance, check_reference
from mtepp.problem import TeamProblem

__all__ = [
    "ObstacleTerm",
    "ObstacleTermError",
    "WallBarrier",
    "apply_wall_barrier",
    "obstacle_argument",
    "obstacle_values",
    "predicted_clearance",
    "support",
    "wall_argument",
    "wall_values",
]

_DIRECTIONS = 19  # the grid on the half circle over which theta* is first sought
_GOLDEN = 30  # golden-section steps: the bracket shrinks by 0.618^30, to ~1e-7 rad


class ObstacleTermError(ValueError):
    """An obstacle-term setting or argument is out of range."""


@dataclass(frozen=True)
class ObstacleTerm:
    """Settings of the obstacle value ``V_ik`` (module docstring).

    Parameters
    ----------
    price : float
        ``K``, the barrier's weight; 0 disables the soft barrier.
    margin : float
        Metres added to ``r_s`` (and the robot's radius) for the barrier's outer edge ``M``.
    bias : float
        ``chi`` in ``[0, 1)``, the tilt (keep the obstacle on the left); 0: symmetric.
    side_speed : float
        ``v_s``, m/s scale of the tilt.
    range : float
        Metres of current clearance beyond which the term is off.
    range_fade : float
        Metres over which it fades in inside ``range``.
    goal_gate : float
        Metres: ``Gamma_i = tanh(|e_i|^2 / goal_gate^2)``.
    urgency_price : float
        ``K_u``; 0 disables the urgency term.
    urgency_margin : float
        Metres added to ``r_s`` (and the radius) for the urgency term's distance ``D``.
    reaction_time : float
        ``t_r``, seconds.
    speed_floor : float
        ``epsilon``, m/s, regularising the heading of a still robot (:func:`predicted_clearance`).
    """

    price: float = 18.0
    margin: float = 24.0
    bias: float = 0.5
    side_speed: float = 1.5
    range: float = 150.0
    range_fade: float = 50.0
    goal_gate: float = 5.0
    urgency_price: float = 150.0
    urgency_margin: float = 4.0
    reaction_time: float = 0.5
    speed_floor: float = 0.2

    def __post_init__(self) -> None:
        if not 0 <= self.bias < 1:
            raise ObstacleTermError(f"ObstacleTerm.bias must be in [0, 1); got {self.bias}")
        for name in ("price", "margin", "urgency_price", "urgency_margin"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ObstacleTermError(f"ObstacleTerm.{name} must be a number >= 0; got {value}")
        for name in (
            "side_speed",
            "range",
            "range_fade",
            "goal_gate",
            "reaction_time",
            "speed_floor",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ObstacleTermError(
                    f"ObstacleTerm.{name} must be a positive number; got {value}"
                )


_KIND_CODE = {"disc": 0, "box": 1, "capsule": 2, "ellipse": 3}


def _table(obstacles: Sequence[Obstacle]) -> tuple[np.ndarray, ...]:
    """Obstacles as arrays: centres (K, 2), angles, first and second sizes, kind codes (K,)."""
    centres = np.array([o.centre for o in obstacles], dtype=float).reshape(-1, 2)
    angles = np.array([o.angle for o in obstacles], dtype=float)
    first = np.array([o.sizes[0] for o in obstacles], dtype=float)
    second = np.array([o.sizes[1] if len(o.sizes) > 1 else 0.0 for o in obstacles], dtype=float)
    kinds = np.array([_KIND_CODE[o.kind] for o in obstacles], dtype=int)
    return centres, angles, first, second, kinds


def support(obstacles: Sequence[Obstacle], directions: np.ndarray) -> np.ndarray:
    """The support functions ``h_k(u) = max_{x in obstacle k} u^T x``.

    Parameters
    ----------
    obstacles : sequence of K Obstacle
    directions : (..., K, 2) array
        Unit directions, one set per obstacle on the second-last axis.

    Returns
    -------
    (..., K) array, m
    """
    centres, angles, a, b, kinds = _table(obstacles)
    return _support(centres, angles, a, b, kinds, np.asarray(directions, dtype=float))


def _support(centres, angles, a, b, kinds, u: np.ndarray, du: np.ndarray | None = None):
    """``h(u)`` (and, given ``du = du/dtheta``, ``dh/dtheta``) for every obstacle."""
    cosine, sine = np.cos(angles), np.sin(angles)
    lx = u[..., 0] * cosine + u[..., 1] * sine  # u in each obstacle's frame
    ly = -u[..., 0] * sine + u[..., 1] * cosine
    ellipse = np.hypot(a * lx, b * ly)
    extent = np.where(
        kinds == 0,
        a,
        np.where(
            kinds == 1,
            a * np.abs(lx) + b * np.abs(ly),
            np.where(kinds == 2, a * np.abs(lx) + b, ellipse),
        ),
    )
    h = u[..., 0] * centres[:, 0] + u[..., 1] * centres[:, 1] + extent
    if du is None:
        return h
    dlx = du[..., 0] * cosine + du[..., 1] * sine
    dly = -du[..., 0] * sine + du[..., 1] * cosine
    d_ellipse = (a * a * lx * dlx + b * b * ly * dly) / np.maximum(ellipse, 1e-300)
    d_extent = np.where(
        kinds == 0,
        0.0,
        np.where(
            kinds == 1,
            a * np.sign(lx) * dlx + b * np.sign(ly) * dly,
            np.where(kinds == 2, a * np.sign(lx) * dlx, d_ellipse),
        ),
    )
    return h, du[..., 0] * centres[:, 0] + du[..., 1] * centres[:, 1] + d_extent


def predicted_clearance(
    obstacles: Sequence[Obstacle],
    positions: np.ndarray,
    ground_velocities: np.ndarray,
    speed_floor: float = 0.2,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The clearance of each robot's heading ray from each obstacle, and ``dm/dg``.

    With ``theta_g`` the heading of ``g`` and ``u(theta) = (cos theta, sin theta)``,

    .. math::

        m = \\max_{|\\theta - \\theta_g| \\le \\pi/2} f(\\theta), \\quad
        f(\\theta) = u(\\theta) \\cdot L - h(u(\\theta)), \\qquad
        \\frac{\\partial m}{\\partial g} = f'(\\theta^*)\\,
        \\frac{(-g_y, g_x)}{|g|^2},

    the signed distance from ``L`` to the obstacle swept to infinity along ``-g`` (``h`` the
    obstacle's :func:`support`; for a convex set the signed distance is the largest
    ``u . x - h(u)``, and the sweep leaves only the directions that do not point against
    ``g``). Positive: the smallest clearance the ray ``L + g t``, ``t >= 0``, reaches (the
    current clearance when the robot moves away). Negative: how far the ray must shift
    sideways to clear the obstacle (the cheaper side; it does not saturate inside a thin
    wall). It depends on the heading only, so its gradient turns the velocity and never asks
    to brake, like the pair term's miss distance. The maximiser ``theta*`` (a grid of 19 points
    on the half circle refined by golden section) is interior when the robot moves away, where
    ``f' = 0``, or an end of the half circle, where ``dm/dtheta_g = f'``. A still robot has no
    heading: below ``epsilon = speed_floor`` the clearance blends smoothly (a smoothstep in
    ``|g| / epsilon``) to the current one, and the gradient includes the blend.
    ``m`` has a kink where the two sides cost the same
    (a robot aimed at an obstacle's middle, where the tilt of :func:`obstacle_values` decides).

    Parameters
    ----------
    obstacles : sequence of K Obstacle
    positions, ground_velocities : (n, 2) arrays
    speed_floor : float
        ``epsilon``, m/s.

    Returns
    -------
    clearance : (n, K) array
        ``m``, m.
    direction : (n, K, 2) array
        ``u(theta*)``.
    dm_dg : (n, K, 2) array
    """
    table = _table(obstacles)
    positions = np.asarray(positions, dtype=float)
    velocities = np.asarray(ground_velocities, dtype=float)
    n, k = len(positions), len(obstacles)
    heading = np.arctan2(velocities[:, 1], velocities[:, 0])[:, None]  # (n, 1)
    px, py = positions[:, None, None, 0], positions[:, None, None, 1]

    def objective(theta: np.ndarray, slope: bool = False):  # theta (n, k, m)
        u = np.stack([np.cos(theta), np.sin(theta)], axis=-1)  # (n, k, m, 2)
        along = u[..., 0] * px + u[..., 1] * py
        if not slope:
            h = _support(*table, np.moveaxis(u, 2, 0)).transpose(1, 2, 0)
            return along - h
        du = np.stack([-u[..., 1], u[..., 0]], axis=-1)
        h, dh = _support(*table, np.moveaxis(u, 2, 0), np.moveaxis(du, 2, 0))
        d_along = du[..., 0] * px + du[..., 1] * py
        return along - h.transpose(1, 2, 0), d_along - dh.transpose(1, 2, 0)

    offsets = np.linspace(-np.pi / 2, np.pi / 2, _DIRECTIONS)
    grid = heading[:, :, None] + np.broadcast_to(offsets, (n, k, _DIRECTIONS))
    values = objective(grid)
    best = np.argmax(values, axis=2)
    step = offsets[1] - offsets[0]
    centre = np.take_along_axis(grid, best[..., None], axis=2)[..., 0]
    low = np.maximum(centre - step, heading - np.pi / 2)
    high = np.minimum(centre + step, heading + np.pi / 2)
    ratio = (np.sqrt(5.0) - 1) / 2
    for _ in range(_GOLDEN):
        a = high - ratio * (high - low)
        b = low + ratio * (high - low)
        both = objective(np.stack([a, b], axis=2))
        fa, fb = both[..., 0], both[..., 1]
        low, high = np.where(fa < fb, a, low), np.where(fa < fb, high, b)
    theta = 0.5 * (low + high)
    # the ends of the half circle and a box's or capsule's face normals (where f has kinks)
    # are taken exactly: golden section only approaches them
    angles = table[1][None, :]
    faces = [angles + quarter * np.pi / 2 for quarter in range(4)]
    for candidate in [heading - np.pi / 2, heading + np.pi / 2, *faces]:
        candidate = np.broadcast_to(candidate, theta.shape)
        offset = np.angle(np.exp(1j * (candidate - heading)))  # wrapped to (-pi, pi]
        allowed = np.abs(offset) <= np.pi / 2 + 1e-12
        candidate = heading + np.clip(offset, -np.pi / 2, np.pi / 2)
        better = allowed & (
            objective(candidate[..., None])[..., 0] >= objective(theta[..., None])[..., 0]
        )
        theta = np.where(better, candidate, theta)
    value, slope = objective(theta[..., None], slope=True)
    ray, slope = value[..., 0], slope[..., 0]
    at_end = np.isclose(np.abs(theta - heading), np.pi / 2, rtol=0.0, atol=1e-12)
    slope = np.where(at_end, slope, 0.0)
    speed2 = np.sum(velocities * velocities, axis=1)
    moving = speed2 > 0
    turn = np.stack([-velocities[:, 1], velocities[:, 0]], axis=1)
    turn = turn / np.where(moving, speed2, 1.0)[:, None]
    # a still robot has no heading: blend to the current clearance below speed_floor
    current = np.stack([o.signed_distance(positions) for o in obstacles], axis=1)
    speed = np.sqrt(speed2)
    x = np.clip(speed / speed_floor, 0.0, 1.0)
    weight, dweight = x * x * (3 - 2 * x), np.where(x < 1, 6 * x * (1 - x) / speed_floor, 0.0)
    unit = velocities / np.where(moving, speed, 1.0)[:, None]
    clearance = current + weight[:, None] * (ray - current)
    dm_dg = (weight[:, None] * slope)[..., None] * turn[:, None] + (
        dweight[:, None] * (ray - current)
    )[..., None] * unit[:, None]
    u = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    return clearance, u, dm_dg


def obstacle_values(
    positions: np.ndarray,
    ground_velocities: np.ndarray,
    goals: np.ndarray,
    obstacles: Sequence[Obstacle],
    term: ObstacleTerm,
    *,
    safety_distance: float,
    robot_radius: np.ndarray,
    acceleration: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """``V_i = sum_k V_ik`` and ``dV_i/dg_i`` for every robot (module docstring).

    Vectorised over robots, one pass per obstacle. The position gradient is not computed: the
    policy (eq. 15) reads only the velocity gradient.

    Parameters
    ----------
    positions, ground_velocities, goals : (n_robots, 2) arrays
        ``L_i``, ``g_i``, ``L_if``.
    obstacles : sequence of Obstacle
    term : ObstacleTerm
    safety_distance : float
        ``r_s``, m.
    robot_radius : (n_robots,) array
        Each robot's bounding radius, m.
    acceleration : (n_robots,) array
        ``a_max``, m/s^2 (``min(U_M b_i)``), for the urgency term.

    Returns
    -------
    values : (n_robots,) array
    dv_dg : (n_robots, 2) array
    """
    positions = np.asarray(positions, dtype=float)
    ground = np.asarray(ground_velocities, dtype=float)
    n_robots = len(positions)
    for name, array in (("positions", positions), ("ground_velocities", ground), ("goals", goals)):
        if np.shape(array) != (n_robots, 2):
            raise ObstacleTermError(
                f"{name} must have shape ({n_robots}, 2); got {np.shape(array)}"
            )
    values, dv_dg = np.zeros(n_robots), np.zeros((n_robots, 2))
    if not obstacles or (term.price == 0 and term.urgency_price == 0):
        return values, dv_dg
    radius = np.asarray(robot_radius, dtype=float)[:, None]
    error = positions - np.asarray(goals, dtype=float)
    gamma = np.tanh(np.sum(error * error, axis=1) / term.goal_gate**2)[:, None]
    pairs = [o.distance_and_gradient(positions) for o in obstacles]
    distance = np.stack([d for d, _ in pairs], axis=1)  # (n, K)
    normal = np.stack([g for _, g in pairs], axis=1)  # (n, K, 2)
    used = np.flatnonzero(np.any(distance < term.range, axis=0))
    if used.size == 0:
        return values, dv_dg
    d, n = distance[:, used], normal[:, used]
    fade = np.clip((term.range - d) / term.range_fade, 0.0, 1.0)
    gate = fade * fade * (3 - 2 * fade) * gamma  # (n, K)
    g = ground[:, None]  # (n, 1, 2)
    value, grad = np.zeros_like(d), np.zeros_like(n)
    if term.price > 0:
        outer = safety_distance + term.margin + radius
        m, _, dm_dg = predicted_clearance(
            [obstacles[k] for k in used], positions, ground, term.speed_floor
        )
        x = m / outer
        base = np.where(x < 0, 1 - 3 * x, np.where(x < 1, (1 - x) ** 3, 0.0))
        dbase_dx = np.where(x < 0, -3.0, np.where(x < 1, -3 * (1 - x) ** 2, 0.0))
        sv = (n[..., 0] * g[..., 1] - n[..., 1] * g[..., 0]) / term.side_speed
        bump = np.exp(0.5 * (1 - sv * sv))
        tilt = 1 - term.bias * sv * bump
        dtilt = -term.bias * (1 - sv * sv) * bump / term.side_speed
        dsv_dg = np.stack([-n[..., 1], n[..., 0]], axis=-1)
        scale = term.price * gate
        value += scale * base * tilt
        grad += scale[..., None] * (
            (dbase_dx * tilt / outer)[..., None] * dm_dg + (base * dtilt)[..., None] * dsv_dg
        )
    if term.urgency_price > 0:
        inner = safety_distance + term.urgency_margin + radius
        c = np.maximum(-np.sum(n * g, axis=2), 0.0)  # closing speed along the normal
        room = np.maximum(d - inner, 0.0)
        closing = c > 0
        safe = np.where(closing, 2 * (room + c * term.reaction_time), 1.0)
        a_req = np.where(closing, c * c / safe, 0.0)
        da_dc = np.where(closing, (2 * c * safe - 2 * term.reaction_time * c * c) / safe**2, 0.0)
        a_max = np.asarray(acceleration, dtype=float)[:, None]
        r = a_req / a_max
        dr_dg = -(da_dc / a_max)[..., None] * n
        weight = term.urgency_price * gate
        value += weight * np.where(r < 1, r * r, 2 * r - 1)
        grad += (weight * 2 * np.minimum(r, 1.0))[..., None] * dr_dg
    return value.sum(axis=1), grad.sum(axis=1)


def obstacle_argument(
    positions: np.ndarray,
    ground_velocities: np.ndarray,
    problem: TeamProblem,
    term: ObstacleTerm,
) -> np.ndarray:
    """``1/2 R^-1 B^T dV_obstacle/dg_i`` per robot, ``(n_robots, 2)``: subtract it inside phi
    next to the pair argument (module docstring, "Wiring"); zeros without obstacles.

    Parameters
    ----------
    positions, ground_velocities : (n_robots, 2) arrays
    problem : TeamProblem
        Its obstacles, goals, ``r_s``, robot radii, ``input_gain`` (``B``), ``input_weight``
        (``R``) and ``input_bound`` (``U_M``).
    term : ObstacleTerm
    """
    if not problem.obstacles:
        return np.zeros((problem.n_robots, 2))
    acceleration = np.min(problem.input_bound * problem.input_gain, axis=1)
    _, dv = obstacle_values(
        positions,
        ground_velocities,
        problem.goals,
        problem.obstacles,
        term,
        safety_distance=problem.safety_distance,
        robot_radius=problem.robot_radius,
        acceleration=acceleration,
    )
    return 0.5 * dv * problem.input_gain / problem.input_weight


# ----------------------------------------------------------------------------- the wall barrier
@dataclass(frozen=True)
class WallBarrier:
    """Settings of the wall barrier ``V^w_i`` (:func:`wall_values`): the learner's own distance
    from the walls of the known map, a velocity-space barrier on the closing speed.

    Parameters
    ----------
    price : float
        ``K_w``: the barrier's argument is ``K_w b / (2 R)`` times the excess closing speed
        (m/s^2 per m/s; with ``b = 1``, ``R = 0.83``: 3.0 per second at the default 5).
        0 disables it.
    margin : float
        Metres added to ``r_s`` (and the robot's radius) for the distance ``D`` the barrier
        keeps the robot's centre from an obstacle's surface. Scaled with ``r_s``.
    braking : float
        ``a_b / a_max`` in ``(0, 1]``: the deceleration the stopping profile ``c_max(h)``
        assumes, a fraction of the robot's ``a_max = min(U_M b)`` (the rest is left to the own
        value and the pair term).
    reaction_time : float
        ``t_b``, seconds: the profile's slope at the barrier's edge is ``1 / t_b`` (inside
        the edge it asks for an outward speed ``|h| / t_b``).
    hold_speed : float
        m/s of excess closing speed at which the rest of the argument's component towards
        the wall is removed in full (:func:`apply_wall_barrier`; in proportion below it).
        ``inf``: never removed (the barrier's argument alone).
    reference_safety_distance : float or None
        The ``r_s`` (metres) at which ``margin`` is given; a scenario with safety distance
        ``r_s`` uses ``margin r_s / reference_safety_distance``
        (:meth:`at_safety_distance`). ``None``: as written at every ``r_s``.
    """

    price: float = 5.0
    margin: float = 3.0
    braking: float = 0.5
    reaction_time: float = 1.0
    hold_speed: float = 0.5
    reference_safety_distance: float | None = 30.0

    def __post_init__(self) -> None:
        if not (self.hold_speed > 0):
            raise ObstacleTermError(
                f"WallBarrier.hold_speed must be a positive number (inf: off); got "
                f"{self.hold_speed}"
            )
        for name in ("price", "margin"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ObstacleTermError(f"WallBarrier.{name} must be a number >= 0; got {value}")
        if not (np.isfinite(self.braking) and 0 < self.braking <= 1):
            raise ObstacleTermError(f"WallBarrier.braking must be in (0, 1]; got {self.braking}")
        if not (np.isfinite(self.reaction_time) and self.reaction_time > 0):
            raise ObstacleTermError(
                f"WallBarrier.reaction_time must be a positive number; got {self.reaction_time}"
            )
        check_reference("WallBarrier", self.reference_safety_distance, ObstacleTermError)

    def at_safety_distance(self, safety_distance: float) -> WallBarrier:
        """The barrier with ``margin`` in metres for safety distance ``r_s`` (module docstring
        of :func:`wall_values`); ``reference_safety_distance=None`` in the result.
        """
        return at_safety_distance(self, safety_distance, ("margin",), ObstacleTermError)


def stopping_speed(
    room: np.ndarray, braking: float | np.ndarray, reaction_time: float
) -> tuple[np.ndarray, np.ndarray]:
    """``c_max(h)``, the closing speed from which a robot stops within ``h`` metres, and its
    slope ``dc_max/dh``.

    .. math::

        c_{max}(h) = a_b \\left(\\sqrt{t_b^2 + 2 h / a_b} - t_b\\right) \\ (h \\ge 0), \\qquad
        c_{max}(h) = h / t_b \\ (h < 0),

    the speed ``c`` with ``c t_b + c^2 / (2 a_b) = h`` (react for ``t_b``, then brake at
    ``a_b``), continued by its tangent inside (C1).
    """
    h = np.asarray(room, dtype=float)
    a = np.asarray(braking, dtype=float)
    t = float(reaction_time)
    root = np.sqrt(t * t + 2 * np.maximum(h, 0.0) / a)
    speed = np.where(h >= 0, a * (root - t), h / t)
    slope = np.where(h >= 0, 1.0 / root, 1.0 / t)
    return speed, slope


def wall_values(
    positions: np.ndarray,
    ground_velocities: np.ndarray,
    obstacles: Sequence[Obstacle],
    barrier: WallBarrier,
    *,
    safety_distance: float,
    robot_radius: np.ndarray,
    acceleration: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The wall barrier ``V^w_i`` and ``dV^w_i/dg_i`` for every robot.

    With ``d_k(L_i)`` the distance from the robot to obstacle ``k``, ``n_ik`` the outward normal
    at the nearest point, ``h_ik = d_k(L_i) - D`` (``D = r_s + margin + radius_i``, the
    barrier's edge) and ``c_ik = -n_ik . g_i`` the speed towards that point,

    .. math::

        V^w_i = \\frac{K_w}{2} \\sum_k \\big(c_{ik} - c_{max}(h_{ik})\\big)_+^2, \\qquad
        \\frac{\\partial V^w_i}{\\partial g_i}
        = -K_w \\sum_k \\big(c_{ik} - c_{max}(h_{ik})\\big)_+ n_{ik},

    ``c_max`` the stopping profile (:func:`stopping_speed`, deceleration ``a_b = braking
    a_max``). It is zero while every closing speed is one the robot can still stop from
    before the edge: it never acts on a robot that moves along a wall or away from it, or
    that is farther than its stopping distance, so it does not close a corridor that the
    robot fits in. Its gradient points along the normal only: it brakes (and, inside the
    edge, reverses) the component of the velocity towards the nearest wall point and leaves
    the rest, the discrete control barrier condition ``dh/dt >= -c_max(h)`` of a velocity
    barrier (Ames et al., "Control barrier functions: theory and applications", ECC 2019)
    made a price.

    Parameters
    ----------
    positions, ground_velocities : (n_robots, 2) arrays
        ``L_i``, ``g_i``.
    obstacles : sequence of Obstacle
    barrier : WallBarrier
        With its lengths in metres (:meth:`WallBarrier.at_safety_distance`).
    safety_distance : float
        ``r_s``, m.
    robot_radius : (n_robots,) array
    acceleration : (n_robots,) array
        ``a_max``, m/s^2.

    Returns
    -------
    values : (n_robots,) array
    dv_dg : (n_robots, 2) array
    """
    positions = np.asarray(positions, dtype=float)
    ground = np.asarray(ground_velocities, dtype=float)
    n_robots = len(positions)
    for name, array in (("positions", positions), ("ground_velocities", ground)):
        if np.shape(array) != (n_robots, 2):
            raise ObstacleTermError(
                f"{name} must have shape ({n_robots}, 2); got {np.shape(array)}"
            )
    values, dv_dg = np.zeros(n_robots), np.zeros((n_robots, 2))
    if not obstacles or barrier.price == 0 or n_robots == 0:
        return values, dv_dg
    excess, normal = _wall_excess(
        positions, ground, obstacles, barrier, safety_distance, robot_radius, acceleration
    )
    values = 0.5 * barrier.price * np.sum(excess * excess, axis=1)
    dv_dg = -barrier.price * np.sum(excess[..., None] * normal, axis=1)
    return values, dv_dg


def _wall_excess(positions, ground, obstacles, barrier, safety_distance, robot_radius, accel):
    """``(c - c_max(h))_+`` ``(n, K)`` and the outward normals ``(n, K, 2)``."""
    pairs = [o.distance_and_gradient(positions) for o in obstacles]
    distance = np.stack([d for d, _ in pairs], axis=1)  # (n, K)
    normal = np.stack([g for _, g in pairs], axis=1)  # (n, K, 2)
    edge = safety_distance + barrier.margin + np.asarray(robot_radius, dtype=float)[:, None]
    a_b = barrier.braking * np.asarray(accel, dtype=float)[:, None]
    limit, _ = stopping_speed(distance - edge, a_b, barrier.reaction_time)
    closing = -np.sum(normal * ground[:, None], axis=2)
    return np.maximum(closing - limit, 0.0), normal


def wall_argument(
    positions: np.ndarray,
    ground_velocities: np.ndarray,
    problem: TeamProblem,
    barrier: WallBarrier,
) -> np.ndarray:
    """``1/2 R^-1 B^T dV^w/dg_i`` per robot, ``(n_robots, 2)``: subtract it inside phi next to
    the pair argument (:func:`wall_values`); zeros without obstacles.

    Parameters
    ----------
    positions, ground_velocities : (n_robots, 2) arrays
    problem : TeamProblem
    barrier : WallBarrier
        Its lengths are resolved for ``problem.safety_distance`` here if they are not yet.
    """
    if not problem.obstacles:
        return np.zeros((problem.n_robots, 2))
    barrier = barrier.at_safety_distance(problem.safety_distance)
    acceleration = np.min(problem.input_bound * problem.input_gain, axis=1)
    _, dv = wall_values(
        positions,
        ground_velocities,
        problem.obstacles,
        barrier,
        safety_distance=problem.safety_distance,
        robot_radius=problem.robot_radius,
        acceleration=acceleration,
    )
    return 0.5 * dv * problem.input_gain / problem.input_weight


def apply_wall_barrier(
    arguments: np.ndarray,
    positions: np.ndarray,
    ground_velocities: np.ndarray,
    problem: TeamProblem,
    barrier: WallBarrier,
) -> np.ndarray:
    """The argument of ``phi`` with the wall barrier applied, ``(n_robots, 2)``.

    For each obstacle ``k`` where the barrier acts (excess ``s_k = (c_k - c_max(h_k))_+ > 0``,
    :func:`wall_values`), the part of ``arguments`` that points into the wall is removed in
    proportion ``w_k = min(1, s_k / hold_speed)``,

    .. math::

        \\xi \\leftarrow \\xi - w_k \\min(\\xi \\cdot n_k, 0)\\, n_k,

    and then the barrier's argument is subtracted (:func:`wall_argument`). The own value and
    the pair term are barriers of their own, designed for other things: a robot that the own
    value drives at full input towards its goal has an argument far beyond the saturation
    ``phi``, which a priced term added to it does not bend; removing its component towards a
    wall the robot is closing on too fast leaves the barrier's push in charge along the normal
    and everything along the wall as it was. Nothing changes where the barrier does not act.

    Parameters
    ----------
    arguments : (n_robots, 2) array
        The argument of ``phi`` before the barrier (own value minus pair term).
    positions, ground_velocities : (n_robots, 2) arrays
    problem : TeamProblem
    barrier : WallBarrier
    """
    arguments = np.asarray(arguments, dtype=float)
    if not problem.obstacles or barrier.price == 0:
        return arguments
    barrier = barrier.at_safety_distance(problem.safety_distance)
    acceleration = np.min(problem.input_bound * problem.input_gain, axis=1)
    excess, normal = _wall_excess(
        np.asarray(positions, dtype=float),
        np.asarray(ground_velocities, dtype=float),
        problem.obstacles,
        barrier,
        problem.safety_distance,
        problem.robot_radius,
        acceleration,
    )
    if not np.any(excess > 0):
        return arguments
    out = arguments.copy()
    weight = np.minimum(excess / barrier.hold_speed, 1.0)  # (n, K)
    for k in np.flatnonzero(np.any(excess > 0, axis=0)):
        into = np.minimum(np.sum(out * normal[:, k], axis=1), 0.0)
        out = out - (weight[:, k] * into)[:, None] * normal[:, k]
    dv = -barrier.price * np.sum(excess[..., None] * normal, axis=1)
    return out - 0.5 * dv * problem.input_gain / problem.input_weight

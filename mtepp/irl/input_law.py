"""The learner's input law (eq. 15/20) for the whole team at once, as array operations.

:class:`InputLaw` maps the team's ground-frame state ``z`` ``(n_robots, 4)`` and the deployed
weights (:class:`mtepp.irl.robot._WeightTable`) to bounded inputs ``(n_robots, 2)``:

1. each robot's own argument of ``phi``, ``1/2 R^-1 B^T dV_i/dX`` with ``V_i = w_i^T psi(z_i)``
   (one basis evaluation for every robot when the robots share a basis), or the PD prior's for a
   robot without weights;
2. with a :class:`mtepp.irl.pair_term.PairTerm`: minus the pair terms' argument, over the pairs
   of neighbours within the term's ``range`` only (:class:`mtepp.irl.neighbours.Neighbours`), and
   the detour-speed rule; and, with the term's ``plan_around``, the own value of a robot whose
   straight path a parked neighbour blocks is read on the heading around it
   (:mod:`mtepp.irl.plan_around`);
3. a parked robot holds its goal with a critically damped PD instead;
4. the probing signal inside ``phi`` (zero for parked robots), the saturation ``phi``, and an
   optional explicit :class:`mtepp.irl.safety_filter.SafetyFilter`.

Without a pair term (:class:`mtepp.irl.controller.IRLController`) step 2 is skipped.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from mtepp.geometry import row_norms
from mtepp.irl.neighbours import Neighbours
from mtepp.irl.obstacle_term import (
    ObstacleTerm,
    WallBarrier,
    apply_wall_barrier,
    obstacle_argument,
)
from mtepp.irl.pair_term import PairTerm, crossing_shares, pair_values, responsibility
from mtepp.irl.plan_around import Bottleneck, Bottlenecks, PlanAround
from mtepp.irl.robot import _Probe, _RobotLearner, _WeightTable
from mtepp.irl.safety_filter import SafetyFilter
from mtepp.irl.stop_barrier import StopBarrier, apply_stop_barrier
from mtepp.problem import TeamProblem
from mtepp.shapes import saturation

__all__ = ["InputLaw"]


class InputLaw:
    """Eq. 15/20 for every robot, vectorised over robots and pairs.

    Parameters
    ----------
    problem : TeamProblem
    robots : list of _RobotLearner
        Their bases, input matrices and PD priors.
    table : _WeightTable
        The deployed weights.
    probe : _Probe
    initial_gains : (float, float)
        ``(k_p, k_d)`` of the PD prior.
    park_gain : float
        rad/s of a parked robot's PD (0: keep the learned law).
    park_damping : float
        Its damping ratio (1: critically damped).
    pair : PairTerm or None
        ``None``: no pair term (each robot alone). Its lengths are resolved for the problem's
        ``r_s`` (:meth:`mtepp.irl.pair_term.PairTerm.at_safety_distance`); :attr:`pair` is
        the resolved term.
    safety_filter : SafetyFilter or None
    control_period : float
    team_product : bool
        How the own argument sums ``B^T dpsi^T w``: ``True`` as ``(w^T dpsi) B_i`` (the team
        learner's; one product with the team's ``B`` when every robot has the same gains),
        ``False`` as one contraction over features and coordinates (the single learner's);
        the two differ in the last bits only.
    tree_above : int
        Teams of more robots than this find the neighbour pairs with a k-d tree
        (:class:`mtepp.irl.neighbours.Neighbours`).
    obstacle : ObstacleTerm or None
        The obstacle value (:mod:`mtepp.irl.obstacle_term`); its argument is subtracted with
        the pair argument. ``None``, or a problem without obstacles: no obstacle term.
    wall : WallBarrier or None
        The wall barrier (:func:`mtepp.irl.obstacle_term.apply_wall_barrier`), applied to the
        argument of ``phi`` before the probing signal. ``None``, or a problem without
        obstacles: none.
    bottleneck : Bottleneck or None
        The bottleneck rule of the plan around the map (:class:`mtepp.irl.plan_around.
        Bottlenecks`); ``None``, no plan, or a problem without obstacles: none.
    """

    def __init__(
        self,
        problem: TeamProblem,
        robots: list[_RobotLearner],
        table: _WeightTable,
        probe: _Probe,
        *,
        initial_gains: tuple[float, float],
        park_gain: float,
        park_damping: float = 1.0,
        pair: PairTerm | None,
        safety_filter: SafetyFilter | None,
        control_period: float,
        team_product: bool,
        tree_above: int = 32,
        obstacle: ObstacleTerm | None = None,
        wall: WallBarrier | None = None,
        bottleneck: Bottleneck | None = None,
        stop_barrier: StopBarrier | None = None,
    ) -> None:
        self.problem = problem
        self.robots = robots
        self.table = table
        self.probe = probe
        self.gains = initial_gains
        self.park_gain = park_gain
        self.park_damping = park_damping
        # the pair term's lengths in metres for this problem's r_s (PairTerm.at_safety_distance)
        self.pair = None if pair is None else pair.at_safety_distance(problem.safety_distance)
        self.safety_filter = safety_filter
        self.obstacle = obstacle if problem.obstacles else None
        self.wall = (
            wall.at_safety_distance(problem.safety_distance)
            if wall is not None and problem.obstacles
            else None
        )
        self.has_map_terms = self.obstacle is not None or self.wall is not None
        self.stop = (
            stop_barrier.at_safety_distance(problem.safety_distance)
            if stop_barrier is not None and self.pair is not None and problem.n_robots > 1
            else None
        )
        self.control_period = control_period
        self.team_product = team_product
        self._gain = problem.input_gain
        self._weight = problem.input_weight
        self._bound = problem.input_bound
        self._reach = np.min(problem.input_bound * problem.input_gain, axis=1)
        self._input_matrices = np.array([r.input_matrix for r in robots])  # (n, 4, 2)
        # one input matrix for the team when every robot has the same gains (one product)
        self.input_matrix = (
            self._input_matrices[0]
            if len(robots) and np.all(self._input_matrices == self._input_matrices[0])
            else None
        )
        self.parked = np.zeros(problem.n_robots, dtype=bool)
        self.neighbours = (
            Neighbours(problem, self.pair, tree_above=tree_above)
            if self.pair is not None and problem.n_robots > 1
            else None
        )
        self._range_cache: tuple | None = None
        self.filter_periods = 0
        self.pair_active_periods = 0
        self.plan_periods = 0
        self.planning = np.zeros(problem.n_robots, dtype=bool)
        self.shared = self._shared_basis()
        # the plan around parked robots and obstacles (PairTerm.plan_around)
        self.planner = (
            PlanAround(
                problem.obstacles,
                problem.goals,
                problem.robot_radius,
                problem.safety_distance + self.pair.static_margin + problem.robot_radius,
            )
            if self.pair is not None and self.pair.plan_around
            else None
        )
        self.bottlenecks = (
            Bottlenecks(
                problem.obstacles,
                problem.goals,
                problem.robot_radius,
                problem.safety_distance,
                bottleneck,
            )
            if self.planner is not None and bottleneck is not None and problem.obstacles
            else None
        )

    def reset_counts(self) -> None:
        """Zero the reported counters (periods the pair term, the filter and the plan around
        parked robots acted).
        """
        self.filter_periods = 0
        self.pair_active_periods = 0
        self.plan_periods = 0
        self.planning = np.zeros(self.problem.n_robots, dtype=bool)
        if self.bottlenecks is not None:
            self.bottlenecks.reset()

    def _shared_basis(self) -> bool:
        """Whether every robot has the same basis (then one evaluation serves the team)."""
        first = self.robots[0].basis
        return all(r.basis == first for r in self.robots[1:])

    def update_bases(self) -> None:
        """Call after a robot's basis changed (team time shares)."""
        self.shared = self._shared_basis()

    # -- parts ------------------------------------------------------------------------
    def own_arguments(
        self,
        z: np.ndarray,
        weights: np.ndarray,
        has: np.ndarray,
        *,
        shared: bool,
        grad: np.ndarray | None = None,
        rows: np.ndarray | None = None,
    ) -> np.ndarray:
        """Each robot's own argument of ``phi``, ``(n_robots, 2)``: eq. 20 from its row of
        ``weights`` ``(n_robots, n_features)`` where ``has``, else the PD prior
        ``-(k_p e + k_d g)``. ``grad``: the shared basis's gradients at ``z`` if known.
        ``rows``: the robots of ``z``'s rows (and of ``weights``, ``has``) when not all of them.
        """
        robots = np.arange(len(self.robots)) if rows is None else rows
        kp, kd = self.gains
        pd = -(kp * z[:, :2] + kd * z[:, 2:])
        if not np.any(has):
            return pd
        if shared:
            if grad is None:
                _, grad = self.robots[0].basis.evaluate(z)  # (n, k, 4)
            if self.team_product:
                w_grad = np.matmul(weights[:, None, :], grad)[:, 0]  # (n, 4)
                if self.input_matrix is not None:
                    b_grad = w_grad @ self.input_matrix
                else:  # gains differ from robot to robot: each robot's own B
                    b_grad = np.matmul(w_grad[:, None, :], self._input_matrices[robots])[:, 0]
            else:
                matrices = self._input_matrices[robots]
                b_grad = np.einsum("nkd,ndu,nk->nu", grad, matrices, weights)
        else:  # the bases differ (team time shares): one evaluation per robot
            b_grad = np.zeros_like(pd)
            for k in np.flatnonzero(has):
                i = robots[k]
                _, grad = self.robots[i].basis.evaluate(z[k : k + 1])
                b_grad[k] = np.einsum("kd,du,k->u", grad[0], self._input_matrices[i], weights[k])
        own = -0.5 * b_grad / self._weight[robots]
        return np.where(has[:, None], own, pd)

    def pair_argument(self, z: np.ndarray) -> np.ndarray:
        """``1/2 R^-1 B^T dV_pair/dV_i`` per robot, ``(n_robots, 2)`` (to subtract inside phi),
        over the neighbour pairs within the pair term's range.
        """
        n = z.shape[0]
        out = np.zeros((n, 2))
        if self.neighbours is None or self.pair.price == 0:
            self._count_activity(np.zeros((0, 2), dtype=int), np.zeros((0, 2)))
            return out
        goals = self.problem.goals
        positions = z[:, :2] + goals
        pairs, outer, acceleration = self._within_range(positions)
        if len(pairs) == 0:
            self._count_activity(pairs, np.zeros((0, 2)))
            return out
        margins = None
        if self.pair.static_margin != self.pair.margin and np.any(self.parked):
            # a pair with a parked robot: the static disc's margin (PairTerm.static_margin)
            with_parked = self.parked[pairs[:, 0]] | self.parked[pairs[:, 1]]
            margins = np.where(with_parked, self.pair.static_margin, self.pair.margin)
            outer = outer - self.pair.margin + margins
        _, dv_i, dv_j = pair_values(
            positions,
            z[:, 2:],
            goals,
            pairs,
            outer,
            self.pair,
            acceleration=acceleration,
            margins=margins,
            split=True,
        )
        share_i, share_j = responsibility(z[:, :2], pairs, self.pair.yield_gate)
        if self.pair.give_way > 0:
            share_i, share_j = crossing_shares(
                positions, z[:, 2:], pairs, share_i, share_j, self.pair.give_way
            )
        np.add.at(out, pairs[:, 0], share_i[:, None] * dv_i)
        np.add.at(out, pairs[:, 1], share_j[:, None] * dv_j)
        if self.stop is not None and self.stop.evade and self.pair.urgency_price > 0:
            # the urgency in full for a robot the yield rule exempts (StopBarrier.evade): a
            # neighbour that no longer responds does not swerve for both
            lacking_i, lacking_j = np.maximum(1 - share_i, 0.0), np.maximum(1 - share_j, 0.0)
            some = (lacking_i > 0) | (lacking_j > 0)
            if np.any(some):
                urgency = replace(self.pair, price=0.0, near_price=0.0)
                _, du_i, du_j = pair_values(
                    positions,
                    z[:, 2:],
                    goals,
                    pairs[some],
                    outer[some],
                    urgency,
                    acceleration=acceleration[some],
                    margins=None if margins is None else margins[some],
                    split=True,
                )
                np.add.at(out, pairs[some, 0], lacking_i[some, None] * du_i)
                np.add.at(out, pairs[some, 1], lacking_j[some, None] * du_j)
        self._count_activity(pairs, dv_i)
        return 0.5 * out * self._gain / self._weight

    def _within_range(self, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`mtepp.irl.neighbours.Neighbours.within_range` of ``positions``, found once
        per set of positions when the stop barrier is on (the pair term and the stop barrier of
        a period read the same).
        """
        if self.stop is None:
            return self.neighbours.within_range(positions)
        cached = self._range_cache
        if (
            cached is not None
            and cached[0] is self.neighbours
            and cached[1].shape == positions.shape
            and np.array_equal(cached[1], positions)
        ):
            return cached[2]
        found = self.neighbours.within_range(positions)
        self._range_cache = (self.neighbours, positions.copy(), found)
        return found

    def _count_activity(self, pairs: np.ndarray, dv: np.ndarray) -> None:
        """Count the period in ``pair_active_periods`` if any pair's gradient ``dv`` acted."""
        if np.any(dv):
            self.pair_active_periods += 1

    def obstacle_argument(self, z: np.ndarray) -> np.ndarray:
        """``1/2 R^-1 B^T dV_obstacle/dg`` per robot, ``(n_robots, 2)``
        (:func:`mtepp.irl.obstacle_term.obstacle_argument`).
        """
        goals = self.problem.goals
        return obstacle_argument(z[:, :2] + goals, z[:, 2:], self.problem, self.obstacle)

    def wall_barrier(self, z: np.ndarray, arguments: np.ndarray) -> np.ndarray:
        """``arguments`` with the wall barrier applied where it is on
        (:func:`mtepp.irl.obstacle_term.apply_wall_barrier`), ``(n_robots, 2)``.
        """
        if self.wall is None:
            return arguments
        positions = z[:, :2] + self.problem.goals
        return apply_wall_barrier(arguments, positions, z[:, 2:], self.problem, self.wall)

    def stop_barrier(self, z: np.ndarray, arguments: np.ndarray) -> np.ndarray:
        """``arguments`` with the stop barrier applied where it is on
        (:func:`mtepp.irl.stop_barrier.apply_stop_barrier`), ``(n_robots, 2)``.
        """
        if self.stop is None or self.neighbours is None:
            return arguments
        positions = z[:, :2] + self.problem.goals
        pairs, outer, _ = self._within_range(positions)
        edge = outer - self.pair.margin + self.stop.margin
        return apply_stop_barrier(
            arguments,
            positions,
            z[:, 2:],
            pairs,
            edge,
            self._reach,
            self.stop,
            parked=self.parked,
            input_gain=self._gain,
            input_weight=self._weight,
        )

    def plan_around(self, z: np.ndarray) -> np.ndarray | None:
        """The states to read the own values at: ``z`` with the error of every moving robot whose
        straight path a parked neighbour or an obstacle blocks replaced by the virtual error
        ``e_v = -|e| h`` along the planned heading ``h``
        (:meth:`mtepp.irl.plan_around.PlanAround.headings`), ``(n_robots, 4)``; ``None`` when
        no robot's path is blocked.
        """
        if self.planner is None or np.all(self.parked):
            return None
        dist = row_norms(z[:, :2])
        progress = -np.sum(z[:, :2] * z[:, 2:], axis=1) / np.maximum(dist, 1e-9)
        # engaged at once by a wall of the map, by parked robots when stuck (progress below
        # plan_progress); kept while blocked
        stuck = progress < self.pair.plan_progress
        positions = z[:, :2] + self.problem.goals
        plugs = None
        if self.bottlenecks is not None:
            plugs = self.bottlenecks.update(positions, self.parked)
        directions, blocked = self.planner.headings(
            positions, self.parked, allowed=self.planning | stuck, plugs=plugs
        )
        self.planning = blocked & (self.planning | stuck | self.planner.by_map)
        blocked = self.planning
        if not np.any(blocked):
            return None
        self.plan_periods += 1
        virtual = z.copy()
        virtual[blocked, :2] = -dist[blocked, None] * directions[blocked]
        return virtual

    def detour_speed(
        self,
        z: np.ndarray,
        weights: np.ndarray,
        has: np.ndarray,
        own: np.ndarray,
        pair: np.ndarray,
        *,
        shared: bool,
    ) -> np.ndarray:
        """The own arguments with their along-track part read on the heading the pair term holds.

        The soft barrier prices the predicted miss distance, which depends on the heading of
        ``q`` only: its gradient turns the velocity and never asks for speed. The own value does
        not know about the detour: it pulls towards its preferred velocity ``g_des`` (towards the
        goal), so a robot the barrier holds ``theta`` off its goal direction settles where the
        turning parts cancel and the along-track part of its own argument vanishes, at
        ``|g| = |g_des| cos(theta)`` (on the paper layout in a strong wind robot 1 crawled
        around the parked robot 3 at 1.5-2 m/s with ``|u| ~ 0.1`` for 40 s). Here the
        along-track part is taken, in proportion ``w`` to how far the pair argument cancels the
        own turning part (``w = clip(-2 o p / (o^2 + p^2), 0, 1)`` with ``o, p`` the two parts
        across ``g``, 1 when they cancel) and to ``cos(theta)_+`` (never for a robot heading
        away from its goal), as the larger of its own value and the own value's along-track
        part for the same speed pointed at the goal: the detour costs a turn, not speed. The
        turning parts, and every input without a pair term, are unchanged.
        """
        e, g = z[:, :2], z[:, 2:]
        speed = row_norms(g)
        dist = row_norms(e)
        ok = (speed > 1e-3) & (dist > 1e-3)
        if not np.any(ok):
            return own
        gh = g / np.where(ok, speed, 1.0)[:, None]
        eh = e / np.where(ok, dist, 1.0)[:, None]
        nh = np.stack([-gh[:, 1], gh[:, 0]], axis=1)
        op = np.sum(own * nh, axis=1)
        pp = np.sum(pair * nh, axis=1)
        w = np.clip(-2 * op * pp / np.maximum(op**2 + pp**2, 1e-12), 0.0, 1.0)
        h = self.pair.detour_heading
        w = w * np.clip((-np.sum(gh * eh, axis=1) + h) / (1 + h), 0.0, 1.0) * ok
        if not np.any(w > 0):
            return own
        along = np.sum(own * gh, axis=1)
        # the own value's along-track part for the same speed pointed at the goal, for the
        # robots the rule acts on (a row's value does not depend on the others')
        act = np.flatnonzero(w > 0)
        zr = np.concatenate([e[act], -speed[act, None] * eh[act]], axis=1)
        own_r = self.own_arguments(zr, weights[act], has[act], shared=shared, rows=act)
        a_goal = along.copy()
        a_goal[act] = -np.sum(own_r * eh[act], axis=1)
        new = along + w * (np.maximum(along, a_goal) - along)
        return own + (new - along)[:, None] * gh

    def _own_unless_held(
        self,
        z: np.ndarray,
        weights: np.ndarray,
        has: np.ndarray,
        *,
        shared: bool,
        grad: np.ndarray | None,
        held: bool,
    ) -> np.ndarray:
        """:meth:`own_arguments`, computed only for the rows :meth:`hold` will not replace
        (``held``: it will replace the parked robots' rows); the others are zero. A row's value
        does not depend on the other rows, and :meth:`detour_speed` too is row by row, so the
        inputs are the same as with every row computed.
        """
        if not held or self.park_gain == 0 or not np.any(self.parked):
            return self.own_arguments(z, weights, has, shared=shared, grad=grad)
        own = np.zeros((z.shape[0], 2))
        moving = np.flatnonzero(~self.parked)
        if len(moving):
            own[moving] = self.own_arguments(
                z[moving],
                weights[moving],
                has[moving],
                shared=shared,
                grad=None if grad is None else grad[moving],
                rows=moving,
            )
        return own

    def hold(self, z: np.ndarray, arguments: np.ndarray) -> np.ndarray:
        """Parked robots' rows replaced by the argument of their goal-holding PD,
        ``B_s U = -(omega^2 e + 2 zeta omega g)`` (``omega = park_gain``,
        ``zeta = park_damping``), ``(n_robots, 2)``.
        """
        omega = self.park_gain
        if omega == 0 or not np.any(self.parked):
            return arguments
        damping = 2 * self.park_damping * omega  # 2 omega exactly when critically damped
        hold = -(omega**2 * z[:, :2] + damping * z[:, 2:]) / self._gain
        return np.where(self.parked[:, None], hold, arguments)

    def noise(self, t: float) -> np.ndarray:
        """The probing signal, zero for parked robots, ``(n_robots, 2)``."""
        noise = self.probe(t)
        if np.any(self.parked):
            noise = np.where(self.parked[:, None], 0.0, noise)
        return noise

    # -- the law ----------------------------------------------------------------------
    def __call__(
        self,
        z: np.ndarray,
        t: float,
        *,
        probing: bool,
        weights: tuple[np.ndarray, np.ndarray] | None = None,
        grad: np.ndarray | None = None,
    ) -> np.ndarray:
        """Bounded inputs ``(n_robots, 2)`` at ground-frame states ``z`` ``(n_robots, 4)``.

        ``weights``: ``(values, has)`` to act with instead of the deployed table (episodic
        rollouts); parked robots then do not hold their goal. ``grad``: the shared basis's
        gradients at ``z`` ``(n_robots, n_features, 4)`` if already computed.
        """
        deployed = weights is None
        values, has = (self.table.values, self.table.has) if deployed else weights
        shared = self.shared
        read = None
        if deployed:
            read = self.plan_around(z)
        if read is None:
            read = z
        else:
            grad = None  # the basis is read at other states
        own = self._own_unless_held(read, values, has, shared=shared, grad=grad, held=deployed)
        if self.pair is None:
            arg = self.hold(z, own) if deployed else own
            if self.obstacle is not None:
                arg = arg - self.obstacle_argument(z)
            arg = self.wall_barrier(z, arg)
            if probing:
                arg = arg + self.noise(t)
            return saturation(arg, self._bound)
        pair = self.pair_argument(z)
        if self.obstacle is not None:
            pair = pair + self.obstacle_argument(z)
        if self.pair.detour_speed and np.any(pair):
            own = self.detour_speed(read, values, has, own, -pair, shared=shared)
        if deployed:
            own = self.hold(z, own)
        arg = self.stop_barrier(z, self.wall_barrier(z, own - pair))
        if probing:
            arg = arg + self.noise(t)
        u = saturation(arg, self._bound)
        if self.safety_filter is not None:
            u, changed = self.safety_filter.apply(
                u, z[:, :2] + self.problem.goals, z[:, 2:], self.problem, self.control_period
            )
            self.filter_periods += int(changed)
        return u

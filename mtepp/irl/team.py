"""Multi-robot IRL: per-robot learned values plus pairwise conflict values.

The team value is decomposed as

.. math::

    V(X) = \\sum_i w_i^T \\psi(z_i) + \\sum_{i<j} V_{ij}(X),

with ``w_i^T psi(z_i)`` each robot's learned time-energy value in its ground frame
``z_i = (L_i - L_if, V_i + w_hat_i)`` (:mod:`mtepp.irl.controller`, eqs. 16-20) and ``V_ij`` the
designed pairwise conflict value of :mod:`mtepp.irl.pair_term` (the collision part of eq. 4: a
keep-right soft barrier of the predicted miss distance plus an urgency term). The inputs of eq. 15
add the pair gradients ``dV_ij/dg_i``, shared by :func:`mtepp.irl.pair_term.responsibility`.

The per-robot values keep learning off-policy (eq. 19 with the correction term), the pair
term's deviation from each robot's own policy being part of the behaviour input. An optional,
explicit :class:`SafetyFilter` (``--safety-filter``) filters the inputs and counts the periods it
changed.
"""

from __future__ import annotations

import time as wallclock
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from mtepp.cost import RunningCost
from mtepp.interface import ControllerReport, EpisodeSetup
from mtepp.irl.controller import IRLConfig, IRLController
from mtepp.irl.pair_term import PairTerm, PairTermError, pair_values, responsibility
from mtepp.problem import TeamProblem
from mtepp.shapes import saturation

__all__ = [
    "PairTerm",
    "PairTermError",
    "SafetyFilter",
    "TeamConfig",
    "TeamIRLController",
]

TimeAccounting = Literal["per-robot", "team"]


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

    def apply(
        self,
        inputs: np.ndarray,
        positions: np.ndarray,
        ground_velocities: np.ndarray,
        problem: TeamProblem,
        period: float,
    ) -> tuple[np.ndarray, bool]:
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

    pair: PairTerm = field(default_factory=PairTerm)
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
    (online or episodic, :class:`mtepp.irl.controller.IRLConfig`) is unchanged; the inputs of eq.
    15 add the pair-term gradients (:func:`pair_values`), and an optional :class:`SafetyFilter`
    (explicit, counted in :meth:`summary`) filters them.

    Parameters
    ----------
    config : IRLConfig, optional
        The per-robot learner's settings.
    team : TeamConfig, optional
    """

    name = "irl"

    def __init__(
        self,
        config: IRLConfig | None = None,
        *,
        team: TeamConfig | None = None,
        **overrides: object,
    ) -> None:
        super().__init__(config, **overrides)
        self.team = team or TeamConfig()

    def reset(
        self, problem: TeamProblem, *, rng: np.random.Generator | int | None = None, simulator=None
    ) -> EpisodeSetup:
        """Start an episode; in ``episodic`` mode learn from ``simulator`` first."""
        pairs = problem.pairs
        self._pairs = pairs
        self._outer = (
            problem.safety_distance
            + self.team.pair.margin
            + problem.robot_radius[pairs[:, 0]]
            + problem.robot_radius[pairs[:, 1]]
        )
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
            self._set_shares(
                problem.starts - problem.goals, np.zeros_like(problem.starts), rebuild=False
            )
        super().reset(problem, rng=rng, simulator=simulator)
        self.filter_periods = 0
        self.pair_active_periods = 0
        if problem.n_robots > 1 and self.team.time_accounting == "team":
            self.running_cost = RunningCost.from_problem(
                problem, time_cost="team", goal_width=self.config.goal_width
            )
        return EpisodeSetup(self.control_period, self.running_cost)

    def _set_shares(self, errors: np.ndarray, ground: np.ndarray, *, rebuild: bool = True) -> None:
        """Split ``rho`` so that the robots' predicted arrival times agree (team accounting).

        For the team cost ``rho max_i T_i + sum_i E_i`` the optimum has every robot arrive at
        the common ``T`` and, by the envelope theorem, ``rho = sum_i lambda_i`` with
        ``lambda_i = -dE_i/dT``. With the basis's time-to-go quartic (:mod:`mtepp.irl.basis`) as
        the model of each robot, ``lambda_i(T) = c_E (4|g_i|^2 T^2 + kappa e_i.g_i T +
        36|e_i|^2) / T^4``; ``T`` solves ``sum_i lambda_i(T) = rho`` (bisection). Each robot
        then learns with time weight ``lambda_i`` (``time_shares = lambda_i / rho``).
        """
        problem = self.problem
        c_e = float(np.mean(problem.input_weight / problem.input_gain**2))
        kappa = self.config.cross_coefficient

        def lam(t: float) -> np.ndarray:
            quad = (
                4 * np.sum(ground**2, axis=1) * t**2
                + kappa * np.sum(errors * ground, axis=1) * t
                + 36 * np.sum(errors**2, axis=1)
            )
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
            if (
                robot.prior is not None
                and robot.weights is not None
                and np.array_equal(robot.weights, robot.prior)
            ):  # the nominal prior, not yet refitted
                robot.set_prior(robot.basis.nominal_weights())

    def act(self, observation):  # noqa: D102 - see IRLController.act
        estimate = self.estimator.estimate
        if (
            self._pending_shares
            and self._prev_obs is not None
            and estimate is not None
            and np.any(estimate)
        ):
            self._set_shares(
                observation.positions - self.problem.goals, observation.velocities + estimate
            )
            self._pending_shares = False
        return super().act(observation)

    def _state_cost(
        self, robot, cost0: float, cost1: float, states: np.ndarray, inputs: np.ndarray
    ) -> float:
        own = super()._state_cost(robot, cost0, cost1, states, inputs)
        return own * float(self.time_shares[robot.index]) if len(self.robots) > 1 else own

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
        for i, robot in enumerate(self.robots):
            if robot.parked:  # frozen: its policy brought it home
                continue
            res = robot.fit()
            self.fits += 1
            self.iterations += res.iterations
            w, why = robot.vet(res, self._z_now[i])
            robot.verdict = why
            self._count(why)
            passed.append(w is not None)
            if w is None:
                changes.append(np.inf)
                continue
            changes.append(
                np.inf
                if robot.weights is None
                else np.linalg.norm(w - robot.weights) / max(np.linalg.norm(robot.weights), 1e-300)
            )
            robot.weights = w
        if not passed:
            self.learning_wall += wallclock.perf_counter() - started
            return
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
            self.reason = (
                f"converged at t={t:.2f} s: {self._settle} refits in a row with every "
                f"robot accepted and weight change < {cfg.settle_change:g}"
            )
        self.learning_wall += wallclock.perf_counter() - started

    def _pair_argument(self, z: np.ndarray) -> np.ndarray:
        """``1/2 R^-1 B^T dV_pair/dV_i`` per robot, ``(n_robots, 2)`` (to subtract inside phi)."""
        n = z.shape[0]
        out = np.zeros((n, 2))
        if n < 2 or self.team.pair.price == 0:
            return out
        goals = self.problem.goals
        positions = z[:, :2] + goals
        _, dv = pair_values(
            positions,
            z[:, 2:],
            goals,
            self._pairs,
            self._outer,
            self.team.pair,
            acceleration=self._acceleration,
        )
        share_i, share_j = responsibility(z[:, :2], self._pairs, self.team.pair.yield_gate)
        np.add.at(out, self._pairs[:, 0], share_i[:, None] * dv)
        np.add.at(out, self._pairs[:, 1], -share_j[:, None] * dv)
        if np.any(dv):
            self.pair_active_periods += 1
        return 0.5 * out * self.problem.input_gain / self.problem.input_weight

    def _own_arguments(self, z: np.ndarray, weights: list[np.ndarray | None]) -> np.ndarray:
        """Each robot's own eq.-20 argument, ``(n_robots, 2)``; one basis call when all robots
        share a basis (the usual case).
        """
        robots = self.robots
        shared = all(r.basis == robots[0].basis for r in robots) and all(
            w is not None for w in weights
        )
        if not shared:
            return np.array(
                [r.argument(z[i : i + 1], w)[0] for i, (r, w) in enumerate(zip(robots, weights))]
            )
        _, grad = robots[0].basis.evaluate(z)  # (n, k, 4)
        w = np.array(weights)  # (n, k)
        b_grad = np.array([grad[i].T @ w[i] for i in range(len(robots))]) @ robots[0].input_matrix
        weight = np.array([r.weight for r in robots])
        return -0.5 * b_grad / weight

    def _detour_speed(
        self, z: np.ndarray, weights, own: np.ndarray, pair: np.ndarray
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
        speed = np.linalg.norm(g, axis=1)
        dist = np.linalg.norm(e, axis=1)
        ok = (speed > 1e-3) & (dist > 1e-3)
        if not np.any(ok):
            return own
        gh = g / np.where(ok, speed, 1.0)[:, None]
        eh = e / np.where(ok, dist, 1.0)[:, None]
        nh = np.stack([-gh[:, 1], gh[:, 0]], axis=1)
        op = np.sum(own * nh, axis=1)
        pp = np.sum(pair * nh, axis=1)
        w = np.clip(-2 * op * pp / np.maximum(op**2 + pp**2, 1e-12), 0.0, 1.0)
        h = self.team.pair.detour_heading
        w = w * np.clip((-np.sum(gh * eh, axis=1) + h) / (1 + h), 0.0, 1.0) * ok
        if not np.any(w > 0):
            return own
        zr = np.concatenate([e, -speed[:, None] * eh], axis=1)
        a_goal = -np.sum(self._own_arguments(zr, weights) * eh, axis=1)
        along = np.sum(own * gh, axis=1)
        new = along + w * (np.maximum(along, a_goal) - along)
        return own + (new - along)[:, None] * gh

    def _inputs(
        self,
        z: np.ndarray,
        t: float,
        *,
        probing: bool,
        weights: list[np.ndarray | None] | None = None,
    ) -> np.ndarray:
        weights_given = weights
        weights = [r.weights for r in self.robots] if weights is None else weights
        own = self._own_arguments(z, weights)
        pair = self._pair_argument(z)
        if self.team.pair.detour_speed and np.any(pair):
            own = self._detour_speed(z, weights, own, -pair)
        if weights_given is None:
            own = self._station_keeping(z, own, argument=True)
        arg = own - pair
        if probing:
            arg = arg + self._noise(t)
        bound = self.problem.input_bound
        u = saturation(arg, bound)
        if self.team.safety_filter is not None:
            u, changed = self.team.safety_filter.apply(
                u, z[:, :2] + self.problem.goals, z[:, 2:], self.problem, self.control_period
            )
            self.filter_periods += int(changed)
        return u

    def summary(self) -> ControllerReport:
        """The JSON ``learner`` block, with the team's settings and counters."""
        report = super().summary()
        out = dict(report.details)
        pair = self.team.pair
        out["time_cost"] = (
            self.team.time_accounting
            if getattr(self, "problem", None) is not None and self.problem.n_robots > 1
            else out.get("time_cost")
        )
        out["pair_term"] = {**vars(pair), "active_periods": int(self.pair_active_periods)}
        if hasattr(self, "time_shares"):
            out["time_shares"] = [float(s) for s in self.time_shares]
            out["team_time_s"] = self.team_time
        out["safety_filter"] = (
            None
            if self.team.safety_filter is None
            else {**vars(self.team.safety_filter), "periods_changed": int(self.filter_periods)}
        )
        return replace(report, details=out)

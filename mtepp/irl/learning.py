"""The team's learning state: every robot's learner, its data, its fits and one acceptance rule.

:class:`TeamLearner` holds a :class:`mtepp.irl.robot._RobotLearner` per robot over shared arrays
(the weights, :class:`mtepp.irl.robot._WeightTable`; the intervals,
:class:`mtepp.irl.intervals.ReplayBuffer`), turns the closed IRL intervals into eq. 19's data
(``int q dt`` for every robot at once), and refits online (:meth:`TeamLearner.refit`): each
unparked robot runs policy iteration on its own data and its fit is vetted
(:meth:`mtepp.irl.robot._RobotLearner.vet`); the acceptance rule (``per_robot``) decides what is
deployed:

* per robot (the team learner's default): each robot deploys its own passing fit; the team counts
  as settled after ``settle_fits`` refits in a row in which every robot passed with a weight change
  below ``settle_change``, and learning then stops;
* all or nothing: a refit is deployed only if every robot's fit passes; settled means that many
  accepted refits in a row whose policy iteration converged and whose relative policy change is
  below ``settle_change``.

Fits loop over robots (at refit times only): each robot's policy iteration stops after its own
number of iterations, and its data differ in length.
"""

from __future__ import annotations

import time as wallclock

import numpy as np

from mtepp.irl.config import IRLConfig
from mtepp.irl.intervals import ReplayBuffer
from mtepp.irl.robot import _RobotLearner, _WeightTable
from mtepp.problem import TeamProblem
from mtepp.shapes import input_cost

__all__ = ["TeamLearner"]


class TeamLearner:
    """Every robot's learner over shared arrays, the online refits and their bookkeeping.

    Parameters
    ----------
    problem : TeamProblem
    config : IRLConfig
    per_robot : bool
        The acceptance rule: per robot (``True``) or all or nothing.
    """

    def __init__(self, problem: TeamProblem, config: IRLConfig, *, per_robot: bool) -> None:
        self.config = config
        self.per_robot = per_robot
        n = problem.n_robots
        self.problem = problem
        self.buffer = ReplayBuffer(n, config.interval_steps)
        self.robots: list[_RobotLearner] = []
        for i in range(n):
            robot = _RobotLearner(problem, i, config, buffer=self.buffer)
            self.robots.append(robot)
        self.table = _WeightTable(n, self.robots[0].basis.n_features) if n else _WeightTable(0, 0)
        for robot in self.robots:
            robot._table = self.table
        if config.initial_policy == "nominal":
            for robot in self.robots:
                robot.set_prior(robot.basis.nominal_weights())
        self.time_shares = np.ones(n)
        self.fits = self.accepted = self.rejected = self.iterations = 0
        self.rejections: dict[str, int] = {}
        self.weight_change = float("nan")
        self.policy_change = float("nan")
        self.converged = False
        self.converged_at: float | None = None
        self.reason = (
            "not started" if config.learn else f"prior '{config.initial_policy}', no learning"
        )
        self.history: list[dict[str, object]] = []
        self.learning_wall = 0.0
        self._settle = 0
        self.last_fit = -np.inf

    # -- data -------------------------------------------------------------------------
    def state_costs(
        self,
        cost0: np.ndarray,
        cost1: np.ndarray,
        states: np.ndarray,
        applied: np.ndarray,
        *,
        running_cost_width: float,
    ) -> np.ndarray:
        """``int q dt`` of intervals for every robot, ``(n_intervals, n_robots)``.

        One robot: the harness's cost increment ``cost1 - cost0`` ``(n_intervals,)`` minus the
        known ``Phi`` of the ``applied`` inputs ``(n_intervals, m, n, 2)``. Several: the harness's
        integral is the team's, so each robot's own time term, the trapezoid of
        ``rho tanh(|e_i|^2 / w^2)`` over the ``states`` ``(n_intervals, m + 1, n, 4)``, times
        its share of ``rho`` (team accounting; 1 otherwise).
        """
        h = self.config.control_period
        problem = self.problem
        if problem.n_robots == 1:
            energy = input_cost(applied, problem.input_bound, problem.input_weight).sum(axis=1) * h
            return (cost1 - cost0)[:, None] - energy
        width = running_cost_width
        q = problem.rho * np.tanh(np.sum(states[..., :2] ** 2, axis=-1) / width**2)
        own = h * (q[:, :-1] + q[:, 1:]).sum(axis=1) / 2
        return own * self.time_shares

    def add(self, states: np.ndarray, inputs: np.ndarray, costs: np.ndarray) -> None:
        """Store intervals, ``(n_intervals, m + 1, n, 4)``, ``(n_intervals, m, n, 2)``,
        ``(n_intervals, n)``.
        """
        self.buffer.add(states, inputs, costs)

    def time_to_go(self, z: np.ndarray, *, tau: np.ndarray | None = None) -> None:
        """Each robot's time to go at ``z`` ``(n_robots, 4)`` (read by the stability check);
        ``tau`` ``(n_robots,)`` if the shared basis already computed it.
        """
        if tau is None:
            tau = [
                r.basis.time_to_go(z[i : i + 1, :2], z[i : i + 1, 2:])[0][0]
                for i, r in enumerate(self.robots)
            ]  # the bases differ (team time shares)
        self.table.time_to_go[:] = tau

    # -- bookkeeping ------------------------------------------------------------------
    def log_fit(self, time: float | None, *, accepted: bool, cost: float | None = None) -> None:
        """One entry of the ``history`` the summary reports (plots and logs draw it)."""
        self.history.append(
            {
                "iteration": len(self.history) + 1,
                "time_s": time,
                "policy_iterations": int(self.iterations),
                "weight_change": float(self.weight_change),
                "accepted": bool(accepted),
                "cost": cost,
            }
        )

    def count(self, verdict: str) -> None:
        """Tally one fit's verdict by its kind (the words before any number)."""
        kind = verdict.split(" ")[0] if verdict.startswith(("residual", "predicted")) else verdict
        self.rejections[kind] = self.rejections.get(kind, 0) + 1

    # -- online refits ------------------------------------------------------------------
    def _evaluate_pending(self, active: list[int]) -> None:
        """The features of every active robot's intervals stored since its last fit, in one
        basis evaluation for the team when the robots share a basis (a state's features do not
        depend on its batch, so this equals evaluating robot by robot).
        """
        robots = [self.robots[i] for i in active]
        if not robots or any(r.basis != robots[0].basis for r in robots[1:]):
            return
        pending = [r.pending_states() for r in robots]
        sizes = np.array([len(p) for p in pending])
        if not sizes.sum():
            return
        psi, grad = robots[0].basis.evaluate(np.concatenate(pending))
        ends = np.cumsum(sizes)
        for robot, size, end in zip(robots, sizes, ends):
            if size:
                robot.keep_features((psi[end - size : end], grad[end - size : end]))

    def refit(
        self,
        t: float,
        z_now: np.ndarray,
        parked: np.ndarray,
        *,
        now_features: np.ndarray | None = None,
    ) -> bool:
        """Fit every unparked robot, vet each fit and deploy by the acceptance rule.

        ``now_features``: the shared basis at ``z_now``, ``(n_robots, n_features)``, if known.
        Returns whether learning should stop (the per-robot rule settled, or the all-or-nothing
        rule settled with ``stop_when_settled``).
        """
        started = wallclock.perf_counter()
        self.last_fit = t
        active = [int(i) for i in np.flatnonzero(~np.asarray(parked))]
        self._evaluate_pending(active)
        fitted = []  # (robot, result, weights or None)
        for i in active:  # frozen robots (parked: their policy brought them home) are skipped
            robot = self.robots[i]
            res = robot.fit()
            self.fits += 1
            self.iterations += res.iterations
            here = None if now_features is None else now_features[i]
            w, why = robot.vet(res, z_now[i], now_features=here)
            robot.verdict = why
            self.count(why)
            fitted.append((robot, res, w))
        stop = self._per_robot(t, fitted) if self.per_robot else self._all(t, fitted)
        self.learning_wall += wallclock.perf_counter() - started
        return stop

    def _per_robot(self, t: float, fitted: list) -> bool:
        cfg = self.config
        changes = []
        for robot, _, w in fitted:
            if w is None:
                changes.append(np.inf)
                continue
            old = robot.weights
            changes.append(
                np.inf
                if old is None
                else np.linalg.norm(w - old) / max(np.linalg.norm(old), 1e-300)
            )
            robot.weights = w
        if not fitted:
            return False
        n_ok = sum(w is not None for _, _, w in fitted)
        if n_ok:
            self.accepted += 1
        if n_ok < len(fitted):
            self.rejected += 1
        self.weight_change = float(max(changes))
        self.log_fit(t, accepted=n_ok == len(fitted))
        settled = n_ok == len(fitted) and self.weight_change < cfg.settle_change
        self._settle = self._settle + 1 if settled else 0
        self.reason = f"fit at t={t:.2f} s: {n_ok}/{len(fitted)} robots accepted"
        if self._settle >= cfg.settle_fits:
            self.converged = True
            self.converged_at = float(t)
            self.reason = (
                f"converged at t={t:.2f} s: {self._settle} refits in a row with every "
                f"robot accepted and weight change < {cfg.settle_change:g}"
            )
            return True
        return False

    def _all(self, t: float, fitted: list) -> bool:
        cfg = self.config
        ok_all = all(w is not None for _, _, w in fitted)
        if not ok_all:
            self.rejected += 1
            self._settle = 0
            self.converged = False
            self.converged_at = None
            why = "; ".join(r.verdict for r in self.robots if r.verdict != "accepted")
            self.reason = f"fit rejected at t={t:.2f} s ({why})"
            self.log_fit(t, accepted=False)
            return False
        changes, policy_changes = [], []
        for robot, _, w in fitted:
            old = robot.weights
            if old is not None:
                changes.append(np.linalg.norm(w - old) / max(np.linalg.norm(old), 1e-300))
                policy_changes.append(robot.policy_change(old, w))
            else:
                changes.append(np.inf)
                policy_changes.append(np.inf)
        for robot, _, w in fitted:
            robot.weights = w
        self.accepted += 1
        self.weight_change = float(max(changes, default=np.nan))
        self.policy_change = float(max(policy_changes, default=np.nan))
        converged_all = all(res.converged for _, res, _ in fitted)
        settled = converged_all and self.policy_change < cfg.settle_change
        self._settle = self._settle + 1 if settled else 0
        self.reason = f"accepted fit at t={t:.2f} s"
        self.log_fit(t, accepted=True)
        self.converged = self._settle >= cfg.settle_fits
        if not self.converged:
            self.converged_at = None
            return False
        if self.converged_at is None:
            self.converged_at = float(t)
        self.reason = (
            f"converged at t={t:.2f} s: {self._settle} accepted fits in a row "
            f"with policy iteration converged and a relative policy change "
            f"below {cfg.settle_change:g}"
        )
        if cfg.stop_when_settled:
            self.reason += "; learning stopped"
            return True
        return False

"""The IRL controller acting for the runs of a lockstep batch in one call, run by run exact.

:class:`BatchedIRL` groups ``B`` :class:`mtepp.irl.controller.IRLController` s (one per run of a
batch, each reset on its own run) and acts for all of them at once. Each run keeps its own
controller: its wind estimate, disturbance observer, recorder, arrival rules, learner, fits,
acceptance decisions, time shares and report are that controller's, stepped by the same code as
alone (:meth:`~mtepp.irl.controller.IRLController.act`'s phases ``_sense``, ``_learn``,
``_applying``). What is done once for the batch is the per-period array work over its ``B N``
robots, robot ``i`` of run ``b`` at row ``b N + i``:

* the Kalman wind estimates of the runs (:class:`mtepp.estimation.kalman.KalmanWindBank`, the
  runs' filters as one array filter, each run's clock, inputs and noise estimate its own; a
  row's arithmetic is the same as alone, to the bit), and their disturbance observers
  (:meth:`mtepp.estimation.observer.DisturbanceObserver.update_together`);
* the runs' parking and home rules (:meth:`mtepp.irl.arrival.Arrival.park_together`,
  ``home_together``: each run's clocks, parked robots and answers as its own rules give them);
* the shared basis at every robot's state (one :meth:`~mtepp.irl.basis.TimeToGoBasis.
  evaluate_with_time`; a row depends on its state alone, to the bit);
* the input law (:class:`mtepp.irl.input_law.InputLaw` over the batch's robots): the own
  arguments, the pair term over the pairs *within* each run
  (:class:`mtepp.irl.neighbours.Neighbours` with ``runs = B``), the detour rule for the runs
  whose pair term acts, the parked robots' hold, each run's probing signal (zero, as ``-0.0``,
  for the runs that no longer probe), the saturation; the plan around parked robots and walls
  (``PairTerm.plan_around``) is each run's own, with its own planning state, spliced in, and
  called only for the runs whose robots it may plan for (``_BatchLaw._may_plan``, for the
  batch at once: on a map without walls, a run with a parked robot and a moving one that is
  stuck or already planning).

Every step of the law is row by row or pair by pair, so each run's inputs are the ones it gets
alone, to the bit (``tests/test_batch.py`` checks the records). The settings it cannot batch
exactly (the explicit safety filter, the obstacle term, team time shares, whose bases differ
from robot to robot) make :meth:`BatchedIRL.make` return ``None``: the harness then calls each
controller on its own.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from mtepp.estimation.kalman import KalmanWindBank, KalmanWindEstimator
from mtepp.estimation.observer import DisturbanceObserver
from mtepp.geometry import row_norms
from mtepp.interface import Observation
from mtepp.irl.arrival import Arrival
from mtepp.irl.input_law import InputLaw
from mtepp.irl.neighbours import Neighbours
from mtepp.irl.robot import _WeightTable
from mtepp.problem import TeamProblem

if TYPE_CHECKING:
    from mtepp.irl.controller import IRLController

__all__ = ["BatchedIRL"]


class _StackedProbe:
    """The runs' probing signals side by side, ``(B N, 2)``, at each row's own time."""

    def __init__(self, probes: Sequence[object]) -> None:
        first = probes[0]
        self.amplitude = first.amplitude
        self.freq = np.concatenate([p.freq for p in probes], axis=1)
        self.phase = np.concatenate([p.phase for p in probes], axis=1)
        self._norm = first._norm

    def __call__(self, t: np.ndarray) -> np.ndarray:
        # _Probe.__call__ with a time per row: the same operations, element by element
        if self.amplitude == 0:
            return np.zeros(self.freq.shape[1:])
        waves = np.sin(2 * np.pi * self.freq * t[None, :, None] + self.phase).sum(axis=0)
        return self.amplitude * waves / self._norm


def _stacked_problem(problem: TeamProblem, runs: int) -> TeamProblem:
    """``runs`` copies of ``problem``'s team side by side (goals, bounds, gains, weights)."""

    def tile(a: np.ndarray) -> np.ndarray:
        return np.tile(a, (runs, 1)) if a.ndim == 2 else np.tile(a, runs)

    stacked = TeamProblem(
        starts=tile(problem.starts),
        goals=tile(problem.goals),
        input_bound=tile(problem.input_bound),
        input_gain=tile(problem.input_gain),
        rho=problem.rho,
        beta=problem.beta,
        energy_weight=tile(problem.energy_weight),
        safety_distance=problem.safety_distance,
        repulsor_kappa=problem.repulsor_kappa,
        repulsor_delta=problem.repulsor_delta,
        robot_radius=tile(problem.robot_radius),
    )
    stacked.__dict__["input_weight"] = tile(problem.input_weight)  # R as each run fitted it
    return stacked


class _BatchLaw(InputLaw):
    """:class:`InputLaw` over the robots of ``runs`` runs, with the per-run parts: which runs
    probe, which runs' pair term acted this period, the detour rule only where it acts.
    """

    runs: int
    team_size: int
    probing_rows: np.ndarray
    active_runs: np.ndarray
    run_laws: list[InputLaw]

    def noise(self, t: np.ndarray) -> np.ndarray:
        noise = super().noise(t)
        # -0.0 is the exact identity of +: a run that does not probe keeps its argument
        return np.where(self.probing_rows[:, None], noise, -0.0)

    def pair_argument(self, z: np.ndarray) -> np.ndarray:
        # InputLaw.pair_argument, with the pair term's activity counted per run
        self.active_runs = np.zeros(self.runs, dtype=bool)
        return super().pair_argument(z)

    def _count_activity(self, pairs: np.ndarray, dv: np.ndarray) -> None:
        acting = np.any(dv != 0, axis=1)  # np.any(dv) of each run, NaN included
        self.active_runs[pairs[acting, 0] // self.team_size] = True

    def plan_around(self, z: np.ndarray) -> np.ndarray | None:
        # each run's own plan (its parked robots, its planning state and count), spliced; the
        # runs that cannot be given a plan are found for the whole batch first (_may_plan)
        n = self.team_size
        read = None
        may = self._may_plan(z)
        for b, law in enumerate(self.run_laws):
            if not may[b]:  # what law.plan_around does for such a run, without its geometry
                law.planning = np.zeros(n, dtype=bool)
                law.planner.by_map = np.zeros(n, dtype=bool)
                continue
            rows = slice(b * n, (b + 1) * n)
            virtual = law.plan_around(z[rows])
            if virtual is not None:
                if read is None:
                    read = z.copy()
                read[rows] = virtual
        return read

    def _may_plan(self, z: np.ndarray) -> np.ndarray:
        """Per run, ``(runs,)``: whether its :meth:`InputLaw.plan_around` may give a robot a
        plan (then it is called); ``False`` only where it certainly gives none and has only
        to clear the run's planning state.

        :meth:`InputLaw.plan_around` returns at once for a run without a planner or with
        every robot parked (``True`` here: it changes nothing). Otherwise
        :meth:`mtepp.irl.plan_around.PlanAround.headings` plans only for an unparked robot
        that is allowed (already planning, or stuck: its progress below ``plan_progress``) or
        whose straight path a wall of the map blocks, or crosses a gap between two parked
        robots (``PlanAround.gap_fraction``); without walls, a run with no parked robot, or
        with no allowed unparked one and no two parked robots that may form a gap
        (:meth:`~mtepp.irl.plan_around.PlanAround.gap_pairs`), gets no plan (its ``planning``
        and ``by_map`` are all false). The progress is computed here as
        there, row by row, and compared with a margin, so a doubtful run is left to its own
        call.
        """
        n, runs = self.team_size, self.runs
        may = np.ones(runs, dtype=bool)
        first = self.run_laws[0]
        if first.planner is None or first.planner.obstacles:
            return may
        parked = self.parked.reshape(runs, n)
        planning = np.concatenate([law.planning for law in self.run_laws]).reshape(runs, n)
        dist = row_norms(z[:, :2])
        progress = -np.sum(z[:, :2] * z[:, 2:], axis=1) / np.maximum(dist, 1e-9)
        level = first.pair.plan_progress
        stuck = ~(progress >= level + 1e-9 * (1.0 + abs(level)))  # NaN counts as stuck
        allowed = (planning | stuck.reshape(runs, n)) & ~parked
        every = parked.all(axis=1)
        # a gap needs two parked robots that may form one (PlanAround.gap_pairs, from the goals)
        pairs = first.planner.gap_pairs()
        gaps = np.einsum("bi,ij,bj->b", parked, pairs, parked) > 0 if pairs.any() else False
        return every | (parked.any(axis=1) & (allowed.any(axis=1) | gaps))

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
        # alone, a run applies the rule only when its pair argument is not all zero
        acts = np.any(pair.reshape(self.runs, -1) != 0, axis=1)
        if np.all(acts):
            return super().detour_speed(z, weights, has, own, pair, shared=shared)
        rows = np.repeat(acts, self.team_size)
        out = own.copy()
        # whole runs: a row's robot is its index modulo the team size, as in the full batch
        out[rows] = super().detour_speed(
            z[rows], weights[rows], has[rows], own[rows], pair[rows], shared=shared
        )
        return out


class BatchedIRL:
    """Acts for several :class:`~mtepp.irl.controller.IRLController` runs at once (module
    docstring); build it with :meth:`make`.

    Parameters
    ----------
    controllers : sequence of IRLController
        Each reset on its own run of one problem, with equal settings.
    """

    def __init__(self, controllers: Sequence[IRLController]) -> None:
        self.controllers = list(controllers)
        first = self.controllers[0]
        self.problem = first.problem
        self.n_robots = first.problem.n_robots
        self._laws: dict[tuple[int, ...], _BatchLaw] = {}
        self._first = first
        self._bank: KalmanWindBank | None = None

    @classmethod
    def make(cls, controllers: Sequence[IRLController]) -> BatchedIRL | None:
        """The group, or ``None`` when these controllers cannot be batched exactly: not reset,
        an input law of another class, different problems or settings, the
        safety filter, the obstacle term, team time shares, or robots that do not share one
        basis.
        """
        controllers = list(controllers)
        if not controllers or not all(hasattr(c, "law") for c in controllers):
            return None
        first = controllers[0]
        if type(first.law) is not InputLaw:
            return None  # a law of its own acts run by run
        team, problem = first.team, first.problem
        if team is not None and (
            team.safety_filter is not None
            or team.time_accounting == "team"
            or (team.obstacle_term is not None and problem.obstacles)
        ):
            return None
        for c in controllers:
            if c.config != first.config or c.team != team or not c.law.shared:
                return None
            if c.law.has_map_terms or c.law.safety_filter is not None:  # the map's terms
                return None
            if not _same_problem(c.problem, problem):
                return None
            if c.robots[0].basis != first.robots[0].basis:
                return None
        return cls(controllers)

    def _law(self, members: tuple[int, ...]) -> _BatchLaw:
        """The batch law of the runs ``members`` (made once per set of runs)."""
        law = self._laws.get(members)
        if law is not None:
            return law
        runs = len(members)
        controllers = [self.controllers[m] for m in members]
        first = controllers[0].law
        robots = [r for c in controllers for r in c.robots]
        stacked = _stacked_problem(self.problem, runs)
        table = _WeightTable(runs * self.n_robots, robots[0].basis.n_features)
        law = _BatchLaw(
            stacked,
            robots,
            table,
            _StackedProbe([c.law.probe for c in controllers]),
            initial_gains=first.gains,
            park_gain=first.park_gain,
            park_damping=first.park_damping,
            pair=None,
            safety_filter=None,
            control_period=first.control_period,
            team_product=first.team_product,
        )
        law.pair = first.pair  # already in metres for r_s
        law.stop = first.stop  # the stop barrier's too (StopBarrier.at_safety_distance)
        law.planner = None  # each run plans on its own (_BatchLaw.plan_around)
        law.runs, law.team_size = runs, self.n_robots
        law.run_laws = [c.law for c in controllers]
        if first.neighbours is not None:
            law.neighbours = Neighbours(
                self.problem, first.pair, tree_above=first.neighbours.tree_above, runs=runs
            )
        self._laws = {members: law}  # the runs only ever leave: keep the current set's
        return law

    def act(self, members: Sequence[int], observations: Sequence[Observation]) -> list[np.ndarray]:
        """Inputs ``(n_robots, 2)`` of the runs ``members`` (indices into the controllers),
        for their ``observations``, in that order; each equal to that run's
        :meth:`~mtepp.irl.controller.IRLController.act`.
        """
        controllers = [self.controllers[m] for m in members]
        zs = self._sense(controllers, observations)
        if not all(c.law.shared for c in controllers):  # a basis changed: each alone
            return [c._after_sense(o, z) for c, o, z in zip(controllers, observations, zs)]
        n = self.n_robots
        z_all = np.concatenate(zs)
        learning = [c.learning for c in controllers]
        grad = None
        if any(learning):
            basis = self._first.robots[0].basis
            tau, psi, grad = basis.evaluate_with_time(z_all)
            learners = [b for b in range(len(controllers)) if learning[b]]
            for b in learners:  # IRLController._learn, in its two parts
                rows = slice(b * n, (b + 1) * n)
                controllers[b]._learn_record(observations[b], zs[b], tau=tau[rows].copy())
            due = [b for b in learners if controllers[b]._refit_due(observations[b].time)]
            if len(due) > 1:
                _pending_features([controllers[b] for b in due], basis)
            for b in learners:
                rows = slice(b * n, (b + 1) * n)
                controllers[b]._learn_refit(observations[b], zs[b], psi=psi[rows].copy())
        law = self._law(tuple(members))
        law.table.values = np.concatenate([c.law.table.values for c in controllers])
        law.table.has = np.concatenate([c.law.table.has for c in controllers])
        law.parked = np.concatenate([c.law.parked for c in controllers])
        probing = np.array([c._probing for c in controllers])
        law.probing_rows = np.repeat(probing, n)
        law.active_runs = np.zeros(len(members), dtype=bool)
        times = np.repeat([float(o.time) for o in observations], n)
        u_all = law(z_all, times, probing=bool(np.any(probing)), grad=grad)
        out = []
        for b, (c, o) in enumerate(zip(controllers, observations)):
            if c.law.pair is not None and law.active_runs[b]:
                c.law.pair_active_periods += 1
            out.append(c._applying(u_all[b * n : (b + 1) * n].copy(), o))
        return out

    def _filters(self, controllers: Sequence[IRLController]) -> KalmanWindBank | None:
        """The bank that holds every controller's Kalman filter (joined once), or ``None``
        when they do not use that filter.
        """
        bank = self._bank
        if bank is not None and all(c.estimator._bank is bank for c in controllers):
            return bank
        if not all(type(c.estimator) is KalmanWindEstimator for c in self.controllers):
            return None
        self._bank = KalmanWindBank.join([c.estimator for c in self.controllers])
        return self._bank

    def _sense(
        self, controllers: Sequence[IRLController], observations: Sequence[Observation]
    ) -> list[np.ndarray]:
        """Each run's :meth:`~mtepp.irl.controller.IRLController._sense`, the wind estimates
        of all the runs in one update of their bank.
        """
        bank = self._filters(controllers)
        n = self.n_robots
        shape = (n, 2)
        if bank is None or not all(
            np.shape(o.positions) == shape and np.shape(o.velocities) == shape for o in observations
        ):  # each alone (a bad observation raises there)
            return [c._sense(o) for c, o in zip(controllers, observations)]
        for c, o in zip(controllers, observations):
            c._sense_shares(o)
        times = [float(o.time) for o in observations]
        velocities = np.concatenate([o.velocities for o in observations]).astype(float, copy=False)
        winds = bank.update(
            [c.estimator._run for c in controllers],
            times,
            np.concatenate([o.positions for o in observations]).astype(float, copy=False),
            velocities,
        )
        observers = [c.observer for c in controllers]
        observed = all(type(o) is DisturbanceObserver for o in observers)
        if observed:
            applied = [c._applied for c in controllers]
            observed = DisturbanceObserver.update_together(observers, times, velocities, applied)
        filtered = bank.filtered([c.estimator._run for c in controllers])  # (L, V) of the rows
        zs = [
            c._sense_wind(
                o,
                winds[b * n : (b + 1) * n],
                observed=observed,
                filtered=(filtered[0][b * n : (b + 1) * n], filtered[1][b * n : (b + 1) * n]),
                arrive=False,
            )
            for b, (c, o) in enumerate(zip(controllers, observations))
        ]
        self._arrive(controllers, times, zs)
        return zs

    @staticmethod
    def _arrive(
        controllers: Sequence[IRLController], times: Sequence[float], zs: Sequence[np.ndarray]
    ) -> None:
        """The arrival rules of every run (its ``_park``, then its ``_home`` where it still
        learns online), each rule applied to all the runs at once
        (:meth:`~mtepp.irl.arrival.Arrival.park_together`, ``home_together``).
        """
        arrivals = [c.arrival for c in controllers]
        every = Arrival.park_together(arrivals, np.array(times), np.concatenate(zs)).tolist()
        for b, c in enumerate(controllers):
            c._park(times[b], zs[b], every=every[b])
        homing = [b for b, c in enumerate(controllers) if c._homing()]
        if not homing:
            return
        home = Arrival.home_together(
            [arrivals[b] for b in homing],
            np.array([times[b] for b in homing]),
            np.concatenate([zs[b] for b in homing]),
        ).tolist()
        for b, at_home in zip(homing, home):
            controllers[b]._home(times[b], at_home)


def _pending_features(controllers: Sequence[IRLController], basis: object) -> None:
    """Before the refits of ``controllers`` (each due now): the basis features of every
    unparked robot's intervals stored since its last fit, in one evaluation over the runs
    (what :meth:`mtepp.irl.learning.TeamLearner.refit` would evaluate run by run; a state's
    features do not depend on its batch, so each refit then finds them kept).
    """
    robots = []
    for c in controllers:
        active = np.flatnonzero(~np.asarray(c.arrival.parked))
        robots += [c.learner.robots[int(i)] for i in active]
    if not robots or any(r.basis != basis for r in robots):
        return  # each refit evaluates its own
    pending = [r.pending_states() for r in robots]
    sizes = np.array([len(p) for p in pending])
    if not sizes.sum():
        return
    psi, grad = basis.evaluate(np.concatenate(pending))
    ends = np.cumsum(sizes)
    for robot, size, end in zip(robots, sizes, ends):
        if size:
            robot.keep_features((psi[end - size : end], grad[end - size : end]))


def _same_problem(a: TeamProblem, b: TeamProblem) -> bool:
    """Whether two problems are the same team (the batch law tiles one of them)."""
    if a is b:
        return True
    arrays = ("starts", "goals", "input_bound", "input_gain", "energy_weight", "robot_radius")
    return (
        a.n_robots == b.n_robots
        and all(np.array_equal(getattr(a, k), getattr(b, k)) for k in arrays)
        and (a.rho, a.beta, a.safety_distance) == (b.rho, b.beta, b.safety_distance)
        and (a.repulsor_kappa, a.repulsor_delta) == (b.repulsor_kappa, b.repulsor_delta)
        and a.obstacles == b.obstacles
    )

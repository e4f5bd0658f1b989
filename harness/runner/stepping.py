"""The per-period machinery of a run: the controller contract's checks, the period stepper
that holds inputs and integrates the running costs, the watch that feeds the safety monitor
the samples that can change its report (found with a sweep-and-prune broadphase), the arrival
clock, and the resettable simulator episodic learners get.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from harness.scenario import Scenario
from harness.wind import Wind
from harness.world import World
from harness.world.safety import SafetyMonitor
from mtepp.cost import RunningCost
from mtepp.interface import ControllerReport, EpisodeSetup, Observation, Rollout
from mtepp.shapes import repulsor_reach

__all__ = [
    "ControllerError",
    "HarnessSimulator",
    "PeriodStepper",
    "SeparationWatch",
    "candidate_pairs",
    "checked_inputs",
    "checked_report",
    "checked_setup",
    "physics_steps",
    "update_arrivals",
    "update_reached",
]


class ControllerError(RuntimeError):
    """A controller broke the interface (wrong shape, non-finite inputs, bad period)."""


def physics_steps(controller_period: float, timestep: float, name: str) -> int:
    """Physics steps per control period, or a :class:`ControllerError` if not a whole number."""
    ratio = controller_period / timestep
    steps = int(round(ratio))
    if steps < 1 or abs(ratio - steps) > 1e-6:
        raise ControllerError(
            f"controller '{name}': control_period {controller_period:g} s must be an integer "
            f"multiple of the physics timestep {timestep:g} s"
        )
    return steps


def checked_setup(setup: object, name: str) -> EpisodeSetup:
    """What ``reset`` returned, or a :class:`ControllerError` saying what it must return."""
    if not isinstance(setup, EpisodeSetup) or not isinstance(setup.running_cost, RunningCost):
        raise ControllerError(
            f"controller '{name}': reset() returned {type(setup).__name__}, not a "
            "mtepp.interface.EpisodeSetup(control_period=..., running_cost=RunningCost(...)) "
            "(the harness integrates that cost and calls act every control period)"
        )
    return setup


def checked_report(report: object, name: str) -> ControllerReport:
    """What ``summary`` returned, or a :class:`ControllerError` saying what it must return."""
    if not isinstance(report, ControllerReport):
        raise ControllerError(
            f"controller '{name}': summary() returned {type(report).__name__}, not a "
            "mtepp.interface.ControllerReport(mode=..., details={...})"
        )
    return report


def checked_inputs(inputs: object, bound: np.ndarray, name: str, time: float) -> np.ndarray:
    """The controller's inputs as ``(n_robots, 2)`` floats, or a :class:`ControllerError`: the
    shape, finiteness and ``|u| <= U_M`` (eq. 3) are the controller's part of the contract.
    """
    array = np.asarray(inputs, dtype=float)
    if array.shape != bound.shape:
        raise ControllerError(
            f"controller '{name}' returned inputs of shape {array.shape} at t = {time:.2f} s; "
            f"expected {bound.shape}"
        )
    if not np.all(np.isfinite(array)):
        raise ControllerError(f"controller '{name}' returned non-finite inputs at t = {time:.2f} s")
    excess = np.abs(array) - bound
    if np.any(excess > 1e-9 * bound):
        robot, axis = np.unravel_index(int(np.argmax(excess)), bound.shape)
        raise ControllerError(
            f"controller '{name}' returned |u| = {abs(array[robot, axis]):.6g} for robot "
            f"{robot + 1} ({'xy'[axis]}) at t = {time:.2f} s, above its bound U_M = "
            f"{bound[robot, axis]:g} (the motor's ctrlrange); saturate the inputs (eq. 15)"
        )
    return array


class PeriodStepper:
    """The per-period bookkeeping of one run through a :class:`World`: physics steps with the
    inputs held, both running costs integrated, the observation the controller gets.

    Parameters
    ----------
    world : World
    declared : RunningCost
        The controller's running cost, integrated into ``Observation.cost_integral``.
    paper : RunningCost
        Eq. 4 as printed, whose terms a run reports.
    """

    def __init__(self, world: World, declared: RunningCost, paper: RunningCost) -> None:
        self.world = world
        self.declared, self.paper = declared, paper
        self.same_time = (declared.time_cost, declared.goal_width) == (
            paper.time_cost,
            paper.goal_width,
        )
        self.same_collision = declared.beta == paper.beta
        problem = world.scenario.problem
        self.pairs = problem.pairs
        self._pair_i, self._pair_j = self.pairs[:, 0], self.pairs[:, 1]
        self.radius = problem.robot_radius
        # eq. 11's pairs farther apart than this (centres, m) add exactly 0 to the cost
        self._cost_reach = repulsor_reach(*problem.repulsor_shape) + 2 * float(
            np.max(self.radius, initial=0.0)
        )
        self.cost_integral = 0.0
        self.paper_terms = np.zeros(3)

    def period(
        self, inputs: np.ndarray, substeps: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Hold ``inputs`` for ``substeps`` physics steps and integrate both running costs
        (trapezoid in the state terms; the input term is constant over the period).

        Returns the times ``(substeps,)``, positions and ground velocities
        ``(substeps, n_robots, 2)`` after each physics step.
        """
        world = self.world
        dt = world.timestep
        positions = np.empty((substeps + 1, *inputs.shape))
        ground = np.empty((substeps, *inputs.shape))
        times = np.empty(substeps)
        positions[0] = world.positions
        world.advance(inputs, positions[1:], ground, times)
        weights = np.full(substeps + 1, dt)
        weights[[0, -1]] = 0.5 * dt
        duration = substeps * dt
        pairs = self._cost_pairs(positions)
        time_term, collision_term = self.paper.state_terms(positions, pairs=pairs)
        # Phi(U) depends on the problem only, so both costs share it; the others when equal
        energy = float(self.paper.energy(inputs)) * duration
        self.paper_terms += [weights @ time_term, energy, weights @ collision_term]
        if not self.same_time:
            time_term = self.declared.time_term(positions)
        if not self.same_collision:
            collision_term = self.declared.collision_term(positions, pairs=pairs)
        self.cost_integral += float(weights @ (time_term + collision_term)) + energy
        return times, positions[1:], ground

    def _cost_pairs(self, positions: np.ndarray) -> np.ndarray | None:
        """The pairs within the repulsor's reach at some sample of the period, ``(m, 2)``
        (from :func:`candidate_pairs`); ``None`` (all pairs) for small teams, where the
        broadphase costs more than it saves.
        """
        if len(self.pairs) <= SeparationWatch.BRUTE_FORCE_PAIRS:
            return None
        i, j = candidate_pairs(positions.min(axis=0), positions.max(axis=0), self._cost_reach)
        return np.stack([i, j], axis=1)

    def observation(self) -> Observation:
        """What the robots sense now, with the declared cost integrated so far."""
        world = self.world
        return Observation(
            time=world.time,
            positions=world.positions,
            velocities=world.velocities,
            cost_integral=self.cost_integral,
        )

    def separations(self, positions: np.ndarray) -> np.ndarray:
        """Surface distance of each pair, ``(n_pairs,)``, at ``positions`` ``(n_robots, 2)``."""
        i, j = self._pair_i, self._pair_j
        offsets = positions[i] - positions[j]  # np.sqrt(np.add.reduce(...)) is np.linalg.norm
        return np.sqrt(np.add.reduce(offsets * offsets, axis=1)) - self.radius[i] - self.radius[j]


def candidate_pairs(
    lower: np.ndarray, upper: np.ndarray, reach: float
) -> tuple[np.ndarray, np.ndarray]:
    """The pairs of axis-aligned boxes that are within ``reach`` of each other on both axes
    (sweep and prune along x, then a test on y): ``O(n log n + k)`` for ``k`` candidates.

    Parameters
    ----------
    lower, upper : (n, 2) arrays
        Corners of each box.
    reach : float
        Largest gap (m) between two boxes, per axis, for the pair to be a candidate.

    Returns
    -------
    (i, j) : two ``(k,)`` integer arrays
        With ``i < j``, in no particular order; a superset of the pairs whose boxes are closer
        than ``reach`` (boxes ``reach`` or more apart on an axis are left out).
    """
    n = len(lower)
    order = np.argsort(lower[:, 0], kind="stable")
    start_x, end_x = lower[order, 0], upper[order, 0]
    stop = np.searchsorted(start_x, end_x + reach, side="right")
    counts = np.maximum(stop - np.arange(1, n + 1), 0)
    total = int(counts.sum())
    if total == 0:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty
    first = np.repeat(np.arange(n), counts)
    offsets = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    second = first + 1 + offsets
    a, b = order[first], order[second]
    keep = (lower[b, 1] - upper[a, 1] < reach) & (lower[a, 1] - upper[b, 1] < reach)
    a, b = a[keep], b[keep]
    return np.minimum(a, b), np.maximum(a, b)


class SeparationWatch:
    """Hands a :class:`~harness.world.safety.SafetyMonitor` the samples that can change its
    report and skips the others (the same report, far less FCL work).

    The monitor's state changes only at samples within ``r_s``, below its running minimum, or
    ending a violation (robot pairs of disc robots; a monitor that ``needs_every_sample``,
    with obstacles or shaped robots, gets every sample). Each period the robots' swept boxes
    go through :func:`candidate_pairs` with the reach ``max(r_s, lowest)``; exact distances of those
    pairs at every sample find the samples to hand over. Pairs left out are farther apart than
    that reach at every sample, so they change nothing (``slack`` covers rounding between
    numpy and the monitor). Of a stretch of samples that only lower the running minimum
    (outside ``r_s``, no violation open), only those within ``slack`` of the stretch's lowest
    are handed over, at its end: the others cannot be the monitor's minimum. Non-finite
    positions go to the monitor sample by sample (it validates them).

    Parameters
    ----------
    monitor : SafetyMonitor
    radius : (n_robots,) array
        Robot radii, m.
    safety_distance : float
        ``r_s``, m.
    """

    def __init__(self, monitor: SafetyMonitor, radius: np.ndarray, safety_distance: float) -> None:
        self.monitor = monitor
        self.radius = np.asarray(radius, dtype=float)
        self.safety_distance = float(safety_distance)
        self.slack = 1e-9 * max(1.0, self.safety_distance)
        self.lowest, self.inside = np.inf, True
        self._pairs = np.triu_indices(len(self.radius), k=1)
        self._pair_radii = self.radius[self._pairs[0]] + self.radius[self._pairs[1]]

    BRUTE_FORCE_PAIRS = 28
    """Up to this many pairs (8 robots) every pair is measured: cheaper than the broadphase."""

    def nearest(self, positions: np.ndarray, reach: float) -> np.ndarray:
        """The smallest separation at each sample over the pairs closer than ``reach``,
        ``(n_samples,)`` for ``positions`` ``(n_samples, n_robots, 2)``; ``inf`` where no pair
        is that close (exact below ``reach``).
        """
        radius = self.radius
        if np.isfinite(reach) and len(self._pair_radii) > self.BRUTE_FORCE_PAIRS:
            i, j = candidate_pairs(
                positions.min(axis=0) - radius[:, None],
                positions.max(axis=0) + radius[:, None],
                reach,
            )
            pair_radii = radius[i] + radius[j]
        else:
            (i, j), pair_radii = self._pairs, self._pair_radii
        if not len(i):
            return np.full(len(positions), np.inf)
        offsets = positions[:, i] - positions[:, j]
        return (np.sqrt((offsets * offsets).sum(axis=2)) - pair_radii).min(axis=1)

    @property
    def measured(self) -> bool:
        """Whether :meth:`__call__` reads :meth:`nearest` with every pair measured (a team of
        at least two disc robots, at most :attr:`BRUTE_FORCE_PAIRS` pairs, a monitor that does
        not need every sample): then the separations of a period, computed elsewhere the same
        way, tell whether the call changes anything (:meth:`changes`).
        """
        return (
            2 <= len(self.radius)
            and len(self._pair_radii) <= self.BRUTE_FORCE_PAIRS
            and not self.monitor.needs_every_sample
        )

    def changes(self, nearest: np.ndarray) -> bool:
        """Whether a period whose finite samples have the smallest separations ``nearest``
        ``(n_samples,)`` (:meth:`nearest`'s) can change the monitor or this watch: ``False``
        when no violation is open and every sample is outside ``r_s`` and not below the
        running minimum, by ``slack`` (then :meth:`__call__` hands nothing over and keeps its
        state).
        """
        level = max(self.safety_distance, self.lowest) + self.slack
        return self.inside or not bool(np.all(nearest >= level))

    def __call__(
        self, times: np.ndarray, positions: np.ndarray, nearest: np.ndarray | None = None
    ) -> None:
        """Watch one period's samples: ``times`` ``(n_samples,)``, ``positions``
        ``(n_samples, n_robots, 2)``; ``nearest``: their :meth:`nearest`, if already
        computed (finite positions, a :attr:`measured` team).
        """
        monitor, slack, r_s = self.monitor, self.slack, self.safety_distance
        if nearest is None and (
            len(self.radius) < 2
            or monitor.needs_every_sample  # obstacles (checked between samples) or shaped robots
            or not np.all(np.isfinite(positions))
        ):
            for t, p in zip(times, positions):  # the monitor validates every sample
                monitor.update(float(t), p)
            return
        if nearest is None:
            nearest = self.nearest(positions, max(r_s, self.lowest) + slack)
        nearest = nearest.tolist()
        # samples that only lower the running minimum (outside r_s, no violation open) are
        # handed over at the end of their stretch, only those within slack of its lowest: the
        # monitor's minimum, pair and time are the same (the others cannot be its minimum)
        stretch: list[int] = []

        def hand_over() -> None:
            if stretch:
                floor = min(nearest[k] for k in stretch) + slack
                for k in stretch:
                    if nearest[k] <= floor:
                        monitor.update(float(times[k]), positions[k])
                stretch.clear()

        for k, d in enumerate(nearest):
            near = d < r_s + slack
            if self.inside or near:
                hand_over()
                monitor.update(float(times[k]), positions[k])
                self.lowest, self.inside = min(self.lowest, d), near
            elif d < self.lowest + slack:
                stretch.append(k)
                self.lowest = min(self.lowest, d)
        hand_over()


def update_arrivals(held_since: np.ndarray, times: np.ndarray, arrived: np.ndarray) -> None:
    """Update in place when each robot has been holding at its goal since (``nan``: not now).

    Parameters
    ----------
    held_since : (n_robots,) array
        Start of each robot's current stretch at its goal, ``nan`` if it is not there.
    times : (n_samples,) array
        The period's sample times.
    arrived : (n_samples, n_robots) bool array
        Whether each robot is at its goal (close and slow) at each sample.

    A robot at its goal at every sample keeps its start (or starts now); one that is not at the
    last sample is ``nan``; otherwise its stretch starts after its last sample away.
    """
    away = ~arrived
    n_samples = len(times)
    ever_away = away.any(axis=0)
    last_away = n_samples - 1 - np.argmax(away[::-1], axis=0)  # valid where ever_away
    start_now = ~ever_away & np.isnan(held_since)
    held_since[start_now] = times[0]
    left = ever_away & (last_away == n_samples - 1)
    held_since[left] = np.nan
    back = ever_away & ~left
    held_since[back] = times[last_away[back] + 1]


class HarnessSimulator:
    """Episodes on demand in a copy of the world (the :class:`mtepp.interface.Simulator`
    that episodic learners get); the wind stays hidden inside the world.
    """

    def __init__(self, scenario: Scenario, wind: Wind, *, coupling: str) -> None:
        self.world = World(scenario, wind, coupling=coupling)
        self.paper_cost = RunningCost.from_problem(scenario.problem)
        self.episodes = 0

    def rollout(
        self,
        policy: Callable[[Observation], np.ndarray],
        *,
        duration: float,
        control_period: float,
        running_cost: RunningCost,
        positions: np.ndarray | None = None,
        velocities: np.ndarray | None = None,
    ) -> Rollout:
        """Run ``policy`` from a state (default: the start) for ``duration`` seconds."""
        world = self.world
        world.reset(positions, velocities)
        self.episodes += 1
        substeps = physics_steps(control_period, world.timestep, "simulator policy")
        episode = PeriodStepper(world, running_cost, running_cost)
        bound = world.scenario.problem.input_bound
        n = len(bound)
        steps = int(round(duration / control_period))
        observations = [episode.observation()]
        inputs = np.zeros((steps, n, 2))
        for k in range(steps):
            inputs[k] = checked_inputs(
                policy(observations[-1]), bound, "simulator policy", world.time
            )
            episode.period(inputs[k], substeps)
            observations.append(episode.observation())
        return Rollout(
            times=np.array([o.time for o in observations]),
            positions=np.array([o.positions for o in observations]),
            velocities=np.array([o.velocities for o in observations]),
            inputs=inputs,
            cost_integrals=np.array([o.cost_integral for o in observations]),
        )


def update_reached(
    reached_at: np.ndarray,
    drift: np.ndarray,
    times: np.ndarray,
    distance: np.ndarray,
    arrived: np.ndarray,
) -> None:
    """Update in place when each robot first reached its goal and how far from it it has been
    since (the measure of a robot that arrived and was pushed away again).

    Parameters
    ----------
    reached_at : (n_robots,) array
        The first sample time at its goal (close and slow), ``nan`` until then.
    drift : (n_robots,) array
        The largest distance from the goal at any sample from ``reached_at`` on, m (``nan``
        until reached).
    times : (n_samples,) array
        The period's sample times.
    distance : (n_samples, n_robots) array
        Each robot's distance from its goal at each sample, m.
    arrived : (n_samples, n_robots) bool array
        Whether each robot is at its goal (close and slow) at each sample.
    """
    already = ~np.isnan(reached_at)
    first = np.argmax(arrived, axis=0)
    new = ~already & arrived.any(axis=0)
    reached_at[new] = times[first[new]]
    start = np.where(already, 0, np.where(new, first, len(times)))
    counted = np.arange(len(times))[:, None] >= start[None, :]
    if np.any(counted):
        farthest = np.where(counted, distance, -np.inf).max(axis=0)
        drift[:] = np.where(already | new, np.fmax(drift, farthest), drift)

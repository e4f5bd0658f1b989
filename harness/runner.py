"""Episodes: a controller drives a scenario's robots through the world, everything measured.

:func:`run_episode` is the one way to run a controller; the CLI, the benchmarks and the Monte
Carlo suites call it. Per physics step it applies the wind, integrates the running costs,
updates the safety monitor and the arrival test; per control period it hands the controller
an :class:`~mtepp.interface.Observation` and takes its inputs.
"""

from __future__ import annotations

import time as wallclock
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from harness.scenario import Scenario
from harness.wind import DisturbanceSpec, Wind, parse_disturbance
from harness.world import World
from harness.world.safety import SafetyMonitor, SafetyReport
from mtepp.cost import RunningCost, arrival_cost
from mtepp.interface import Controller, ControllerReport, EpisodeSetup, Observation, Rollout

__all__ = [
    "ARRIVAL_RADIUS",
    "ARRIVAL_SPEED",
    "ControllerError",
    "EpisodeResult",
    "HarnessSimulator",
    "PeriodSample",
    "PeriodStepper",
    "RunSettings",
    "Trajectory",
    "run_episode",
]

ARRIVAL_RADIUS = 1.0
"""Metres from the goal within which a robot may count as arrived."""
ARRIVAL_SPEED = 0.1
"""Speed over ground (m/s) below which a robot may count as arrived."""


class ControllerError(RuntimeError):
    """A controller broke the interface (wrong shape, non-finite inputs, bad period)."""


@dataclass(frozen=True)
class RunSettings:
    """How an episode runs.

    Attributes
    ----------
    duration : float
        Simulated seconds.
    coupling : {"current", "force"}
        How the wind acts (see :mod:`harness.world`).
    """

    duration: float = 80.0
    coupling: str = "current"

    def __post_init__(self) -> None:
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"duration must be a positive number of seconds; got {self.duration}")


@dataclass(frozen=True, eq=False)
class Trajectory:
    """What happened, sampled at every control period (``K`` periods).

    Attributes
    ----------
    times : (K + 1,) array
    positions, velocities, ground_velocities, wind : (K + 1, n_robots, 2) arrays
        ``velocities`` as sensed; ``wind`` is the harness's truth, never shown to controllers.
    inputs : (K, n_robots, 2) array
        Held on ``[times[k], times[k+1])``.
    separations : (K + 1, n_pairs) array
        Surface distance of each pair (``problem.pairs`` order).
    cost_terms : (K + 1, 3) array
        Cumulative integrals of eq. 4's time, energy and collision terms (paper form).
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    ground_velocities: np.ndarray
    wind: np.ndarray
    inputs: np.ndarray
    separations: np.ndarray
    cost_terms: np.ndarray

    def save(self, path: str) -> None:
        """Write all arrays to an ``.npz`` file."""
        np.savez_compressed(path, **{k: getattr(self, k) for k in self.__dataclass_fields__})


@dataclass(frozen=True, eq=False)
class PeriodSample:
    """The state at the end of one control period, handed to observers as the run goes
    (renderers, loggers), so a log is complete up to the moment a run stops.

    Attributes
    ----------
    index : int
        Sample number, 0 at ``time = 0``.
    time : float
    positions, velocities, ground_velocities, wind : (n_robots, 2) arrays
    inputs : (n_robots, 2) array or None
        Inputs held over the period that just ended (``None`` for the first sample).
    separations : (n_pairs,) array
    cost_terms : (3,) array
        Cumulative time, energy and collision integrals of eq. 4 (paper form).
    """

    index: int
    time: float
    positions: np.ndarray
    velocities: np.ndarray
    ground_velocities: np.ndarray
    wind: np.ndarray
    inputs: np.ndarray | None
    separations: np.ndarray
    cost_terms: np.ndarray


@dataclass(frozen=True, eq=False)
class EpisodeResult:
    """The measured outcome of one episode; :meth:`to_dict` is the JSON of ``mtepp run``."""

    scenario: str
    controller: str
    disturbance: dict[str, object]
    robots: tuple[str, ...]
    arrival_times: tuple[float | None, ...]
    j_team: float
    j_per_robot: float | None
    v: float
    cost_terms: dict[str, float]
    safety: SafetyReport
    max_abs_u: float
    input_bound: float
    duration: float
    seed: int | None
    learner: dict[str, object]
    wall_time_s: float
    trajectory: Trajectory = field(repr=False)

    @property
    def arrived(self) -> tuple[bool, ...]:
        """Per robot, whether it arrived (and stayed) by the harness's rule."""
        return tuple(t is not None for t in self.arrival_times)

    @property
    def finite_costs(self) -> bool:
        """``J_team``, ``J_per_robot`` (when defined), ``V`` and its terms are all finite."""
        values = [self.j_team, self.v, *self.cost_terms.values()]
        if self.j_per_robot is not None:
            values.append(self.j_per_robot)
        return bool(np.all(np.isfinite(np.asarray(values, dtype=float))))

    @property
    def success(self) -> bool:
        """Every robot arrived, the safety distance was never crossed and every cost is finite
        (a NaN or infinite ``J`` or ``V`` is never a success).
        """
        return all(self.arrived) and not self.safety.violations and self.finite_costs

    def to_dict(self) -> dict[str, object]:
        """JSON-ready summary (no trajectory)."""
        safety = self.safety.to_dict()

        def gap(j: float | None) -> float | None:
            return abs(j - self.v) / j if j else None

        return {
            "scenario": self.scenario,
            "controller": self.controller,
            "disturbance": self.disturbance,
            "robots": list(self.robots),
            "arrived": list(self.arrived),
            "arrival_times": list(self.arrival_times),
            "all_arrived": all(self.arrived),
            "success": self.success,
            "finite_costs": self.finite_costs,
            "J_team": self.j_team,
            "J_per_robot": self.j_per_robot,
            "V": self.v,
            "gap_team": gap(self.j_team),
            "gap_per_robot": gap(self.j_per_robot),
            "cost_terms": self.cost_terms,
            "min_separation": safety["min_separation"],
            "safety_distance": safety["safety_distance"],
            "worst_margin": safety["worst_margin"],
            "worst_pair": safety["worst_pair"],
            "worst_time": safety["worst_time"],
            "violations": len(self.safety.violations),
            "violation_events": safety["violations"],
            "max_abs_u": self.max_abs_u,
            "input_bound": self.input_bound,
            "duration": self.duration,
            "seed": self.seed,
            "learner": self.learner,
            "wall_time_s": self.wall_time_s,
        }


def _substeps(controller_period: float, timestep: float, name: str) -> int:
    ratio = controller_period / timestep
    steps = int(round(ratio))
    if steps < 1 or abs(ratio - steps) > 1e-6:
        raise ControllerError(
            f"controller '{name}': control_period {controller_period:g} s must be an integer "
            f"multiple of the physics timestep {timestep:g} s"
        )
    return steps


def _checked_setup(setup: object, name: str) -> EpisodeSetup:
    """What ``reset`` returned, or a :class:`ControllerError` saying what it must return."""
    if not isinstance(setup, EpisodeSetup) or not isinstance(setup.running_cost, RunningCost):
        raise ControllerError(
            f"controller '{name}': reset() returned {type(setup).__name__}, not a "
            "mtepp.interface.EpisodeSetup(control_period=..., running_cost=RunningCost(...)) "
            "(the harness integrates that cost and calls act every control period)"
        )
    return setup


def _checked_report(report: object, name: str) -> ControllerReport:
    """What ``summary`` returned, or a :class:`ControllerError` saying what it must return."""
    if not isinstance(report, ControllerReport):
        raise ControllerError(
            f"controller '{name}': summary() returned {type(report).__name__}, not a "
            "mtepp.interface.ControllerReport(mode=..., details={...})"
        )
    return report


def _checked_inputs(inputs: object, bound: np.ndarray, name: str, time: float) -> np.ndarray:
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
        time_term, collision_term = self.paper.state_terms(positions)
        # Phi(U) depends on the problem only, so both costs share it; the others when equal
        energy = float(self.paper.energy(inputs)) * duration
        self.paper_terms += [weights @ time_term, energy, weights @ collision_term]
        if not self.same_time:
            time_term = self.declared.time_term(positions)
        if not self.same_collision:
            collision_term = self.declared.collision_term(positions)
        self.cost_integral += float(weights @ (time_term + collision_term)) + energy
        return times, positions[1:], ground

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
        substeps = _substeps(control_period, world.timestep, "simulator policy")
        episode = PeriodStepper(world, running_cost, running_cost)
        bound = world.scenario.problem.input_bound
        n = len(bound)
        steps = int(round(duration / control_period))
        observations = [episode.observation()]
        inputs = np.zeros((steps, n, 2))
        for k in range(steps):
            inputs[k] = _checked_inputs(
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


def run_episode(
    scenario: Scenario,
    controller: Controller,
    *,
    disturbance: DisturbanceSpec | str | None = None,
    settings: RunSettings | None = None,
    rng: int | np.random.Generator | None = None,
    episodic: bool = False,
    observers: Sequence[Callable[[PeriodSample], None]] = (),
) -> EpisodeResult:
    """Run ``controller`` on ``scenario`` under a disturbance drawn from ``disturbance``.

    Parameters
    ----------
    scenario : Scenario
    controller : Controller
    disturbance : DisturbanceSpec, str or None
        The wind (hidden from the controller); ``None`` takes the scenario's ``mtepp_wind``,
        or no wind.
    settings : RunSettings
    rng : int, Generator or None
        One seed for everything random (the wind draw and the controller), normalised once.
    episodic : bool
        Hand the controller a :class:`HarnessSimulator` so it may learn over episodes first.
    observers : sequence of callables
        Each called with a :class:`PeriodSample` at ``time = 0`` and after every control
        period.

    Returns
    -------
    EpisodeResult
    """
    settings = settings or RunSettings()
    seed = rng if isinstance(rng, (int, np.integer)) else None
    generator = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    wind_rng, controller_rng = generator.spawn(2)
    if disturbance is None:
        disturbance = scenario.wind or "none"
    spec = parse_disturbance(disturbance) if isinstance(disturbance, str) else disturbance
    wind = spec.draw(wind_rng)
    problem = scenario.problem
    started = wallclock.perf_counter()

    simulator = HarnessSimulator(scenario, wind, coupling=settings.coupling) if episodic else None
    setup = _checked_setup(
        controller.reset(problem, rng=controller_rng, simulator=simulator), controller.name
    )
    world = World(scenario, wind, coupling=settings.coupling)
    substeps = _substeps(setup.control_period, world.timestep, controller.name)
    episode = PeriodStepper(world, setup.running_cost, RunningCost.from_problem(problem))
    monitor = SafetyMonitor(problem.robot_names, problem.robot_radius, problem.safety_distance)

    n = problem.n_robots
    periods = int(round(settings.duration / setup.control_period))
    held_since = np.full(n, np.nan)

    # The monitor's state changes only at samples within r_s, below its running minimum, or
    # ending a violation; one vectorised distance per period finds them and the others are
    # skipped (the same report; `slack` covers rounding between numpy and the monitor).
    pair_i, pair_j = problem.pairs[:, 0], problem.pairs[:, 1]
    pair_radii = problem.robot_radius[pair_i] + problem.robot_radius[pair_j]
    slack = 1e-9 * max(1.0, problem.safety_distance)
    lowest, inside = np.inf, True

    def watch(times: np.ndarray, positions: np.ndarray) -> None:
        nonlocal lowest, inside
        if len(pair_i):
            offsets = positions[:, pair_i] - positions[:, pair_j]
            nearest = (np.sqrt((offsets * offsets).sum(axis=2)) - pair_radii).min(axis=1)
        if not len(pair_i) or not np.all(np.isfinite(nearest)):
            for t, p in zip(times, positions):  # the monitor validates every sample
                monitor.update(float(t), p)
            return
        for t, p, d in zip(times, positions, nearest.tolist()):
            near = d < problem.safety_distance + slack
            if inside or near or d < lowest + slack:
                monitor.update(float(t), p)
                lowest, inside = min(lowest, d), near

    def after_period(times: np.ndarray, positions: np.ndarray, ground: np.ndarray) -> None:
        watch(times, positions)
        offsets = positions - problem.goals  # np.sqrt(np.add.reduce(...)) is np.linalg.norm
        close = np.sqrt(np.add.reduce(offsets * offsets, axis=2)) <= ARRIVAL_RADIUS
        slow = np.sqrt(np.add.reduce(ground * ground, axis=2)) < ARRIVAL_SPEED
        ok = close & slow  # (substeps, n_robots)
        for robot in range(n):
            failed = np.flatnonzero(~ok[:, robot])
            if failed.size == 0:
                if np.isnan(held_since[robot]):
                    held_since[robot] = times[0]
            elif failed[-1] == len(times) - 1:
                held_since[robot] = np.nan
            else:
                held_since[robot] = times[failed[-1] + 1]

    samples: list[PeriodSample] = []
    inputs = np.zeros((periods, n, 2))

    def sample(observation: Observation, applied: np.ndarray | None) -> None:
        samples.append(
            PeriodSample(
                index=len(samples),
                time=observation.time,
                positions=observation.positions,
                velocities=observation.velocities,
                ground_velocities=world.ground_velocities,
                wind=world.wind_at_robots(),
                inputs=applied,
                separations=episode.separations(observation.positions),
                cost_terms=episode.paper_terms.copy(),
            )
        )
        for observer in observers:
            observer(samples[-1])

    monitor.update(0.0, world.positions)
    observation = episode.observation()
    sample(observation, None)
    for k in range(periods):
        inputs[k] = _checked_inputs(
            controller.act(observation), problem.input_bound, controller.name, world.time
        )
        after_period(*episode.period(inputs[k], substeps))
        observation = episode.observation()
        sample(observation, inputs[k])

    times = np.array([s.time for s in samples])
    j_team, j_per_robot = arrival_cost(
        times, inputs, held_since, rho=problem.rho, energy_weight=problem.energy_weight
    )
    trajectory = Trajectory(
        times=times,
        positions=np.array([s.positions for s in samples]),
        velocities=np.array([s.velocities for s in samples]),
        ground_velocities=np.array([s.ground_velocities for s in samples]),
        wind=np.array([s.wind for s in samples]),
        inputs=inputs,
        separations=np.array([s.separations for s in samples]),
        cost_terms=np.array([s.cost_terms for s in samples]),
    )
    terms = episode.paper_terms
    return EpisodeResult(
        scenario=scenario.name,
        controller=controller.name,
        disturbance={"spec": spec.text, "coupling": settings.coupling, **wind.describe()},
        robots=problem.robot_names,
        arrival_times=tuple(None if np.isnan(t) else float(t) for t in held_since),
        j_team=j_team,
        j_per_robot=j_per_robot,
        v=float(terms.sum()),
        cost_terms={name: float(v) for name, v in zip(("time", "energy", "collision"), terms)},
        safety=monitor.report(world.time),
        max_abs_u=float(np.max(np.abs(inputs))) if periods else 0.0,
        input_bound=float(np.max(problem.input_bound)),
        duration=settings.duration,
        seed=int(seed) if seed is not None else None,
        learner=_checked_report(controller.summary(), controller.name).to_dict(),
        wall_time_s=wallclock.perf_counter() - started,
        trajectory=trajectory,
    )

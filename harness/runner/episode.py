"""One episode: :func:`run_episode`, the one way to run a controller."""

from __future__ import annotations

import time as wallclock
from collections.abc import Callable, Sequence

import numpy as np

from harness.faults import FaultSpec, check_fault_robots, draw_faults, parse_faults
from harness.runner.records import (
    ARRIVAL_RADIUS,
    ARRIVAL_SPEED,
    EpisodeResult,
    PeriodSample,
    RunSettings,
    Trajectory,
)
from harness.runner.stepping import (
    HarnessSimulator,
    PeriodStepper,
    SeparationWatch,
    checked_inputs,
    checked_report,
    checked_setup,
    physics_steps,
    update_arrivals,
    update_reached,
)
from harness.scenario import Scenario
from harness.wind import DisturbanceSpec, parse_disturbance
from harness.world import World
from harness.world.safety import SafetyMonitor
from mtepp.cost import RunningCost, arrival_cost
from mtepp.interface import Controller, Observation

__all__ = ["EpisodeRun", "run_episode"]


def run_episode(
    scenario: Scenario,
    controller: Controller,
    *,
    disturbance: DisturbanceSpec | str | None = None,
    faults: Sequence[FaultSpec | str] = (),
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
    faults : sequence of FaultSpec or str
        Faults of the sensors, the link and the motors (:mod:`harness.faults`), drawn from
        their own stream of ``rng`` and hidden from the controller; none by default.
    settings : RunSettings
    rng : int, Generator or None
        One seed for everything random (the wind draw, the controller and the faults),
        normalised once.
    episodic : bool
        Hand the controller a :class:`HarnessSimulator` so it may learn over episodes first.
    observers : sequence of callables
        Each called with a :class:`PeriodSample` at ``time = 0`` and after every control
        period.

    Returns
    -------
    EpisodeResult
    """
    run = EpisodeRun(
        scenario,
        controller,
        disturbance=disturbance,
        faults=faults,
        settings=settings,
        rng=rng,
        episodic=episodic,
        observers=observers,
    )
    for _ in range(run.periods):
        run.advance(controller.act(run.observed()))
    return run.finish()


class EpisodeRun:
    """One episode, period by period: what :func:`run_episode` drives, and what
    :func:`harness.runner.batch.run_batch` drives for several runs in lockstep.

    The constructor does everything before the first control period (the draws, the
    controller's ``reset``, the world, the first sample); :meth:`observed` is what the
    controller gets now; :meth:`advance` checks the controller's inputs, applies them for one
    control period and measures it; :meth:`finish` is the result. The parameters are
    :func:`run_episode`'s.
    """

    def __init__(
        self,
        scenario: Scenario,
        controller: Controller,
        *,
        disturbance: DisturbanceSpec | str | None = None,
        faults: Sequence[FaultSpec | str] = (),
        settings: RunSettings | None = None,
        rng: int | np.random.Generator | None = None,
        episodic: bool = False,
        observers: Sequence[Callable[[PeriodSample], None]] = (),
    ) -> None:
        settings = settings or RunSettings()
        self.scenario, self.controller, self.settings = scenario, controller, settings
        self.seed = rng if isinstance(rng, (int, np.integer)) else None
        generator = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        wind_rng, controller_rng = generator.spawn(2)
        if disturbance is None:
            disturbance = scenario.wind or "none"
        spec = parse_disturbance(disturbance) if isinstance(disturbance, str) else disturbance
        self.spec = spec
        wind = spec.draw(wind_rng)
        self.wind = wind
        fault_specs = parse_faults(faults)
        check_fault_robots(fault_specs, scenario.problem.robot_names, scenario.name)
        # the fault stream is a third child: the wind's and the controller's stay as they were
        fault_rng = generator.spawn(1)[0] if fault_specs else None
        self.faults = draw_faults(fault_specs, fault_rng, robot_names=scenario.problem.robot_names)
        problem = self.problem = scenario.problem
        self.started = wallclock.perf_counter()

        simulator = (
            HarnessSimulator(scenario, wind, coupling=settings.coupling) if episodic else None
        )
        setup = checked_setup(
            controller.reset(problem, rng=controller_rng, simulator=simulator), controller.name
        )
        world = self.world = World(scenario, wind, coupling=settings.coupling)
        self.faults.attach(world)
        self.substeps = physics_steps(setup.control_period, world.timestep, controller.name)
        self.stepper = PeriodStepper(world, setup.running_cost, RunningCost.from_problem(problem))
        self.monitor = SafetyMonitor.for_scenario(scenario)

        n = problem.n_robots
        self.periods = int(round(settings.duration / setup.control_period))
        self.held_since = np.full(n, np.nan)
        self.reached_at, self.goal_drift = np.full(n, np.nan), np.full(n, np.nan)
        self.watch = SeparationWatch(self.monitor, problem.robot_radius, problem.safety_distance)
        self.samples: list[PeriodSample] = []
        self.inputs = np.zeros((self.periods, n, 2))
        self.observers = tuple(observers)
        self.k = 0

        self.monitor.update(0.0, world.positions)
        self._observe_and_sample(None)

    @property
    def done(self) -> bool:
        """Whether every control period has run."""
        return self.k >= self.periods

    def observed(self) -> Observation:
        """What the controller gets now (after the sensor and link faults)."""
        return self.faults.observe(self.observation)

    def advance(self, inputs: object) -> None:
        """Check the controller's ``inputs`` (:func:`checked_inputs`), deliver them through the
        motor faults for one control period and measure it.
        """
        delivered = self.deliver(inputs)
        self._after_period(*self.stepper.period(delivered, self.substeps))
        self.close_period()

    def deliver(self, inputs: object, *, checked: np.ndarray | None = None) -> np.ndarray:
        """The first part of :meth:`advance`: the checked ``inputs`` through the motor faults,
        kept as this period's inputs (returned). ``checked``: ``inputs`` as the float array
        :func:`checked_inputs` would return, already checked (a batch checks its runs' at
        once).
        """
        k, world = self.k, self.world
        if checked is None:
            checked = checked_inputs(
                inputs, self.problem.input_bound, self.controller.name, world.time
            )
        self.inputs[k] = self.faults.actuate(checked)  # the motors deliver this (harness.faults)
        return self.inputs[k]

    def close_period(
        self, *, separations: np.ndarray | None = None, sensed: tuple | None = None
    ) -> None:
        """The last part of :meth:`advance`, after the period was stepped and measured: the
        new observation and sample (``separations``: the sample's, if already measured;
        ``sensed``: the world's :meth:`~harness.world.World.sense` now, if already read).
        """
        self._observe_and_sample(self.inputs[self.k], separations=separations, sensed=sensed)
        self.k += 1

    def _observe_and_sample(
        self,
        applied: np.ndarray | None,
        *,
        separations: np.ndarray | None = None,
        sensed: tuple | None = None,
    ) -> None:
        """The observation the controller gets now (:meth:`PeriodStepper.observation`'s) and
        the sample observers see, from one reading of the world.
        """
        time, positions, ground, wind, velocities = self.world.sense() if sensed is None else sensed
        self.observation = Observation(
            time=time,
            positions=positions,
            velocities=velocities,
            cost_integral=self.stepper.cost_integral,
        )
        self._sample(self.observation, applied, ground=ground, wind=wind, separations=separations)

    def _after_period(self, times: np.ndarray, positions: np.ndarray, ground: np.ndarray) -> None:
        problem = self.problem
        self.watch(times, positions)
        offsets = positions - problem.goals  # np.sqrt(np.add.reduce(...)) is np.linalg.norm
        distance = np.sqrt(np.add.reduce(offsets * offsets, axis=2))
        slow = np.sqrt(np.add.reduce(ground * ground, axis=2)) < ARRIVAL_SPEED
        at_goal = (distance <= ARRIVAL_RADIUS) & slow
        update_arrivals(self.held_since, times, at_goal)
        update_reached(self.reached_at, self.goal_drift, times, distance, at_goal)

    def _sample(
        self,
        observation: Observation,
        applied: np.ndarray | None,
        *,
        ground: np.ndarray,
        wind: np.ndarray,
        separations: np.ndarray | None = None,
    ) -> None:
        stepper = self.stepper
        if separations is None:
            separations = stepper.separations(observation.positions)
        self.samples.append(
            PeriodSample(
                index=len(self.samples),
                time=observation.time,
                positions=observation.positions,
                velocities=observation.velocities,
                ground_velocities=ground,
                wind=wind,
                inputs=applied,
                separations=separations,
                cost_terms=stepper.paper_terms.copy(),
            )
        )
        for observer in self.observers:
            observer(self.samples[-1])

    def finish(self, *, wall_time_s: float | None = None) -> EpisodeResult:
        """The result (after the last period; ``wall_time_s``: the run's wall time if not the
        time since it started, e.g. its share of a batch's).
        """
        problem, samples, inputs, settings = self.problem, self.samples, self.inputs, self.settings
        controller, held_since = self.controller, self.held_since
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
        terms = self.stepper.paper_terms
        seed = self.seed
        return EpisodeResult(
            scenario=self.scenario.name,
            controller=controller.name,
            disturbance={
                "spec": self.spec.text,
                "coupling": settings.coupling,
                **self.wind.describe(),
            },
            robots=problem.robot_names,
            arrival_times=tuple(None if np.isnan(t) else float(t) for t in held_since),
            reached_times=tuple(None if np.isnan(t) else float(t) for t in self.reached_at),
            goal_drift=tuple(None if np.isnan(d) else float(d) for d in self.goal_drift),
            j_team=j_team,
            j_per_robot=j_per_robot,
            v=float(terms.sum()),
            cost_terms={name: float(v) for name, v in zip(("time", "energy", "collision"), terms)},
            safety=self.monitor.report(self.world.time),
            max_abs_u=float(np.max(np.abs(inputs))) if self.periods else 0.0,
            input_bound=float(np.max(problem.input_bound)),
            duration=settings.duration,
            seed=int(seed) if seed is not None else None,
            learner=checked_report(controller.summary(), controller.name).to_dict(),
            wall_time_s=(
                wallclock.perf_counter() - self.started if wall_time_s is None else wall_time_s
            ),
            trajectory=trajectory,
            faults=tuple(self.faults.describe()),
        )

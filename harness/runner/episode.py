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

__all__ = ["run_episode"]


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
    settings = settings or RunSettings()
    seed = rng if isinstance(rng, (int, np.integer)) else None
    generator = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    wind_rng, controller_rng = generator.spawn(2)
    if disturbance is None:
        disturbance = scenario.wind or "none"
    spec = parse_disturbance(disturbance) if isinstance(disturbance, str) else disturbance
    wind = spec.draw(wind_rng)
    fault_specs = parse_faults(faults)
    check_fault_robots(fault_specs, scenario.problem.robot_names, scenario.name)
    # the fault stream is a third child: the wind's and the controller's stay as they were
    fault_rng = generator.spawn(1)[0] if fault_specs else None
    run_faults = draw_faults(fault_specs, fault_rng, robot_names=scenario.problem.robot_names)
    problem = scenario.problem
    started = wallclock.perf_counter()

    simulator = HarnessSimulator(scenario, wind, coupling=settings.coupling) if episodic else None
    setup = checked_setup(
        controller.reset(problem, rng=controller_rng, simulator=simulator), controller.name
    )
    world = World(scenario, wind, coupling=settings.coupling)
    run_faults.attach(world)
    substeps = physics_steps(setup.control_period, world.timestep, controller.name)
    episode = PeriodStepper(world, setup.running_cost, RunningCost.from_problem(problem))
    monitor = SafetyMonitor.for_scenario(scenario)

    n = problem.n_robots
    periods = int(round(settings.duration / setup.control_period))
    held_since = np.full(n, np.nan)
    reached_at, goal_drift = np.full(n, np.nan), np.full(n, np.nan)

    watch = SeparationWatch(monitor, problem.robot_radius, problem.safety_distance)

    def after_period(times: np.ndarray, positions: np.ndarray, ground: np.ndarray) -> None:
        watch(times, positions)
        offsets = positions - problem.goals  # np.sqrt(np.add.reduce(...)) is np.linalg.norm
        distance = np.sqrt(np.add.reduce(offsets * offsets, axis=2))
        slow = np.sqrt(np.add.reduce(ground * ground, axis=2)) < ARRIVAL_SPEED
        at_goal = (distance <= ARRIVAL_RADIUS) & slow
        update_arrivals(held_since, times, at_goal)
        update_reached(reached_at, goal_drift, times, distance, at_goal)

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
        inputs[k] = run_faults.actuate(  # the motors deliver this (harness.faults)
            checked_inputs(
                controller.act(run_faults.observe(observation)),
                problem.input_bound,
                controller.name,
                world.time,
            )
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
        reached_times=tuple(None if np.isnan(t) else float(t) for t in reached_at),
        goal_drift=tuple(None if np.isnan(d) else float(d) for d in goal_drift),
        j_team=j_team,
        j_per_robot=j_per_robot,
        v=float(terms.sum()),
        cost_terms={name: float(v) for name, v in zip(("time", "energy", "collision"), terms)},
        safety=monitor.report(world.time),
        max_abs_u=float(np.max(np.abs(inputs))) if periods else 0.0,
        input_bound=float(np.max(problem.input_bound)),
        duration=settings.duration,
        seed=int(seed) if seed is not None else None,
        learner=checked_report(controller.summary(), controller.name).to_dict(),
        wall_time_s=wallclock.perf_counter() - started,
        trajectory=trajectory,
        faults=tuple(run_faults.describe()),
    )

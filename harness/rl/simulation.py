"""One team in the world, stepped a control period at a time: the core of the RL environments.

:class:`TeamSimulation` is what :mod:`harness.rl.parallel` and :mod:`harness.rl.single` wrap. It
uses the harness's own pieces (:class:`~harness.world.World` for physics and the hidden wind,
the runner's period bookkeeping for the running cost, :class:`~harness.world.SafetyMonitor` built
like the runner's, with robot shapes and obstacles), so a policy sees here exactly what it would
see under ``mtepp run``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harness.runner import ARRIVAL_RADIUS, ARRIVAL_SPEED, PeriodStepper
from harness.scenario import Scenario, check_control_period, load_scenario
from harness.wind import parse_disturbance
from harness.world import SafetyMonitor, World
from mtepp.cost import RunningCost
from mtepp.interface import Observation

__all__ = ["PeriodOutcome", "TeamSimulation"]


@dataclass(frozen=True, eq=False)
class PeriodOutcome:
    """What one control period did.

    Attributes
    ----------
    cost : float
        The declared running cost integrated over the period (the negative of the reward).
    home : (n_robots,) bool array
        Robots within the harness's arrival radius and below its arrival speed at every physics
        step of the period.
    min_separation : float
        Smallest surface distance of any pair during the period, m (``inf`` for one robot).
    violations : int
        Stretches of ``separation < r_s`` so far in the episode.
    obstacle_violations : int
        Stretches of a robot's clearance from an obstacle below ``r_s`` so far in the episode
        (0 without obstacles).
    """

    cost: float
    home: np.ndarray
    min_separation: float
    violations: int
    obstacle_violations: int = 0


class TeamSimulation:
    """A scenario's team under a drawn wind, advanced one control period per :meth:`step`.

    Parameters
    ----------
    scenario : Scenario or path
    disturbance : str or None
        Wind spec (``mtepp run --help``); ``None`` takes the scenario's ``mtepp_wind``.
    coupling : {"current", "force"}
    duration : float
        Simulated seconds after which an episode is truncated.
    control_period : float
        Seconds per step; a whole number of the scenario's physics steps.
    """

    def __init__(
        self,
        scenario: Scenario | str | Path,
        *,
        disturbance: str | None = None,
        coupling: str = "current",
        duration: float = 80.0,
        control_period: float = 0.15,
    ) -> None:
        self.scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        check_control_period(self.scenario, control_period, "environment")
        if not (np.isfinite(duration) and duration > 0):
            raise ValueError(f"duration must be a positive number of seconds; got {duration}")
        self.problem = self.scenario.problem
        self.spec = parse_disturbance(disturbance or self.scenario.wind or "none")
        self.coupling = coupling
        self.duration = float(duration)
        self.control_period = float(control_period)
        self.substeps = int(round(control_period / float(self.scenario.model.opt.timestep)))
        self.running_cost = RunningCost.from_problem(self.problem, time_cost="per-robot")
        self._paper_cost = RunningCost.from_problem(self.problem)
        self.world: World | None = None

    def reset(self, rng: np.random.Generator) -> Observation:
        """A new episode: the wind drawn from ``rng``, the robots at their starts."""
        wind = self.spec.draw(rng)
        self.world = World(self.scenario, wind, coupling=self.coupling)
        self._stepper = PeriodStepper(self.world, self.running_cost, self._paper_cost)
        # the runner's monitor: robot shapes and the scenario's obstacles measured too
        self._monitor = SafetyMonitor.for_scenario(self.scenario)
        self._monitor.update(0.0, self.world.positions)
        return self.observation()

    def observation(self) -> Observation:
        """What the robots sense now (the wind is not in it)."""
        if self.world is None:
            raise RuntimeError("call reset() before observation() or step()")
        return self._stepper.observation()

    def step(self, inputs: np.ndarray) -> PeriodOutcome:
        """Hold ``inputs`` ``(n_robots, 2)``, clipped to ``|u| <= U_M``, for one control period."""
        if self.world is None:
            raise RuntimeError("call reset() before step()")
        bound = self.problem.input_bound
        held = np.clip(np.asarray(inputs, dtype=float).reshape(bound.shape), -bound, bound)
        before = self._stepper.cost_integral
        times, positions, ground = self._stepper.period(held, self.substeps)
        nearest = min(
            (self._monitor.update(float(t), p) for t, p in zip(times, positions)), default=np.inf
        )
        offsets = positions - self.problem.goals
        report = self._monitor.report(float(times[-1]))
        close = np.sqrt((offsets * offsets).sum(axis=2)) <= ARRIVAL_RADIUS
        slow = np.sqrt((ground * ground).sum(axis=2)) < ARRIVAL_SPEED
        return PeriodOutcome(
            cost=self._stepper.cost_integral - before,
            home=np.all(close & slow, axis=0),
            min_separation=float(nearest),
            violations=len(report.violations),
            obstacle_violations=len(report.obstacle_violations),
        )

    @property
    def truncated(self) -> bool:
        """The episode has run its ``duration``."""
        return self.world is not None and self.world.time >= self.duration - 1e-9

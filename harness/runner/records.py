"""What a run measured: its settings, its trajectory, the samples observers see, its result."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from harness.world.safety_report import SafetyReport

__all__ = [
    "ARRIVAL_RADIUS",
    "ARRIVAL_SPEED",
    "SETTLE_RADIUS",
    "EpisodeResult",
    "PeriodSample",
    "RunSettings",
    "Trajectory",
]


ARRIVAL_RADIUS = 1.0
"""Metres from the goal within which a robot may count as arrived."""
ARRIVAL_SPEED = 0.1
"""Speed over ground (m/s) below which a robot may count as arrived."""
SETTLE_RADIUS = 2.0
"""Metres from the goal a robot that reached it may be pushed afterwards and still count as
settled (the arrival rule for time-varying winds: :attr:`EpisodeResult.settled`)."""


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
    reached_times: tuple[float | None, ...]
    goal_drift: tuple[float | None, ...]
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
    faults: tuple[dict[str, object], ...] = ()  # harness.faults: what was drawn, per fault

    @property
    def arrived(self) -> tuple[bool, ...]:
        """Per robot, whether it arrived (and stayed) by the harness's rule."""
        return tuple(t is not None for t in self.arrival_times)

    @property
    def settled(self) -> tuple[bool, ...]:
        """Per robot, the arrival rule for time-varying winds: it reached its goal (within
        ``ARRIVAL_RADIUS`` below ``ARRIVAL_SPEED`` at one physics step) and was never more than
        ``SETTLE_RADIUS`` from it afterwards (gusts keep a held robot from the strict rule's
        "below 0.1 m/s to the end").
        """
        return tuple(d is not None and d <= SETTLE_RADIUS for d in self.goal_drift)

    @property
    def worst_goal_drift(self) -> float | None:
        """The largest distance from its goal of any robot after it reached it, m."""
        drifts = [d for d in self.goal_drift if d is not None]
        return max(drifts) if drifts else None

    @property
    def finite_costs(self) -> bool:
        """``J_team``, ``J_per_robot`` (when defined), ``V`` and its terms are all finite."""
        values = [self.j_team, self.v, *self.cost_terms.values()]
        if self.j_per_robot is not None:
            values.append(self.j_per_robot)
        return bool(np.all(np.isfinite(np.asarray(values, dtype=float))))

    @property
    def success(self) -> bool:
        """Every robot arrived, the safety distance was never crossed (between robots, nor
        between a robot and an obstacle) and every cost is finite (a NaN or infinite ``J`` or
        ``V`` is never a success).
        """
        return all(self.arrived) and self.safety.safe and self.finite_costs

    def to_dict(self) -> dict[str, object]:
        """JSON-ready summary (no trajectory); the obstacle fields (``obstacles``,
        ``min_obstacle_clearance``, ``worst_obstacle``, ``worst_obstacle_time``,
        ``obstacle_violations``, ``obstacle_violation_events``) only for a scenario with
        obstacles.
        """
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
            "reached_times": list(self.reached_times),
            "goal_drift": list(self.goal_drift),
            "worst_goal_drift": self.worst_goal_drift,
            "settled": list(self.settled),
            "all_settled": all(self.settled),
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
            **(self.safety.obstacle_fields() if self.safety.n_obstacles else {}),
            "max_abs_u": self.max_abs_u,
            "input_bound": self.input_bound,
            "duration": self.duration,
            "seed": self.seed,
            "learner": self.learner,
            "wall_time_s": self.wall_time_s,
            **({"faults": list(self.faults)} if self.faults else {}),  # only a faulty run's
        }

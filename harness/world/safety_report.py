"""What the safety monitor saw over a run: :class:`SafetyReport` and its :class:`Violation`
stretches (the pair ones; the robot-obstacle ones are :class:`ObstacleViolation`), as the run
records carry them. :class:`harness.world.safety.SafetyMonitor` makes them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from harness.world.clearance import ObstacleViolation

__all__ = ["ObstacleViolation", "SafetyReport", "Violation"]


@dataclass(frozen=True)
class Violation:
    """One pair closer than the safety distance over one contiguous stretch of time.

    Parameters
    ----------
    pair : (str, str)
        Robot names, in the order they were given to :class:`SafetyMonitor`.
    start : float
        Time of the first sample with separation below ``r_s``, s.
    end : float
        Time of the first later sample with separation at or above ``r_s`` (or the run's end), s.
    min_separation : float
        Smallest separation of the pair during the stretch, m.
    """

    pair: tuple[str, str]
    start: float
    end: float
    min_separation: float

    @property
    def duration(self) -> float:
        """Length of the stretch, ``end - start``, s."""
        return self.end - self.start

    def to_dict(self) -> dict[str, object]:
        """Return the violation as JSON-ready plain data."""
        return {
            "pair": list(self.pair),
            "start": self.start,
            "end": self.end,
            "min_separation": self.min_separation,
        }


def _finite_or_none(value: float | None) -> float | None:
    if value is None or not math.isfinite(value):
        return None
    return value


@dataclass(frozen=True)
class SafetyReport:
    """What the safety monitor saw over a run.

    Parameters
    ----------
    min_separation : float
        Smallest separation of any pair at any sample, m; ``inf`` with fewer than two robots or no
        samples.
    worst_pair : (str, str) or None
        The pair at which ``min_separation`` occurred (the first such sample), None if none.
    worst_time : float or None
        The time of that sample, s.
    safety_distance : float
        ``r_s``, m.
    violations : tuple of Violation
        Every stretch of ``separation < r_s``, ordered by start time, then pair.
    n_obstacles : int
        How many obstacles the scenario has (0: the obstacle fields below are empty).
    min_obstacle_clearance : float
        Smallest clearance of any robot from any obstacle (surfaces), m; ``inf`` without
        obstacles.
    worst_obstacle : (str, str) or None
        ``(robot, obstacle)`` where it occurred.
    worst_obstacle_time : float or None
    obstacle_violations : tuple of ObstacleViolation
        Every stretch of ``clearance < r_s``, ordered by start time, robot, obstacle.
    """

    min_separation: float
    worst_pair: tuple[str, str] | None
    worst_time: float | None
    safety_distance: float
    violations: tuple[Violation, ...]
    n_obstacles: int = 0
    min_obstacle_clearance: float = math.inf
    worst_obstacle: tuple[str, str] | None = None
    worst_obstacle_time: float | None = None
    obstacle_violations: tuple[ObstacleViolation, ...] = ()

    @property
    def worst_margin(self) -> float:
        """``min_separation - safety_distance``, m; negative if ``r_s`` was violated."""
        return self.min_separation - self.safety_distance

    @property
    def safe(self) -> bool:
        """No pair and no robot-obstacle violation."""
        return not self.violations and not self.obstacle_violations

    def to_dict(self) -> dict[str, object]:
        """Return the report as JSON-ready plain data (``inf`` becomes None); the obstacle
        fields only when the scenario has obstacles.
        """
        out: dict[str, object] = {
            "min_separation": _finite_or_none(self.min_separation),
            "worst_pair": None if self.worst_pair is None else list(self.worst_pair),
            "worst_time": self.worst_time,
            "safety_distance": self.safety_distance,
            "worst_margin": _finite_or_none(self.worst_margin),
            "violations": [violation.to_dict() for violation in self.violations],
        }
        if self.n_obstacles:
            out.update(self.obstacle_fields())
        return out

    def obstacle_fields(self) -> dict[str, object]:
        """The obstacle fields of :meth:`to_dict` (also for a scenario without obstacles)."""
        return {
            "obstacles": self.n_obstacles,
            "min_obstacle_clearance": _finite_or_none(self.min_obstacle_clearance),
            "worst_obstacle": None if self.worst_obstacle is None else list(self.worst_obstacle),
            "worst_obstacle_time": self.worst_obstacle_time,
            "obstacle_violations": len(self.obstacle_violations),
            "obstacle_violation_events": [v.to_dict() for v in self.obstacle_violations],
        }

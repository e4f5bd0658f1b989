"""A saturated PD controller with artificial potential fields: the baseline and the family
the paper's initial admissible control (Theorem 1) comes from.

A plain PD on the own velocity ``V`` has a steady offset ``(k_d / k_p) W`` under wind and an
infinite cost; this one regulates the velocity over ground, estimated from sensed states
only (:class:`~mtepp.estimation.wind.WindEstimator`), so it is admissible without being told the
wind.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mtepp.cost import RunningCost
from mtepp.estimation.wind import WindEstimator
from mtepp.interface import ControllerReport, EpisodeSetup, Observation, Simulator
from mtepp.problem import ProblemError, TeamProblem
from mtepp.shapes import saturation

__all__ = ["BatchedPD", "PDController", "PDGains"]


@dataclass(frozen=True)
class PDGains:
    """Gains of :class:`PDController`.

    Attributes
    ----------
    position_gain : float
        ``k_p`` (1/s^2): the desired ground velocity is ``-(k_p / k_v) e`` capped at
        ``max_speed``.
    velocity_gain : float
        ``k_v`` (1/s) on the ground-velocity error.
    max_speed : float
        Cruise speed cap (m/s), so the potential field can act within the input bound.
    repulsion_gain : float
        Strength (m/s^2) of the pairwise repulsion at the safety distance.
    repulsion_range : float
        Extra distance beyond ``r_s`` (m) where the repulsion starts.
    swerve : float
        Fraction of the repulsion turned to the right of the line between two robots, which
        breaks head-on symmetry.
    """

    position_gain: float = 0.08
    velocity_gain: float = 0.6
    max_speed: float = 5.0
    repulsion_gain: float = 3.0
    repulsion_range: float = 30.0
    swerve: float = 0.5

    def __post_init__(self) -> None:
        for name in ("position_gain", "velocity_gain", "max_speed", "repulsion_range"):
            if not getattr(self, name) > 0:
                raise ProblemError(f"PDGains.{name} must be positive; got {getattr(self, name)}")
        if not self.repulsion_gain >= 0 or not self.swerve >= 0:
            raise ProblemError("PDGains.repulsion_gain and PDGains.swerve must be >= 0")


class PDController:
    """Saturated PD on the ground velocity plus pairwise repulsion; implements
    :class:`mtepp.interface.Controller`.

    ``U = phi(k_v (v_des - g) + a_rep)`` with ``g = V + w_hat`` the estimated ground velocity,
    ``v_des = -min(k_p |e| / k_v, v_max) e / |e|`` and ``phi`` the saturation of eq. 6, so
    ``|U| <= U_M`` per axis.
    """

    name = "pd"

    def __init__(
        self,
        gains: PDGains | None = None,
        *,
        control_period: float = 0.05,
        wind_time_constant: float = 1.0,
    ) -> None:
        self.gains = gains or PDGains()
        if not control_period > 0:
            raise ProblemError(f"control_period must be positive; got {control_period}")
        self.control_period = float(control_period)
        self.wind = WindEstimator(time_constant=wind_time_constant)
        self.problem: TeamProblem | None = None
        self.running_cost: RunningCost

    def reset(
        self,
        problem: TeamProblem,
        *,
        rng: np.random.Generator,
        simulator: Simulator | None = None,
    ) -> EpisodeSetup:
        """Start an episode (the PD ignores ``rng`` and ``simulator``)."""
        self.problem = problem
        self.running_cost = RunningCost.from_problem(problem)
        self.wind.reset()
        return EpisodeSetup(self.control_period, self.running_cost)

    def act(self, observation: Observation) -> np.ndarray:
        """Bounded inputs ``(n_robots, 2)`` for one control period."""
        if self.problem is None:
            raise RuntimeError("PDController.act called before reset(problem)")
        ground_velocity = observation.velocities + self.wind.update(observation)
        return _command(
            self.problem,
            self.gains,
            observation.positions,
            ground_velocity,
            goals=self.problem.goals,
            pairs=self.problem.pairs,
            radius=self.problem.robot_radius,
            gain=self.problem.input_gain,
            bound=self.problem.input_bound,
        )

    def _repulsion(self, positions: np.ndarray, ground_velocity: np.ndarray) -> np.ndarray:
        """The pairs' repulsions of the team, ``(n_robots, 2)`` m/s^2 (:func:`_repulsion`)."""
        problem = self.problem
        return _repulsion(
            problem, self.gains, positions, ground_velocity, problem.pairs, problem.robot_radius
        )

    @staticmethod
    def batch(controllers: Sequence[PDController]) -> BatchedPD | None:
        """One actor for the runs of a lockstep batch (:class:`BatchedPD`), or ``None``
        (controllers not reset, or with different problems or gains).
        """
        return BatchedPD.make(controllers)

    def summary(self) -> ControllerReport:
        """The PD does not learn."""
        return ControllerReport(mode="none", details={"gains": vars(self.gains)})


def _command(
    problem: TeamProblem,
    gains: PDGains,
    positions: np.ndarray,
    ground_velocity: np.ndarray,
    *,
    goals: np.ndarray,
    pairs: np.ndarray,
    radius: np.ndarray,
    gain: np.ndarray,
    bound: np.ndarray,
) -> np.ndarray:
    """The PD law at ``positions`` and ``ground_velocity`` ``(n, 2)``, with ``goals``,
    ``radius``, ``gain``, ``bound`` per row and the ``pairs`` of rows to repel (one team, or
    the teams of a batch side by side): row by row and pair by pair.
    """
    error = positions - goals
    distance = np.linalg.norm(error, axis=1, keepdims=True)
    speed = np.minimum(gains.position_gain * distance / gains.velocity_gain, gains.max_speed)
    desired = -speed * error / np.maximum(distance, 1e-9)
    command = gains.velocity_gain * (desired - ground_velocity)
    command = command + _repulsion(problem, gains, positions, ground_velocity, pairs, radius)
    return saturation(command / gain, bound)


def _repulsion(
    problem: TeamProblem,
    gains: PDGains,
    positions: np.ndarray,
    ground_velocity: np.ndarray,
    pairs: np.ndarray,
    radius: np.ndarray,
) -> np.ndarray:
    """The pairs' repulsions, ``(n, 2)`` m/s^2: for each pair within
    ``repulsion_range`` of ``r_s``, ``k_r (1 - margin_+ / range)^2 + k_v closing_+`` along
    the line of centres plus ``swerve`` times that to its right, equal and opposite.
    """
    accel = np.zeros_like(positions)
    if not len(pairs):
        return accel
    i, j = pairs[:, 0], pairs[:, 1]
    offset = positions[i] - positions[j]
    distance = np.sqrt(offset[:, 0] ** 2 + offset[:, 1] ** 2)
    margin = distance - radius[i] - radius[j]
    margin = margin - problem.safety_distance
    near = (margin < gains.repulsion_range) & (distance != 0)
    if not np.any(near):
        return accel
    i, j, offset, distance, margin = (
        i[near],
        j[near],
        offset[near],
        distance[near],
        margin[near],
    )
    normal = offset / distance[:, None]
    relative = ground_velocity[i] - ground_velocity[j]
    closing = np.maximum(0.0, -(relative[:, 0] * normal[:, 0] + relative[:, 1] * normal[:, 1]))
    strength = gains.repulsion_gain * (1 - np.maximum(margin, 0.0) / gains.repulsion_range) ** 2
    strength = strength + gains.velocity_gain * closing
    right = np.stack([normal[:, 1], -normal[:, 0]], axis=1)
    push = strength[:, None] * (normal + gains.swerve * right)
    # pair by pair, +push on i then -push on j, in the order of the pairs
    np.add.at(accel, np.stack([i, j], axis=1).ravel(), np.stack([push, -push], 1).reshape(-1, 2))
    return accel


class BatchedPD:
    """:class:`PDController` for the runs of a lockstep batch in one call: each run's wind
    estimate is its own controller's, the law runs over the batch's robots side by side (robot
    ``i`` of run ``b`` at row ``b N + i``, pairs only within a run), row by row and pair by
    pair, so each run's inputs are those it gets alone, to the bit.
    """

    def __init__(self, controllers: Sequence[PDController]) -> None:
        self.controllers = list(controllers)
        self.problem = self.controllers[0].problem
        self.gains = self.controllers[0].gains
        self._stacked: dict[int, tuple[np.ndarray, ...]] = {}

    @classmethod
    def make(cls, controllers: Sequence[PDController]) -> BatchedPD | None:
        """The group, or ``None`` if the controllers are not all reset on one problem with
        the same gains, or are of a subclass with its own ``act``.
        """
        controllers = list(controllers)
        if not controllers or any(c.problem is None for c in controllers):
            return None
        first = controllers[0]
        if any(c.problem is not first.problem or c.gains != first.gains for c in controllers):
            return None
        kind = type(first)
        if kind.act is not PDController.act or kind._repulsion is not PDController._repulsion:
            return None  # a subclass with its own law acts run by run
        return cls(controllers)

    def _arrays(self, runs: int) -> tuple[np.ndarray, ...]:
        arrays = self._stacked.get(runs)
        if arrays is None:
            p, n = self.problem, self.problem.n_robots
            arrays = (
                np.tile(p.goals, (runs, 1)),
                np.concatenate([p.pairs + b * n for b in range(runs)]),
                np.tile(p.robot_radius, runs),
                np.tile(p.input_gain, (runs, 1)),
                np.tile(p.input_bound, (runs, 1)),
            )
            self._stacked = {runs: arrays}
        return arrays

    def act(self, members: Sequence[int], observations: Sequence[Observation]) -> list[np.ndarray]:
        """Inputs ``(n_robots, 2)`` of the runs ``members`` for their ``observations``."""
        controllers = [self.controllers[m] for m in members]
        ground = [o.velocities + c.wind.update(o) for c, o in zip(controllers, observations)]
        goals, pairs, radius, gain, bound = self._arrays(len(controllers))
        u = _command(
            self.problem,
            self.gains,
            np.concatenate([o.positions for o in observations]),
            np.concatenate(ground),
            goals=goals,
            pairs=pairs,
            radius=radius,
            gain=gain,
            bound=bound,
        )
        n = self.problem.n_robots
        return [u[b * n : (b + 1) * n].copy() for b in range(len(controllers))]

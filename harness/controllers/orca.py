"""ORCA (optimal reciprocal collision avoidance) with a bounded velocity-tracking loop.

Each control period, for every robot ``i`` with sensed position ``L_i``, own velocity ``V_i``
and the sensed-state wind estimate ``w_i`` (:class:`mtepp.pd.WindEstimator`):

1. the ground velocity is ``g_i = V_i + w_i`` (eq. 1 with ``A_s = E_s = I``);
2. the preferred ground velocity points at the goal with speed
   ``min(v_max, sqrt(2 a_b |e_i|), c |e_i|)``: cruise, a braking curve, a linear capture;
3. ORCA [vandenBerg2011]_ (the ``pyrvo`` binding of RVO2) turns the preferred velocities into
   velocities over ground that are collision-free for ``time_horizon`` seconds, *assuming every
   robot can change its velocity instantly*;
4. a tracking loop gives the bounded input ``U_i = sat(k (v_i^orca - g_i)) / B_i``,
   ``|U_i| <= U_M`` per axis (hard saturation).

Near the goal ORCA's velocity equals the linear capture velocity ``-c e_i``, so the loop is the
PD law ``U = sat(-k c e - k g)``, critically damped for ``c = k / 4``: robots stop at the goal
and hold (the harness's arrival test: within 1 m, ground speed below 0.1 m/s).

Limits that are ORCA's own, shown by the benchmark rather than hidden: a double integrator
with ``|U| <= U_M`` cannot follow ORCA's instant velocity changes, so the separation can dip
below ``2 * radius`` (keep a radius margin); perfectly symmetric encounters (an antipodal swap)
deadlock unless the preferred velocities are perturbed (``perturbation``).

Obstacles (the scenario's map, ``TeamProblem.obstacles``) are RVO2 obstacles: each
:class:`~mtepp.geometry.Obstacle` becomes a convex polygon, counter-clockwise, that
*circumscribes* the obstacle inflated by ``r_s / 2 + obstacle_margin - radius_margin``
(:func:`harness.controllers.orca_map.obstacle_polygon`; the polygon's sides are tangent to the
inflated shape, so it holds it). RVO2 keeps an agent's *centre* at least its radius ``r_s / 2 +
robot_radius + radius_margin`` from the polygon, which puts the robot's bounding disc at least
``r_s + obstacle_margin`` from the obstacle's surface (the harness's obstacle violation is a
clearance below ``r_s``). ORCA is local: a robot whose goal is behind a wall pushes into the
wall and stops. With obstacles the preferred velocity therefore points at the next corner of the
shortest path over a *roadmap* (a visibility graph on points just outside each inflated
obstacle, distances to each goal by Dijkstra, visibility by RVO2's ``queryVisibility`` with the
agent's radius), as in RVO2's own roadmap example; once the goal is in sight it is the braking
law above (:class:`harness.controllers.orca_map.Roadmap`). ORCA's velocities are clear of the
obstacles only if they change at once; a robot reaching that boundary at cruise speed would
need more braking than ``|u| <= U_M`` gives, so ORCA's velocity towards each obstacle is capped
at the speed the robot can stop from before ``r_s + obstacle_margin``
(``obstacle_braking``). Without obstacles nothing changes.

References
----------
.. [vandenBerg2011] J. van den Berg, S. J. Guy, M. Lin, D. Manocha, "Reciprocal n-body collision
   avoidance", Robotics Research (ISRR), Springer, 2011.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from harness.controllers.orca_map import Roadmap, obstacle_polygon
from harness.controllers.peers import import_peer
from mtepp.cost import RunningCost
from mtepp.estimation.wind import WindEstimator
from mtepp.interface import ControllerReport, EpisodeSetup, Observation, Simulator
from mtepp.problem import ProblemError, TeamProblem

__all__ = ["ORCAController", "ORCAParameters"]

_STALL_SPEED = 0.1
"""Ground speed (m/s) below which a robot away from its goal counts as stalled."""


@dataclass(frozen=True)
class ORCAParameters:
    """Settings of :class:`ORCAController`.

    The defaults are the best admissible setting of the ``orca`` and ``orca-fine`` sweeps of
    ``bench/compare.py`` on the paper scenario (``J_per_robot`` 179.7, min separation 32.0 m);
    ``radius_margin = 0`` is slightly cheaper (181.3 against 181.9 at the coarse grid's best)
    but grazes ``r_s`` (30.00 m) and crosses it at a 5 s horizon, so a 1 m margin is kept.

    Attributes
    ----------
    radius_margin : float
        Metres added to ``r_s / 2 + robot_radius`` to form each ORCA agent's radius; ORCA keeps
        centre distances ``>= 2 * radius`` only for instant velocity changes.
    time_horizon : float
        Seconds over which ORCA's velocities are collision-free (``timeHorizon``).
    neighbor_distance : float
        Centre distance (m) within which other robots are considered (``neighborDist``).
    max_neighbors : int
        Most neighbours considered per robot.
    max_speed : float
        Cruise speed over ground (m/s), ORCA's ``maxSpeed``.
    tracking_gain : float
        ``k`` (1/s) of the velocity-tracking loop.
    approach_deceleration : float
        ``a_b`` (m/s^2) of the braking curve towards the goal; keep it below ``B U_M``.
    capture_gain : float or None
        ``c`` (1/s) of the linear capture; ``None`` is ``k / 4`` (critical damping).
    perturbation : float
        Standard deviation (m/s) of a random perturbation added to each preferred velocity
        away from the goal, the usual remedy for symmetric deadlocks; 0 disables it.
    obstacle_margin : float
        Metres beyond ``r_s`` (surfaces) that ORCA keeps from each obstacle; like
        ``radius_margin`` it covers the tracking loop's lag behind ORCA's velocities.
    obstacle_time_horizon : float
        Seconds over which ORCA's velocities are collision-free with respect to obstacles
        (``timeHorizonObst``).
    obstacle_sides : int
        Sides of each obstacle's circumscribed polygon (a multiple of 4, so that a box keeps
        its faces).
    roadmap_clearance : float
        Metres beyond an agent's radius at which roadmap points sit outside each inflated
        obstacle.
    obstacle_braking : float
        m/s^2 (0 disables): ORCA's velocity towards each obstacle is capped at
        ``sqrt(2 a (c - r_s - obstacle_margin - radius))``, ``c`` the clearance of the robot's
        centre (:meth:`ORCAController._brake_for_obstacles`): ORCA keeps its velocities clear of
        obstacles for ``obstacle_time_horizon`` seconds *if they change at once*, so a robot
        that meets that boundary at ``v`` must brake at ``v / horizon`` or more, beyond its
        input bound at cruise speed (past a wall's end, where the nearest point turns, the
        doorway's robots dipped below ``r_s``). With the cap it can always stop in time at
        ``a``, below ``B U_M``.
    yield_wait, yield_distance, yield_speed : float
        The give-way rule with obstacles (:meth:`ORCAController._give_way`): seconds of
        crawling before a robot gives way, the centre distance (m) within which it gives way
        to a robot of lower index and until which it backs away, and its speed (m/s) backing.
    """

    radius_margin: float = 1.0
    time_horizon: float = 10.0
    neighbor_distance: float = 120.0
    max_neighbors: int = 10
    max_speed: float = 8.0
    tracking_gain: float = 2.0
    approach_deceleration: float = 0.5
    capture_gain: float | None = None
    perturbation: float = 0.0
    obstacle_margin: float = 4.0
    obstacle_time_horizon: float = 5.0
    obstacle_braking: float = 0.5
    obstacle_sides: int = 32
    roadmap_clearance: float = 2.0
    yield_wait: float = 3.0
    yield_distance: float = 80.0
    yield_speed: float = 3.0

    def __post_init__(self) -> None:
        for name in (
            "obstacle_time_horizon",
            "yield_wait",
            "yield_distance",
            "yield_speed",
            "time_horizon",
            "neighbor_distance",
            "max_speed",
            "tracking_gain",
            "approach_deceleration",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ProblemError(f"ORCAParameters.{name} must be positive; got {value}")
        if not self.radius_margin >= 0:
            raise ProblemError(
                f"ORCAParameters.radius_margin must be >= 0; got {self.radius_margin}"
            )
        if not (isinstance(self.max_neighbors, int) and self.max_neighbors >= 1):
            raise ProblemError(
                f"ORCAParameters.max_neighbors must be an integer >= 1; got {self.max_neighbors}"
            )
        if self.capture_gain is not None and not self.capture_gain > 0:
            raise ProblemError(
                f"ORCAParameters.capture_gain must be positive or None; got {self.capture_gain}"
            )
        if not self.perturbation >= 0:
            raise ProblemError(f"ORCAParameters.perturbation must be >= 0; got {self.perturbation}")
        for name in ("obstacle_margin", "roadmap_clearance", "obstacle_braking"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ProblemError(f"ORCAParameters.{name} must be >= 0; got {value}")
        sides = self.obstacle_sides
        if not (isinstance(sides, int) and sides >= 8 and sides % 4 == 0):
            raise ProblemError(
                f"ORCAParameters.obstacle_sides must be a multiple of 4, at least 8; got {sides}"
            )

    @property
    def capture(self) -> float:
        """The capture gain ``c`` in use (1/s)."""
        return self.capture_gain if self.capture_gain is not None else self.tracking_gain / 4


class ORCAController:
    """ORCA over ground with a bounded tracking loop; implements
    :class:`mtepp.interface.Controller`.

    Parameters
    ----------
    parameters : ORCAParameters, optional
    control_period : float
        Seconds between decisions; also ORCA's time step.
    wind_time_constant : float
        Low-pass time constant (s) of the :class:`~mtepp.pd.WindEstimator`.

    Raises
    ------
    harness.controllers.peers.PeerUnavailable
        ``pyrvo`` is not installed.
    """

    name = "orca"

    def __init__(
        self,
        parameters: ORCAParameters | None = None,
        *,
        control_period: float = 0.05,
        wind_time_constant: float = 1.0,
    ) -> None:
        self._pyrvo = import_peer("pyrvo", controller="orca")
        self.parameters = parameters or ORCAParameters()
        if not control_period > 0:
            raise ProblemError(f"control_period must be positive; got {control_period}")
        self.control_period = float(control_period)
        self.wind = WindEstimator(time_constant=wind_time_constant)
        self.problem: TeamProblem | None = None
        self.running_cost: RunningCost
        self._simulator: Any = None
        self._rng = np.random.default_rng()
        self._roadmap: Roadmap | None = None
        self._yields = 0
        self._stalled_time = np.zeros(0)
        self._limited_periods = 0
        self._periods = 0

    def reset(
        self,
        problem: TeamProblem,
        *,
        rng: np.random.Generator,
        simulator: Simulator | None = None,
    ) -> EpisodeSetup:
        """Start an episode: one ORCA agent per robot (``simulator`` is not used)."""
        p = self.parameters
        self.problem = problem
        self.running_cost = RunningCost.from_problem(problem)
        self.wind.reset()
        self._rng = rng
        orca = self._pyrvo.RVOSimulator()
        orca.set_time_step(self.control_period)
        for i in range(problem.n_robots):
            radius = problem.safety_distance / 2 + problem.robot_radius[i] + p.radius_margin
            orca.add_agent(
                tuple(problem.starts[i]),
                p.neighbor_distance,
                p.max_neighbors,
                p.time_horizon,
                p.time_horizon,
                radius,
                p.max_speed,
                (0.0, 0.0),
            )
        inflation = problem.safety_distance / 2 + p.obstacle_margin - p.radius_margin
        for obstacle in problem.obstacles:
            polygon = obstacle_polygon(obstacle, inflation, p.obstacle_sides)
            orca.add_obstacle([tuple(v) for v in polygon.tolist()])
        self._roadmap = None
        self._crawl = np.zeros(problem.n_robots)
        self._yielding = np.full(problem.n_robots, -1)
        self._yields = 0
        self._replanned: set[int] = set()
        if problem.obstacles:
            orca.process_obstacles()
            for i in range(problem.n_robots):
                orca.set_agent_time_horizon_obst(i, p.obstacle_time_horizon)
            self._roadmap = Roadmap(orca, problem, p)
        self._simulator = orca
        self._stalled_time = np.zeros(problem.n_robots)
        self._limited_periods = 0
        self._periods = 0
        return EpisodeSetup(self.control_period, self.running_cost)

    def preferred_velocities(self, positions: np.ndarray) -> np.ndarray:
        """Preferred ground velocities ``(n_robots, 2)``: cruise, braking curve, linear capture."""
        if self.problem is None:
            raise RuntimeError("ORCAController used before reset(problem)")
        p = self.parameters
        error = positions - self.problem.goals
        distance = np.sqrt(np.add.reduce(error * error, axis=1, keepdims=True))  # np.linalg.norm
        speed = np.minimum(
            np.minimum(p.max_speed, np.sqrt(2 * p.approach_deceleration * distance)),
            p.capture * distance,
        )
        preferred = -speed * error / np.maximum(distance, 1e-12)
        if self._roadmap is not None:
            goals = self.problem.goals.tolist()
            for i, position in enumerate(positions.tolist()):
                found = self._roadmap.waypoint(tuple(position), tuple(goals[i]), i)
                if found is None:
                    continue
                waypoint, length = found
                heading = waypoint - positions[i]
                run = max(float(np.hypot(*heading)), 1e-12)
                cruise = min(p.max_speed, math.sqrt(2 * p.approach_deceleration * length))
                preferred[i] = min(cruise, p.capture * length) * heading / run
        if p.perturbation > 0:
            away = distance[:, 0] > 2 * p.max_speed / max(p.capture, 1e-12)
            noise = self._rng.normal(scale=p.perturbation, size=preferred.shape)
            preferred[away] += noise[away]
        return preferred

    def _give_way(
        self, positions: np.ndarray, ground: np.ndarray, preferred: np.ndarray
    ) -> np.ndarray:
        """Priority rule against deadlock at a bottleneck (with obstacles only).

        A robot that has crawled (ground speed below ``yield_speed / 4``) away from its goal for
        ``yield_wait`` seconds gives way to the first robot of lower index within
        ``yield_distance`` that is not home: it backs away from that robot at ``yield_speed``
        until the two are farther apart than ``yield_distance`` or the other is home. A robot
        crawling with nobody to give way to is blocked by robots parked at their goals: its
        roadmap is replanned once with them as discs of twice the agent radius (no leg of its
        path may pass closer), which may send it round the far side of an obstacle.
        """
        p, problem = self.parameters, self.problem
        error = positions - problem.goals
        away = np.hypot(error[:, 0], error[:, 1]) > 5.0
        crawling = away & (np.hypot(ground[:, 0], ground[:, 1]) < p.yield_speed / 4)
        self._crawl = np.where(crawling, self._crawl + self.control_period, 0.0)
        reach = p.yield_distance
        offsets = positions[:, None] - positions[None]
        apart = np.hypot(offsets[..., 0], offsets[..., 1])
        out = preferred.copy()
        for i in range(problem.n_robots):
            j = self._yielding[i]
            if j >= 0 and (apart[i, j] > reach or not away[j]):
                self._yielding[i] = j = -1
            if j < 0 and self._crawl[i] >= p.yield_wait:
                ahead = [k for k in range(i) if away[k] and apart[i, k] <= reach]
                if ahead:
                    self._yielding[i] = j = ahead[0]
                    self._yields += 1
            if j < 0 and self._crawl[i] >= p.yield_wait and i not in self._replanned:
                # nobody to give way to: a robot parked at its goal blocks the path; go round it
                parked = ~away
                parked[i] = False
                if np.any(parked):
                    clear = 2 * self._roadmap.radius
                    self._roadmap.avoid(i, positions[parked], clear)
                    self._replanned.add(i)
            if j >= 0:
                out[i] = p.yield_speed * offsets[i, j] / max(apart[i, j], 1e-9)
        return out

    def _brake_for_obstacles(self, positions: np.ndarray, velocities: np.ndarray) -> np.ndarray:
        """Cap each velocity's component towards every obstacle at what the robot can stop
        from at ``obstacle_braking`` before ``r_s + obstacle_margin`` (plus its radius) from
        the obstacle's surface: ``v . n >= -sqrt(2 a (c - edge))``, ``n`` the outward normal at
        the nearest point, ``c`` the centre's clearance; obstacles taken in turn, nearest last.
        """
        p, problem = self.parameters, self.problem
        edge = problem.safety_distance + p.obstacle_margin + problem.robot_radius
        out = velocities.copy()
        rows = []
        for obstacle in problem.obstacles:
            distance, normal = obstacle.distance_and_gradient(positions)
            rows.append((distance, normal))
        for distance, normal in sorted(rows, key=lambda row: -float(np.min(row[0]))):
            allowed = np.sqrt(2 * p.obstacle_braking * np.maximum(distance - edge, 0.0))
            approach = -np.sum(out * normal, axis=1)
            excess = np.maximum(approach - allowed, 0.0)
            out += excess[:, None] * normal
        return out

    def act(self, observation: Observation) -> np.ndarray:
        """Bounded inputs ``(n_robots, 2)`` for one control period."""
        if self.problem is None:
            raise RuntimeError("ORCAController.act called before reset(problem)")
        problem, p, orca = self.problem, self.parameters, self._simulator
        ground = observation.velocities + self.wind.update(observation)
        preferred = self.preferred_velocities(observation.positions)
        if self._roadmap is not None:
            preferred = self._give_way(observation.positions, ground, preferred)
        # plain floats: pyrvo converts tuples of Python floats fastest
        rows = zip(observation.positions.tolist(), ground.tolist(), preferred.tolist())
        for i, (position, velocity, wanted) in enumerate(rows):
            orca.set_agent_position(i, tuple(position))
            orca.set_agent_velocity(i, tuple(velocity))
            orca.set_agent_pref_velocity(i, tuple(wanted))
        orca.do_step()
        get = orca.get_agent_velocity
        target = np.array([get(i).to_tuple() for i in range(problem.n_robots)])
        if problem.obstacles and p.obstacle_braking > 0:
            target = self._brake_for_obstacles(observation.positions, target)
        acceleration = p.tracking_gain * (target - ground)
        command = acceleration / problem.input_gain
        bounded = np.clip(command, -problem.input_bound, problem.input_bound)
        self._periods += 1
        self._limited_periods += int(np.any(bounded != command))
        error = observation.positions - problem.goals
        far = np.sqrt(np.add.reduce(error * error, axis=1)) > 5.0
        slow = np.sqrt(np.add.reduce(ground * ground, axis=1)) < _STALL_SPEED
        self._stalled_time += self.control_period * (far & slow)
        return bounded

    def summary(self) -> ControllerReport:
        """Parameters, the share of periods with a saturated input and each robot's stalled time
        (away from its goal at ground speed below 0.1 m/s: a deadlock shows here).
        """
        details = {
            "parameters": asdict(self.parameters),
            "saturated_periods": self._limited_periods,
            "periods": self._periods,
            "stalled_time_s": [round(float(t), 3) for t in self._stalled_time],
            "obstacles": len(self.problem.obstacles) if self.problem is not None else 0,
            "give_way_events": self._yields,
            "replanned_robots": sorted(int(i) for i in getattr(self, "_replanned", ())),
        }
        return ControllerReport(mode="none", details=details)

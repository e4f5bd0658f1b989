"""Robot-obstacle clearance, measured with FCL, between samples too.

The *clearance* of robot ``i`` from obstacle ``k`` is the signed distance between their
surfaces (negative when the robot is inside), measured by FCL between the robot's shape and the
obstacle's geom (:mod:`harness.scenario.obstacles`). A robot closer than ``r_s`` to an obstacle
is an *obstacle violation*.

How it is measured
------------------
The obstacles sit, static, in a :class:`fcl.DynamicAABBTreeCollisionManager`. Between two
samples a robot moves on the straight segment from its previous position to the new one (the
physics step is short; the true path differs from the chord by at most ``|a| dt^2 / 8``).

1. *Skipping far robots.* Each robot keeps a lower bound on its clearance to every obstacle: the
   last measured clearance minus the path length travelled since (the distance is 1-Lipschitz
   in the robot's position). A robot whose bound is at least ``r_s`` and at least the run's
   smallest clearance is not queried; its whole path since the last query is certified.
2. *The nearest obstacle.* Otherwise the manager's distance query (broadphase, then FCL's
   narrowphase on the candidates) gives the robot's clearance at the new sample.
3. *Between samples.* If that clearance is below ``r_s`` plus the step's length, the manager's
   collision query with a sphere around the segment (radius: the robot's bounding radius plus
   ``r_s`` plus half the step) lists every obstacle that may come within ``r_s`` on the segment.
   For each, the clearance along the segment is a *convex* function of the position (a convex
   shape translating against a convex obstacle), so the tangent lines at both ends (FCL's
   nearest points give the slopes) bound it from below. Only if that bound dips below ``r_s``
   (or, during a violation, below its lowest value so far) is the minimum searched (golden
   section); a minimum below ``r_s`` with both ends outside is a violation between the samples,
   whose entry and exit are found by bisection. A fast robot that crosses a thin wall between
   two samples is caught this way, and a violation's ``min_clearance`` is the depth reached
   between samples, not only at them.

Time convention: as for pairs, a violation seen at samples runs from the first sample inside to
the first sample outside, ``[start, end)``; one that begins and ends between two samples runs
from its entry to its exit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import fcl
import numpy as np

from harness.scenario.obstacles import GeomShape, fcl_object, planar_depth, shape_distance

__all__ = ["ClearanceMonitor", "ObstacleViolation"]

_GOLDEN = (math.sqrt(5) - 1) / 2
_SEARCH_STEPS = 60


@dataclass(frozen=True)
class ObstacleViolation:
    """One robot closer than ``r_s`` to one obstacle over one stretch of time.

    Parameters
    ----------
    robot : str
    obstacle : str
        The obstacle's geom name.
    start, end : float
        The stretch ``[start, end)``, s.
    min_clearance : float
        Smallest clearance during the stretch, m (negative: inside the obstacle).
    """

    robot: str
    obstacle: str
    start: float
    end: float
    min_clearance: float

    @property
    def duration(self) -> float:
        """``end - start``, s."""
        return self.end - self.start

    def to_dict(self) -> dict[str, object]:
        """JSON-ready plain data."""
        return {
            "robot": self.robot,
            "obstacle": self.obstacle,
            "start": self.start,
            "end": self.end,
            "min_clearance": self.min_clearance,
        }


class ClearanceMonitor:
    """Clearances of robots from static obstacles over a run (see the module's docstring).

    Parameters
    ----------
    names : sequence of str
        Robot names.
    radii : (n_robots,) array
        Radius of each robot without a shape; for a robot with one, its bounding radius.
    shapes : sequence of GeomShape or None
        Each robot's shape (``None``: a disc of its radius).
    obstacles : sequence of GeomShape
    safety_distance : float
    """

    def __init__(
        self,
        names: Sequence[str],
        radii: np.ndarray,
        shapes: Sequence[GeomShape | None],
        obstacles: Sequence[GeomShape],
        safety_distance: float,
    ) -> None:
        self._names = tuple(names)
        self._obstacles = tuple(obstacles)
        self._safety = float(safety_distance)
        self._slack = 1e-9 * max(1.0, self._safety)
        n = len(self._names)
        self._bounding = np.array(
            [
                radii[k]
                if shape is None
                else math.hypot(*shape.offset) + shape.planar.bounding_radius
                for k, shape in enumerate(shapes)
            ],
            dtype=float,
        ).reshape(n)
        self._shapes = tuple(shapes)
        self._radii = [float(r) for r in radii]
        self._robots = [fcl_object(shape, radii[k]) for k, shape in enumerate(shapes)]
        self._robot_offsets = [robot.getTranslation().copy() for robot in self._robots]
        self._solids = [fcl_object(obstacle) for obstacle in self._obstacles]
        # python-fcl hands callbacks fresh wrappers: obstacles are found again by their pose
        self._by_pose: dict[tuple[float, ...], list[int]] = {}
        for index, solid in enumerate(self._solids):
            self._by_pose.setdefault(self._pose(solid), []).append(index)
        self._manager = fcl.DynamicAABBTreeCollisionManager()
        if self._solids:
            self._manager.registerObjects(self._solids)
            self._manager.setup()
        self._bound = np.full(n, -math.inf)
        self._previous: np.ndarray | None = None
        self._previous_time: float | None = None
        self.min_clearance = math.inf
        self.worst: tuple[int, int] | None = None
        self.worst_time: float | None = None
        self._open: dict[tuple[int, int], list[float]] = {}  # (robot, obstacle) -> [start, low]
        self._closed: list[tuple[float, tuple[int, int], float, float]] = []

    @staticmethod
    def _pose(solid: fcl.CollisionObject) -> tuple[float, ...]:
        return (*solid.getTranslation().tolist(), *solid.getQuatRotation().tolist())

    # --- distances ----------------------------------------------------------------------
    def _place(self, robot: int, point: np.ndarray) -> fcl.CollisionObject:
        body = self._robots[robot]
        offset = self._robot_offsets[robot]
        body.setTranslation(np.array([point[0] + offset[0], point[1] + offset[1], offset[2]]))
        return body

    def _distance(self, robot: int, obstacle: int, point: np.ndarray) -> tuple[float, np.ndarray]:
        distance, normal = shape_distance(self._place(robot, point), self._solids[obstacle])
        if distance > 0:
            return distance, normal
        shape = self._shapes[robot]
        return planar_depth(
            None if shape is None else shape.planar,
            self._radii[robot],
            point,
            self._obstacles[obstacle].planar,
            np.zeros(2),
        )

    def _nearest(self, robot: int, point: np.ndarray) -> tuple[float, int]:
        body = self._place(robot, point)
        best = [math.inf, -1]
        by_pose, solids = self._by_pose, self._solids

        def visit(solid, _robot, _data) -> tuple[bool, float]:
            for index in by_pose[self._pose(solid)]:
                distance, _ = shape_distance(body, solids[index])
                if distance <= 0:
                    distance = self._distance(robot, index, point)[0]
                if distance < best[0] or (distance == best[0] and index < best[1]):
                    best[0], best[1] = distance, index
            return False, max(best[0], 0.0)

        self._manager.distance(body, None, visit)
        return best[0], best[1]

    def _candidates(self, robot: int, start: np.ndarray, end: np.ndarray) -> set[int]:
        middle = 0.5 * (start + end)
        reach = self._bounding[robot] + self._safety + 0.5 * math.dist(start, end)
        query = fcl.CollisionObject(
            fcl.Sphere(reach + self._slack), fcl.Transform(np.array([middle[0], middle[1], 0.0]))
        )
        found: set[int] = set()

        def visit(solid, _query, _data) -> bool:
            found.update(self._by_pose[self._pose(solid)])
            return False

        self._manager.collide(query, None, visit)
        return found

    # --- samples -------------------------------------------------------------------------
    def update(self, time: float, points: np.ndarray) -> None:
        """Record the sample ``points`` ``(n_robots, 2)`` at ``time`` (checked by the caller)."""
        if not self._obstacles:
            return
        previous = self._previous
        if previous is None:
            steps = np.zeros(len(points))
            previous = points
        else:
            offsets = points - previous
            steps = np.sqrt((offsets * offsets).sum(axis=1))
            self._bound -= steps
        threshold = max(self._safety, self.min_clearance) + self._slack
        active = {robot for robot, _ in self._open}
        active.update(np.flatnonzero(self._bound < threshold).tolist())
        for robot in sorted(active):
            self._measure(robot, time, previous[robot], points[robot], float(steps[robot]))
        self._previous = points.copy()
        self._previous_time = time

    def _measure(
        self, robot: int, time: float, start: np.ndarray, end: np.ndarray, step: float
    ) -> None:
        nearest, index = self._nearest(robot, end)
        self._bound[robot] = nearest
        self._lower_minimum(nearest, robot, index, time)
        open_here = [key for key in self._open if key[0] == robot]
        if nearest >= self._safety + step and not open_here:
            return
        candidates = self._candidates(robot, start, end) | {key[1] for key in open_here}
        for obstacle in sorted(candidates):
            self._segment(robot, obstacle, time, start, end)

    def _lower_minimum(self, clearance: float, robot: int, obstacle: int, time: float) -> None:
        if clearance < self.min_clearance:
            self.min_clearance = clearance
            self.worst = (robot, obstacle)
            self.worst_time = time

    def _segment(
        self, robot: int, obstacle: int, time: float, start: np.ndarray, end: np.ndarray
    ) -> None:
        key = (robot, obstacle)
        safety = self._safety
        at_end, normal_end = self._distance(robot, obstacle, end)
        current = self._open.get(key)
        inside = current is not None or at_end < safety
        lowest, lowest_at = self._interior_minimum(
            robot, obstacle, start, end, at_end, normal_end, inside, current
        )
        began = self._previous_time
        if lowest is not None:
            self._lower_minimum(lowest, robot, obstacle, began + lowest_at * (time - began))
        if not inside:
            if lowest is not None and lowest < safety:  # in and out between the samples
                self._closed.append(
                    self._tunnel(robot, obstacle, time, start, end, lowest, lowest_at)
                )
            return
        low = min(
            at_end, current[1] if current else math.inf, math.inf if lowest is None else lowest
        )
        if current is None:
            self._open[key] = [time, low]
        elif at_end < safety:
            current[1] = low
        else:  # left between the samples: closed at the first sample outside
            self._closed.append((current[0], key, time, low))
            del self._open[key]

    def _interior_minimum(
        self,
        robot: int,
        obstacle: int,
        start: np.ndarray,
        end: np.ndarray,
        at_end: float,
        normal_end: np.ndarray,
        inside: bool,
        current: list[float] | None,
    ) -> tuple[float | None, float]:
        """The smallest clearance strictly inside the segment, when it may matter: below
        ``r_s`` (a violation between samples) or, during a violation, below its low so far.
        ``(None, 0)`` when the convex bound says the minimum is at an end or cannot matter.
        """
        if self._previous_time is None:
            return None, 0.0
        motion = end - start
        if not motion.any():
            return None, 0.0
        at_start, normal_start = self._distance(robot, obstacle, start)
        slope_start, slope_end = float(normal_start @ motion), float(normal_end @ motion)
        if slope_start >= 0 or slope_end <= 0:
            return None, 0.0  # convex: the minimum is at an end
        crossing = (at_end - at_start - slope_end) / (slope_start - slope_end)
        bound = at_start + slope_start * crossing  # where the tangent lines meet
        floor = (
            min(at_start, at_end, current[1] if current else math.inf) if inside else self._safety
        )
        if bound >= floor:
            return None, 0.0
        return self._golden(robot, obstacle, start, motion)

    def _golden(
        self, robot: int, obstacle: int, start: np.ndarray, motion: np.ndarray
    ) -> tuple[float, float]:
        """Golden-section search for the minimum of the (convex) clearance on the segment:
        ``(minimum, fraction)``.
        """

        def clearance(fraction: float) -> float:
            return self._distance(robot, obstacle, start + fraction * motion)[0]

        low, high = 0.0, 1.0
        left, right = high - _GOLDEN * (high - low), low + _GOLDEN * (high - low)
        value_left, value_right = clearance(left), clearance(right)
        for _ in range(_SEARCH_STEPS):
            if value_left < value_right:
                high, right, value_right = right, left, value_left
                left = high - _GOLDEN * (high - low)
                value_left = clearance(left)
            else:
                low, left, value_left = left, right, value_right
                right = low + _GOLDEN * (high - low)
                value_right = clearance(right)
        if value_left < value_right:
            return value_left, left
        return value_right, right

    def _tunnel(
        self,
        robot: int,
        obstacle: int,
        time: float,
        start: np.ndarray,
        end: np.ndarray,
        lowest: float,
        lowest_at: float,
    ) -> tuple[float, tuple[int, int], float, float]:
        """A violation entirely between two samples, entry and exit by bisection."""
        motion = end - start

        def clearance(fraction: float) -> float:
            return self._distance(robot, obstacle, start + fraction * motion)[0]

        entry = self._crossing(clearance, 0.0, lowest_at)
        exit_ = self._crossing(clearance, 1.0, lowest_at)
        began = self._previous_time
        duration = time - began
        return (began + entry * duration, (robot, obstacle), began + exit_ * duration, lowest)

    def _crossing(self, clearance, outside: float, inside: float) -> float:
        """Bisection for where the clearance crosses ``r_s`` between ``outside`` (>= r_s)
        and ``inside`` (< r_s); returns the first fraction inside.
        """
        for _ in range(_SEARCH_STEPS):
            middle = 0.5 * (outside + inside)
            if middle in (outside, inside):
                break
            if clearance(middle) < self._safety:
                inside = middle
            else:
                outside = middle
        return inside

    # --- report --------------------------------------------------------------------------
    def violations(self, end_time: float) -> tuple[ObstacleViolation, ...]:
        """Every stretch so far, ordered by start, robot, obstacle; open ones end at
        ``end_time``.
        """
        records = list(self._closed)
        records += [(start, key, end_time, low) for key, (start, low) in self._open.items()]
        records.sort(key=lambda record: (record[0], record[1]))
        return tuple(
            ObstacleViolation(
                robot=self._names[key[0]],
                obstacle=self._obstacles[key[1]].name,
                start=start,
                end=end,
                min_clearance=low,
            )
            for start, key, end, low in records
        )

    def worst_names(self) -> tuple[str, str] | None:
        """``(robot, obstacle)`` where the smallest clearance was seen, or None."""
        if self.worst is None:
            return None
        return (self._names[self.worst[0]], self._obstacles[self.worst[1]].name)

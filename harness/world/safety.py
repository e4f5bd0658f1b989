"""Safety monitor: separations and violations of the safety distance ``r_s``, measured with FCL.

The paper keeps robots apart by the repulsor of eqs. 9-11 with safety distance ``r_s``; the harness
*measures* whether that worked. Every physics step the world hands the monitor the planar robot
positions; the monitor keeps a python-fcl broadphase manager
(:class:`fcl.DynamicAABBTreeCollisionManager`) of one sphere per robot and records

- the smallest separation over the run, with the pair and the time where it happened;
- each *violation*: a maximal run of samples during which one pair's separation is below ``r_s``.

The separation of robots ``i`` and ``j`` with radii ``r_i``, ``r_j`` (0 for point masses) is the
surface distance

.. math::

    d_{ij} = \\lVert L_i - L_j \\rVert - r_i - r_j,

negative when the bodies overlap (robots do not collide physically in the harness; overlap is
measured, not prevented).

How FCL is used
---------------
Each robot is a sphere of radius ``r_i + r_s / 2`` centred at ``(x_i, y_i, 0)``: two such spheres
intersect exactly when ``d_ij < r_s``. Each update moves the spheres, refits the tree
(``manager.update()``) and

1. runs the broadphase self-collision query; its callback receives every pair whose bounding boxes
   overlap (a superset of the pairs within ``r_s``) and evaluates ``d_ij`` in closed form;
2. only if no pair is within ``r_s``, runs the broadphase self-distance query for the minimum, again
   evaluating each candidate pair in closed form (bounding-box distances never exceed sphere
   distances, so the tree's pruning is exact).

FCL's own narrowphase is not used for the numbers: ``fcl.distance`` returns ``-1`` on overlap
unless signed distance is requested, and the closed form is exact for spheres anyway.

Time convention
---------------
Samples are held until the next one (zero-order hold): a violation that starts at the sample at
``t_k`` and is gone at the sample at ``t_m`` is reported as ``[start, end) = [t_k, t_m)``; one still
open when the run ends is closed at the ``end_time`` given to :meth:`SafetyMonitor.report`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import fcl
import numpy as np

from harness.scenario.obstacles import GeomShape, fcl_object, planar_depth, shape_distance
from harness.world.clearance import ClearanceMonitor
from harness.world.safety_report import SafetyReport, Violation

__all__ = ["SafetyError", "SafetyMonitor"]


class SafetyError(ValueError):
    """A safety-monitor input is of the wrong shape, out of range or out of order."""


class SafetyMonitor:
    """Track pairwise separations every physics step with an FCL broadphase manager.

    Parameters
    ----------
    names : sequence of str, length n_robots
        Unique robot names, used in reports.
    radii : (n_robots,) array
        Body radii, m; 0 for point masses (separation is then the centre distance).
    safety_distance : float
        ``r_s``, m, positive.
    shapes : sequence of GeomShape or None, optional
        Each robot's shape (:mod:`harness.scenario.obstacles`); ``None`` (or no sequence): a
        disc of its radius. A shape that is not a disc about the robot's centre is measured by
        FCL's narrowphase; ``radii`` must then hold its bounding radius.
    obstacles : sequence of GeomShape, optional
        Static obstacles; their clearances are measured by
        :class:`~harness.world.clearance.ClearanceMonitor`, between samples too.

    Examples
    --------
    >>> monitor = SafetyMonitor(["a", "b"], np.zeros(2), safety_distance=30.0)
    >>> monitor.update(0.0, np.array([[0.0, 0.0], [40.0, 0.0]]))
    40.0
    >>> monitor.update(0.1, np.array([[0.0, 0.0], [20.0, 0.0]]))
    20.0
    >>> monitor.report(0.2).violations[0].start
    0.1
    """

    def __init__(
        self,
        names: Sequence[str],
        radii: np.ndarray,
        safety_distance: float,
        *,
        shapes: Sequence[GeomShape | None] | None = None,
        obstacles: Sequence[GeomShape] = (),
    ) -> None:
        names = tuple(names)
        if any(not isinstance(name, str) for name in names):
            raise SafetyError(f"names must be strings; got {list(names)!r}")
        if len(set(names)) != len(names):
            raise SafetyError(f"names must be unique; got {list(names)!r} (rename the duplicates)")
        n_robots = len(names)
        radii_array = np.asarray(radii, dtype=float)
        if radii_array.shape != (n_robots,):
            raise SafetyError(
                f"radii must have shape ({n_robots},), one per name; got shape {radii_array.shape}"
            )
        if not np.all(np.isfinite(radii_array)) or np.any(radii_array < 0):
            raise SafetyError(
                f"radii must be finite and >= 0 (0 for point masses); got {radii_array.tolist()}"
            )
        safety_distance = float(safety_distance)
        if not math.isfinite(safety_distance) or safety_distance <= 0:
            raise SafetyError(
                f"safety_distance must be a positive finite number of metres; got {safety_distance}"
            )
        shapes = tuple(shapes) if shapes is not None else (None,) * n_robots
        if len(shapes) != n_robots:
            raise SafetyError(
                f"shapes must have {n_robots} entries, one per name; got {len(shapes)}"
            )
        obstacles = tuple(obstacles)
        self._names = names
        self._n_robots = n_robots
        self._radii = radii_array.copy()
        self._radii_list = self._radii.tolist()
        self._safety_distance = safety_distance
        self._centres = np.zeros(3)
        self._last_time: float | None = None
        self._min_separation = math.inf
        self._worst_pair: tuple[int, int] | None = None
        self._worst_time: float | None = None
        # pair -> [start, min_separation] of the violation in progress
        self._open: dict[tuple[int, int], list[float]] = {}
        self._closed: list[tuple[float, tuple[int, int], float, float]] = []

        # python-fcl hands callbacks fresh wrappers that hide user data, so each sphere carries
        # its index in its orientation (a rotation about z by index * step), which does not change
        # a sphere's geometry or bounding box.
        self._angle_step = math.pi / (n_robots + 1)
        self._objects = []
        # A hair of extra inflation keeps rounding in the tree from dropping a pair just inside
        # r_s; candidates are filtered exactly, so it costs nothing in accuracy.
        slack = 1e-6 * max(1.0, safety_distance)
        for index, radius in enumerate(self._radii_list):
            sphere = fcl.CollisionObject(fcl.Sphere(radius + safety_distance / 2 + slack))
            angle = index * self._angle_step
            cosine, sine = math.cos(angle), math.sin(angle)
            sphere.setRotation(np.array([[cosine, -sine, 0.0], [sine, cosine, 0.0], [0, 0, 1.0]]))
            self._objects.append(sphere)
        self._index_by_z = {
            float(sphere.getQuatRotation()[3]): index for index, sphere in enumerate(self._objects)
        }
        self._manager = fcl.DynamicAABBTreeCollisionManager()
        if n_robots:
            self._manager.registerObjects(self._objects)
            self._manager.setup()
        self._translation = np.zeros(3)
        self._shapes = shapes
        # a robot is round when its separation has the closed form (a disc about its centre)
        self._round = [
            shape is None or (shape.is_disc and not shape.offset.any()) for shape in shapes
        ]
        self._bodies = (
            None if all(self._round) else [fcl_object(s, r) for s, r in zip(shapes, radii_array)]
        )
        self._body_offsets = (
            None if self._bodies is None else [b.getTranslation().copy() for b in self._bodies]
        )
        self._n_obstacles = len(obstacles)
        self._clearance = ClearanceMonitor(names, radii_array, shapes, obstacles, safety_distance)

    @classmethod
    def for_scenario(cls, scenario) -> SafetyMonitor:
        """The monitor of a loaded :class:`~harness.scenario.Scenario`: its robots' names,
        radii and shapes, its safety distance and its obstacles.
        """
        problem = scenario.problem
        return cls(
            problem.robot_names,
            problem.robot_radius,
            problem.safety_distance,
            shapes=scenario.robot_shapes or None,
            obstacles=scenario.obstacles,
        )

    @property
    def needs_every_sample(self) -> bool:
        """Whether :meth:`update` must see every sample: with obstacles (their clearance is
        checked between consecutive samples) or with robots that are not discs. Without
        either, a caller may skip samples at which no pair is within ``r_s`` or below the
        running minimum (the report is the same).
        """
        return bool(self._n_obstacles) or not all(self._round)

    @property
    def names(self) -> tuple[str, ...]:
        """Robot names, in input order."""
        return self._names

    @property
    def safety_distance(self) -> float:
        """``r_s``, m."""
        return self._safety_distance

    def _index(self, sphere: fcl.CollisionObject) -> int:
        quaternion = sphere.getQuatRotation()
        index = self._index_by_z.get(quaternion[3])
        if index is None:
            index = round(2.0 * math.atan2(quaternion[3], quaternion[0]) / self._angle_step)
        return index

    def _separation(self, i: int, j: int) -> float:
        pi, pj = self._points[i], self._points[j]
        if self._bodies is None or (self._round[i] and self._round[j]):
            return (
                math.hypot(pi[0] - pj[0], pi[1] - pj[1]) - self._radii_list[i] - self._radii_list[j]
            )
        first, second = self._bodies[i], self._bodies[j]
        for body, offset, (x, y) in (
            (first, self._body_offsets[i], pi),
            (second, self._body_offsets[j], pj),
        ):
            body.setTranslation(np.array([x + offset[0], y + offset[1], offset[2]]))
        distance = shape_distance(first, second)[0]
        if distance > 0:
            return distance
        shape_i, shape_j = self._shapes[i], self._shapes[j]
        if shape_j is None:  # measure the disc against the shape
            (shape_i, pi, i), (shape_j, pj, j) = (shape_j, pj, j), (shape_i, pi, i)
        return planar_depth(
            None if shape_i is None else shape_i.planar,
            self._radii_list[i],
            np.asarray(pi),
            shape_j.planar,
            np.asarray(pj),
        )[0]

    def update(self, time: float, positions: np.ndarray) -> float:
        """Record one sample.

        Parameters
        ----------
        time : float
            Sample time, s; not earlier than the previous sample.
        positions : (n_robots, 2) array
            Planar robot positions ``L_i``, m, in the order of ``names``.

        Returns
        -------
        float
            This sample's smallest separation, m (``inf`` with fewer than two robots).
        """
        time = float(time)
        if not math.isfinite(time):
            raise SafetyError(f"time must be finite; got {time}")
        if self._last_time is not None and time < self._last_time:
            raise SafetyError(
                f"time must not decrease; got {time} after {self._last_time} "
                "(call update in time order, or use a new SafetyMonitor per run)"
            )
        points = np.asarray(positions, dtype=float)
        if points.shape != (self._n_robots, 2):
            raise SafetyError(
                f"positions must have shape ({self._n_robots}, 2), planar (x, y) per robot; "
                f"got shape {points.shape}"
            )
        # a sum is finite only if every term is (the full check runs only when it is not)
        if not math.isfinite(points.sum()) and not np.all(np.isfinite(points)):
            raise SafetyError(f"positions must be finite; got {points.tolist()}")
        self._last_time = time
        if self._n_obstacles:
            self._clearance.update(time, points)
        if self._n_robots < 2:
            return math.inf

        self._points = points.tolist()
        translation = self._translation
        for sphere, (x, y) in zip(self._objects, self._points, strict=True):
            translation[0] = x
            translation[1] = y
            sphere.setTranslation(translation)
        self._manager.update()

        close: dict[tuple[int, int], float] = {}
        safety_distance = self._safety_distance

        def collect_close(first, second, _data) -> bool:
            i, j = self._index(first), self._index(second)
            pair = (i, j) if i < j else (j, i)
            separation = self._separation(*pair)
            if separation < safety_distance:
                close[pair] = separation
            return False

        self._manager.collide(None, collect_close)

        if close:
            best_pair = min(close, key=lambda pair: (close[pair], pair))
            best = close[best_pair]
        else:
            nearest: list = [math.inf, None]

            def collect_nearest(first, second, _data) -> tuple[bool, float]:
                i, j = self._index(first), self._index(second)
                pair = (i, j) if i < j else (j, i)
                separation = self._separation(*pair)
                if (separation, pair) < (nearest[0], nearest[1] or (math.inf, math.inf)):
                    nearest[0], nearest[1] = separation, pair
                # the tree prunes with distances between the inflated spheres
                return False, max(nearest[0] - safety_distance, 0.0)

            self._manager.distance(None, collect_nearest)
            best, best_pair = nearest
        if best < self._min_separation:
            self._min_separation = best
            self._worst_pair = best_pair
            self._worst_time = time

        for pair in [pair for pair in self._open if pair not in close]:
            start, pair_min = self._open.pop(pair)
            self._closed.append((start, pair, time, pair_min))
        for pair, separation in close.items():
            current = self._open.get(pair)
            if current is None:
                self._open[pair] = [time, separation]
            elif separation < current[1]:
                current[1] = separation
        return best

    def report(self, end_time: float) -> SafetyReport:
        """Summarise the run so far; violations still open are closed at ``end_time``.

        Parameters
        ----------
        end_time : float
            End of the run, s; not earlier than the last sample.

        Returns
        -------
        SafetyReport
        """
        end_time = float(end_time)
        if not math.isfinite(end_time) or (
            self._last_time is not None and end_time < self._last_time
        ):
            raise SafetyError(
                f"end_time must be finite and not before the last sample at {self._last_time}; "
                f"got {end_time}"
            )
        records = list(self._closed)
        records += [(start, pair, end_time, low) for pair, (start, low) in self._open.items()]
        records.sort(key=lambda record: (record[0], record[1]))
        violations = tuple(
            Violation(pair=self._pair_names(pair), start=start, end=end, min_separation=low)
            for start, pair, end, low in records
        )
        return SafetyReport(
            min_separation=self._min_separation,
            worst_pair=None if self._worst_pair is None else self._pair_names(self._worst_pair),
            worst_time=self._worst_time,
            safety_distance=self._safety_distance,
            violations=violations,
            n_obstacles=self._n_obstacles,
            min_obstacle_clearance=self._clearance.min_clearance,
            worst_obstacle=self._clearance.worst_names(),
            worst_obstacle_time=self._clearance.worst_time,
            obstacle_violations=self._clearance.violations(end_time),
        )

    def _pair_names(self, pair: tuple[int, int]) -> tuple[str, str]:
        return (self._names[pair[0]], self._names[pair[1]])

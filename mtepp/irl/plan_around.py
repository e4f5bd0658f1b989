"""Plan around what does not move: the heading a robot's own value is read on.

The pair term (:mod:`mtepp.irl.pair_term`) and the obstacle term
(:mod:`mtepp.irl.obstacle_term`) are barriers on a predicted miss distance: their gradients turn
the velocity away from a neighbour or a wall, and the robot's own value pulls it back towards its
goal. When a *static* thing sits on or near the straight path, a parked neighbour (one that holds
its goal for the rest of the run, :mod:`mtepp.irl.arrival`) or an obstacle of the known map, the
two pulls can cancel: the robot settles in front of it, or in the saddle between two of them, and
crawls (on the generated layout ``generated_n5_s110`` robot 5 stayed 40-50 m from the parked
robots 1 and 4 at 0.1-0.2 m/s for 100 s). Neither term knows a way around: the barrier only says
"not here", the own value only "straight to the goal".

**The map.** Every static shape ``K_k`` (an obstacle, or the disc of a parked robot ``j`` of
radius ``radius_j`` centred on its goal, which it holds) is inflated by the clearance robot ``i``
keeps from it, ``C_i = r_s + margin + radius_i`` (surface to centre; ``margin`` is
:attr:`mtepp.irl.pair_term.PairTerm.static_margin`). Each inflated shape is replaced by the
circumscribed polygon of ``sides`` support lines ``u_m . x = h_k(u_m) + C_i (1 + slack)`` (``h_k``
the support function, :func:`mtepp.irl.obstacle_term.support`; its vertices lie outside the
inflated shape, its edges touch it), and the vertices that lie inside another inflated shape are
dropped. Two vertices see each other when the segment between them keeps ``C_i`` from every
shape; the lengths of those segments form the visibility graph, and Dijkstra from the goal gives
each vertex its shortest distance to the goal around the shapes
(:func:`scipy.sparse.csgraph.dijkstra`). The graph changes only when a robot parks, so it is kept
for each (robot, parked set), and built only for a robot that may take the plan; in a large team
it holds the ``max_parked`` parked robots nearest to the robot when it is built (every obstacle
is kept), since its cost grows with the square of the corners. A shape whose inflated set
contains the robot's goal is left out of that robot's map (it cannot be planned around; the
barriers handle it).

**The heading.** While the segment from the robot at ``L`` to its goal keeps ``C_i`` from every
shape the robot heads for its goal. Otherwise it heads for the visible vertex ``v`` with the
least ``|L - v| + d(v)``, the first leg of the shortest path around the shapes (a robot already
closer than ``C_i`` to a shape may leave along any segment that does not get closer). The own
value is then read at the *virtual error* ``e_v = -|e| h``, a goal at the same distance along
that heading ``h`` (:meth:`mtepp.irl.input_law.InputLaw.plan_around`): it keeps its speed
profile and only its direction changes. The heading jumps where the best vertex changes (by at
most the polygon's exterior angle, ``2 pi / sides``, when the robot rounds a shape) and where the
straight path becomes free.

**Bottlenecks** (:class:`Bottlenecks`, settings :class:`Bottleneck`). The plan knows static
shapes only: two robots that meet head-on in a corridor too narrow for them to pass in are each
on a clear straight path, and the pair term then pushes them sideways into the walls (or, with
the wall barrier, too close to each other). Along the segment between two robots heading for
each other, a point where no two positions ``r_s + radius_i + radius_j + margin`` apart across
the segment both keep ``r_s + radius + margin`` from the walls is *narrow*
(:func:`narrow_stretch`); a narrow stretch at least ``length`` long is a bottleneck (a doorway
in a thin wall is shorter: robots pass either side of it). The robot already in it goes first
(the lower index when both or neither are); the other gets a *plug*, a thin box across the
stretch's middle as wide as its free band, as one more shape of its own map: its plan takes it
round the passage until the first robot is parked, whose disc then stands in the map instead.
Waiting at the entrance is not enough when the first robot's goal lies in front of it
(``models/corridor_head_on.xml``: a robot parked 30 m outside the corridor leaves no way in
that keeps ``r_s`` from it).

**Gaps.** Two parked robots whose inflated discs overlap at ``C_i`` wall off the gap between
them, though a robot could pass there at a little less than ``C_i`` from each
(``generated_n3_s101``: goals 83.4 m apart, ``2 C_i`` = 84 m; robot 2 went round the long way,
375 m for a 241 m trip). Where the gap is at least ``2 gap_fraction C_i (1 + slack)`` wide,
a *gap node* at its middle joins the graph (when it keeps the gap clearance ``gap_fraction
C_i`` from every other parked robot and ``C_i`` from the map's obstacles); a segment with a
gap node at one end needs only the gap clearance from that gap's two robots (``C_i`` from
every other shape). Walls are never passed closer than ``C_i``. A robot whose straight path
crosses the line between the two robots of one of its gaps takes the plan at once (as for an
obstacle of the map), not only once stuck: left to the barriers it drifts to one side of the
gap, out of the line the gap node opens.

The distances between a segment and a shape are the exact point-segment distance for discs and,
for the other kinds, the support-function bound
``max_u (min(u . a, u . b) - h_k(u))`` over ``directions`` unit vectors (exact as their number
grows, never above the true distance, so a segment the bound passes is clear). The rule reads
sensed positions, goals, the known map, ``r_s`` and the radii; it never reads the wind. It has no
gradient (it sets the point the own value is read at, like the detour-speed rule) and is not part
of the learned value: the weights are the same functions of ``(e, g)`` with it and without.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from mtepp.geometry import Obstacle
from mtepp.irl.obstacle_term import _KIND_CODE, _support
from mtepp.irl.scaling import at_safety_distance, check_reference

__all__ = [
    "Bottleneck",
    "Bottlenecks",
    "PlanAround",
    "PlanAroundError",
    "Stretch",
    "narrow_stretch",
    "segment_clearance",
]

_CHUNK = 4096  # segments per block of the distance computation (bounds the memory)


class PlanAroundError(ValueError):
    """A setting of the plan around the map is out of range."""


def _shape_table(shapes: Sequence[Obstacle]) -> tuple[np.ndarray, ...]:
    centres = np.array([s.centre for s in shapes], dtype=float).reshape(-1, 2)
    angles = np.array([s.angle for s in shapes], dtype=float)
    first = np.array([s.sizes[0] for s in shapes], dtype=float)
    second = np.array([s.sizes[1] if len(s.sizes) > 1 else 0.0 for s in shapes], dtype=float)
    kinds = np.array([_KIND_CODE[s.kind] for s in shapes], dtype=int)
    return centres, angles, first, second, kinds


def segment_clearance(
    table: tuple[np.ndarray, ...],
    starts: np.ndarray,
    ends: np.ndarray,
    *,
    directions: int = 64,
    enough: float | None = None,
) -> np.ndarray:
    """Distance from each segment to each shape (negative inside), ``(n_segments, n_shapes)``.

    Discs (``kind`` code 0): exact. Other kinds: ``max_u (min(u . a, u . b) - h(u))`` over
    ``directions`` unit vectors, refined by golden section around the best, a lower bound of
    the distance (module docstring).

    Parameters
    ----------
    table : tuple of arrays
        The shapes as ``(centres (K, 2), angles, first sizes, second sizes, kind codes)``.
    starts, ends : (n_segments, 2) arrays
    directions : int
    enough : float or None
        Where the distance to the shape's bounding circle is already at least this, that lower
        bound is returned instead (callers that only compare with ``enough`` lose nothing).
    """
    centres, _, a, b, kinds = table
    starts = np.asarray(starts, dtype=float)
    ends = np.asarray(ends, dtype=float)
    n, k = len(starts), len(centres)
    if k == 0 or n == 0:
        return np.empty((n, k))
    bound = np.where(
        kinds == 0,
        a,
        np.where(kinds == 1, np.hypot(a, b), np.where(kinds == 2, a + b, np.maximum(a, b))),
    )
    out = np.empty((n, k))
    for lo in range(0, n, _CHUNK):
        s, e = starts[lo : lo + _CHUNK], ends[lo : lo + _CHUNK]
        d = e - s
        length2 = np.maximum(np.sum(d * d, axis=1), 1e-18)
        t = np.clip(np.einsum("skd,sd->sk", centres[None] - s[:, None], d) / length2[:, None], 0, 1)
        near = s[:, None] + t[..., None] * d[:, None]
        out[lo : lo + _CHUNK] = np.linalg.norm(near - centres[None], axis=2) - bound[None]
    exact = np.broadcast_to(kinds == 0, (n, k))
    todo = ~exact if enough is None else ~exact & (out < enough)
    rows, cols = np.nonzero(todo)
    if len(rows) == 0:
        return out
    theta = 2 * np.pi * np.arange(directions) / directions
    u = np.stack([np.cos(theta), np.sin(theta)], axis=1)  # (m, 2)
    h_all = _support(*table, np.broadcast_to(u[:, None, :], (directions, k, 2)))  # (m, K)
    for lo in range(0, len(rows), _CHUNK):
        r, c = rows[lo : lo + _CHUNK], cols[lo : lo + _CHUNK]
        s, e = starts[r], ends[r]
        f = np.minimum(s @ u.T, e @ u.T) - h_all[:, c].T  # (p, m)
        best = theta[np.argmax(f, axis=1)]
        step = 2 * np.pi / directions
        out[r, c] = _refine(
            tuple(x[c] for x in table), s, e, best - step, best + step, start=np.max(f, axis=1)
        )
    return out


def _refine(
    shapes: tuple[np.ndarray, ...],
    starts: np.ndarray,
    ends: np.ndarray,
    left: np.ndarray,
    right: np.ndarray,
    *,
    start: np.ndarray,
    iterations: int = 20,
) -> np.ndarray:
    """``max f(theta)`` on ``[left, right]`` (per pair, ``(p,)``) by golden section, with
    ``f(theta) = min(u . a, u . b) - h(u)`` for pair ``p``'s segment ``a b`` and shape (one row
    of ``shapes`` each): the neighbourhood of the sampled maximum ``start``. Every value of
    ``f`` is a lower bound of the distance, so the result is one too.
    """
    centres, angles, a, b, kinds = shapes

    def f(theta: np.ndarray) -> np.ndarray:
        u = np.stack([np.cos(theta), np.sin(theta)], axis=-1)  # (p, 2)
        low = np.minimum(np.sum(starts * u, axis=1), np.sum(ends * u, axis=1))
        return low - _support(centres, angles, a, b, kinds, u)

    ratio = (np.sqrt(5) - 1) / 2
    x1 = right - ratio * (right - left)
    x2 = left + ratio * (right - left)
    f1, f2 = f(x1), f(x2)
    best = np.maximum(start, np.maximum(f1, f2))
    for _ in range(iterations):
        up = f1 < f2  # the maximum lies in [x1, right]
        left = np.where(up, x1, left)
        right = np.where(up, right, x2)
        x1, x2 = (
            np.where(up, x2, right - ratio * (right - left)),
            np.where(up, left + ratio * (right - left), x1),
        )
        fn = f(np.where(up, x2, x1))
        f1, f2 = np.where(up, f2, fn), np.where(up, fn, f1)
        best = np.maximum(best, fn)
    return best


class PlanAround:
    """The plan around the static shapes of one team (module docstring).

    Parameters
    ----------
    obstacles : sequence of Obstacle
        The known map.
    goals : (n_robots, 2) array
    robot_radius : (n_robots,) array
    clearance : (n_robots,) array
        ``C_i = r_s + margin + radius_i``, metres: how far robot ``i``'s centre keeps from a
        shape's surface in the plan.
    sides : int
        Sides of the polygon that replaces each inflated shape.
    directions : int
        Unit vectors of the support-function distance (non-disc shapes).
    slack : float
        Relative: the polygons' support lines are at ``C_i (1 + slack)``.
    max_parked : int
        A robot's map holds at most this many parked robots, the nearest to it when the map is
        built (the graph grows with the square of its corners; every obstacle is kept).
    gap_fraction : float or None
        The *gap clearance* ``gap_fraction C_i``, kept from two parked robots when passing
        between them (module docstring, "Gaps"): a gap at least ``2 gap_fraction C_i (1 +
        slack)`` wide between two parked discs, closed at ``C_i``, gets a gap node at its
        middle. At the defaults (``r_s`` 30 m, static margin 12 m, point robots: ``C_i`` =
        42 m) 0.94 is 39.5 m, ``r_s`` + 9.5 m: the gap of ``generated_n3_s101`` (goals 83.4 m
        apart) is open, the narrower one of ``generated_n5_s110`` (78.5 m, where a robot sent
        through it stops between the two barriers) closed; the value is set between those two
        layouts. A fraction of ``C_i``, so it scales with ``r_s`` and the margin. ``None``: no
        gaps (a gap closed at ``C_i`` stays closed).
    """

    def __init__(
        self,
        obstacles: Sequence[Obstacle],
        goals: np.ndarray,
        robot_radius: np.ndarray,
        clearance: np.ndarray,
        *,
        sides: int = 24,
        directions: int = 64,
        slack: float = 0.02,
        max_parked: int = 12,
        gap_fraction: float | None = 0.94,
    ) -> None:
        self.obstacles = tuple(obstacles)
        self.goals = np.asarray(goals, dtype=float)
        self.robot_radius = np.asarray(robot_radius, dtype=float)
        self.clearance = np.asarray(clearance, dtype=float)
        self.sides = int(sides)
        self.directions = int(directions)
        self.slack = float(slack)
        self.max_parked = int(max_parked)
        if gap_fraction is not None and not (np.isfinite(gap_fraction) and 0 < gap_fraction <= 1):
            raise PlanAroundError(
                f"PlanAround gap_fraction must be in (0, 1] or None; got {gap_fraction}"
            )
        self.gap_fraction = None if gap_fraction is None else float(gap_fraction)
        self._maps: dict[tuple[int, tuple[int, ...]], tuple] = {}
        self._gap_lines: dict[tuple[int, tuple[int, ...]], list] = {}
        self._gap_pairs: np.ndarray | None = None
        self.by_map = np.zeros(len(self.goals), dtype=bool)

    # -- the map of one robot ----------------------------------------------------------
    def _shapes(self, parked: tuple[int, ...]) -> list[Obstacle]:
        discs = [  # a point robot is a disc of 1 nm (exact distances either way)
            Obstacle(
                f"parked_{j}", "disc", tuple(self.goals[j]), 0.0, (max(self.robot_radius[j], 1e-9),)
            )
            for j in parked
        ]
        return list(self.obstacles) + discs

    def _map(
        self,
        i: int,
        parked: tuple[int, ...],
        here: np.ndarray | None = None,
        plug: Obstacle | None = None,
    ) -> tuple:
        """``(table, vertices (V, 2), distance to goal (V,), which shapes are the map's (K,))``
        of robot ``i`` (with its bottleneck ``plug``, if any), cached.
        """
        key = (i, parked, plug)
        if key in self._maps:
            return self._maps[key]
        if len(self._maps) > 256:
            self._maps.clear()
        c = self.clearance[i]
        goal = self.goals[i]
        others = [j for j in parked if j != i]
        if len(others) > self.max_parked and here is not None:  # the nearest ones (large teams)
            near = np.argsort(np.linalg.norm(self.goals[others] - here, axis=1), kind="stable")
            others = sorted(others[k] for k in near[: self.max_parked])
        shapes = self._shapes(tuple(others)) + ([] if plug is None else [plug])
        shapes = [s for s in shapes if s.signed_distance(goal[None])[0] >= c]
        table = _shape_table(shapes)
        if not shapes:
            self._maps[key] = (
                table,
                np.zeros((0, 2)),
                np.zeros(0),
                np.zeros(0, dtype=bool),
                np.zeros((0, 0)),
            )
            return self._maps[key]
        of_map = np.array([not s.name.startswith("parked_") for s in shapes])
        m = self.sides
        theta = 2 * np.pi * (np.arange(m) + 0.5) / m
        u = np.stack([np.cos(theta), np.sin(theta)], axis=1)  # (m, 2)
        h = _support(*table, np.broadcast_to(u[:, None, :], (m, len(shapes), 2)))  # (m, K)
        level = h + c * (1 + self.slack)
        nxt = np.roll(np.arange(m), -1)
        # the vertex between support lines m and m+1: [u_m; u_m+1] x = [H_m; H_m+1]
        det = u[:, 0] * u[nxt, 1] - u[:, 1] * u[nxt, 0]  # sin(2 pi / m), the same for all
        vx = (level * u[nxt, 1][:, None] - level[nxt] * u[:, 1][:, None]) / det[:, None]
        vy = (u[:, 0][:, None] * level[nxt] - u[nxt, 0][:, None] * level) / det[:, None]
        vertices = np.stack([vx.T.ravel(), vy.T.ravel()], axis=1)  # (K * m, 2), shape-major
        inside = np.zeros(len(vertices), dtype=bool)
        for s in shapes:
            inside |= s.signed_distance(vertices) < c
        vertices = vertices[~inside]
        # gap nodes: the middle of the gap between two parked discs too close for C_i but not
        # for the gap clearance; segments from a gap node keep only the gap clearance from its
        # two discs (and C_i from everything else)
        gaps, gap_discs = self._gaps(i, shapes, of_map)
        k_shapes = len(shapes)
        nv = len(vertices) + len(gaps)
        need = np.full((nv, k_shapes), c)
        for g, (j, k) in enumerate(gap_discs):
            need[len(vertices) + g, [j, k]] = self._gap_clearance(i)
        vertices = np.concatenate([vertices, gaps.reshape(-1, 2)])
        pts = np.concatenate([vertices, goal[None]])
        need_pts = np.concatenate([need, np.full((1, k_shapes), c)])
        a_idx, b_idx = np.triu_indices(nv + 1, k=1)
        clear = segment_clearance(
            table, pts[a_idx], pts[b_idx], directions=self.directions, enough=c
        )
        free = np.all(clear >= np.minimum(need_pts[a_idx], need_pts[b_idx]) * (1 - 1e-6), axis=1)
        weights = np.zeros((nv + 1, nv + 1))
        length = np.linalg.norm(pts[a_idx] - pts[b_idx], axis=1)
        weights[a_idx[free], b_idx[free]] = np.maximum(length[free], 1e-9)
        from scipy.sparse.csgraph import dijkstra  # only when a map is built (start-up)

        to_goal = dijkstra(weights, directed=False, indices=nv)[:nv]
        self._maps[key] = (table, vertices, to_goal, of_map, need)
        return self._maps[key]

    def _gap_clearance(self, i: int) -> float:
        return float(self.clearance[i] * (self.gap_fraction or 1.0))

    def gap_pairs(self) -> np.ndarray:
        """``(n_robots, n_robots)`` bool: the pairs of robots that, both parked, may form a gap
        for some third robot (:meth:`_gaps`: their discs at their goals are at least
        ``2 gap_fraction C_i (1 + slack)`` and less than ``2 C_i (1 + slack)`` apart for some
        ``i``), with a margin of a millionth; no pair when gaps are off. A test of possibility
        only (the gap node also needs the gap clearance from the other parked robots): the
        batch law skips a run's plan where no such pair is parked.
        """
        if self._gap_pairs is not None:
            return self._gap_pairs
        n = len(self.goals)
        out = np.zeros((n, n), dtype=bool)
        if self.gap_fraction is not None and self.gap_fraction < 1 and n >= 3:
            radii = np.maximum(self.robot_radius, 1e-9)
            width = (
                np.linalg.norm(self.goals[:, None] - self.goals[None], axis=2)
                - radii[:, None]
                - radii[None]
            )
            low = 2 * self.clearance * self.gap_fraction * (1 + self.slack)
            high = 2 * self.clearance * (1 + self.slack)
            for i in range(n):
                may = (low[i] * (1 - 1e-6) <= width) & (width < high[i] * (1 + 1e-6))
                may[i, :] = may[:, i] = False
                out |= may
            np.fill_diagonal(out, False)
        self._gap_pairs = out
        return out

    def _crosses_gap(self, i: int, parked: tuple[int, ...], here: np.ndarray) -> bool:
        """Whether the segment from ``here`` to robot ``i``'s goal crosses the line between the
        centres of two parked robots that form a gap of robot ``i`` (:meth:`_gaps`).
        """
        key = (i, parked)
        if key not in self._gap_lines:
            if len(self._gap_lines) > 256:
                self._gap_lines.clear()
            goal = self.goals[i]
            c = self.clearance[i]
            others = tuple(j for j in parked if j != i)
            shapes = [s for s in self._shapes(others) if s.signed_distance(goal[None])[0] >= c]
            of_map = np.array([not s.name.startswith("parked_") for s in shapes], dtype=bool)
            _, pairs = self._gaps(i, shapes, of_map)
            self._gap_lines[key] = [
                (np.asarray(shapes[j].centre), np.asarray(shapes[k].centre)) for j, k in pairs
            ]
        goal = self.goals[i]

        def side(a: np.ndarray, b: np.ndarray, p: np.ndarray) -> float:
            return float((b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]))

        for p, q in self._gap_lines[key]:
            if (
                side(p, q, here) * side(p, q, goal) < 0
                and side(here, goal, p) * side(here, goal, q) < 0
            ):
                return True
        return False

    def _gaps(
        self, i: int, shapes: Sequence[Obstacle], of_map: np.ndarray
    ) -> tuple[np.ndarray, list[tuple[int, int]]]:
        """Robot ``i``'s gap nodes ``(G, 2)`` and the two parked discs of each (indices into
        ``shapes``): the middle of the free stretch between two parked discs whose inflated
        sets overlap at ``C_i`` but not at the gap clearance, where the gap clearance is kept
        from every other shape too (``C_i`` from the map's obstacles).
        """
        none = (np.zeros((0, 2)), [])
        if self.gap_fraction is None or self.gap_fraction >= 1:
            return none
        discs = [k for k, s in enumerate(shapes) if not of_map[k]]
        if len(discs) < 2:
            return none
        c, c_gap = self.clearance[i], self._gap_clearance(i)
        centres = np.array([shapes[k].centre for k in discs], dtype=float)
        radii = np.array([shapes[k].sizes[0] for k in discs], dtype=float)
        first, second = np.triu_indices(len(discs), k=1)
        width = (
            np.linalg.norm(centres[second] - centres[first], axis=1) - radii[first] - radii[second]
        )
        wide = (2 * c_gap * (1 + self.slack) <= width) & (width < 2 * c * (1 + self.slack))
        points, pairs = [], []
        for n, m in zip(first[wide], second[wide], strict=True):
            j, k = discs[n], discs[m]
            span = centres[m] - centres[n]
            length = float(np.linalg.norm(span))
            along = (radii[n] + 0.5 * (length - radii[n] - radii[m])) / length
            point = centres[n] + along * span
            # the gap clearance from every other parked robot, C_i from the map's obstacles
            if all(
                shapes[o].signed_distance(point[None])[0] >= (c if of_map[o] else c_gap)
                for o in range(len(shapes))
                if o not in (j, k)
            ):
                points.append(point)
                pairs.append((j, k))
        if not points:
            return none
        return np.array(points), pairs

    # -- the headings ------------------------------------------------------------------
    def headings(
        self,
        positions: np.ndarray,
        parked: np.ndarray,
        allowed: np.ndarray | None = None,
        plugs: Sequence[Obstacle | None] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The heading of every robot (module docstring).

        Parameters
        ----------
        positions : (n_robots, 2) array
            Sensed positions.
        parked : (n_robots,) bool array
        allowed : (n_robots,) bool array or None
            The robots that may be given a plan round parked robots (``None``: all); a robot
            whose straight path an obstacle of the map blocks is planned for either way. The
            others are only tested (their maps, the costly part, are not built).
        plugs : sequence of (Obstacle or None) or None
            Each robot's bottleneck plug (:class:`Bottlenecks`), one more shape of its map
            only, counted as the map's (the robot is planned for at once).

        Returns
        -------
        directions : (n_robots, 2) array
            Unit headings: the goal direction where the straight path is clear (and for parked
            robots, robots at their goal and robots with no path around), else towards the best
            visible vertex.
        blocked : (n_robots,) bool array
            The robots given a heading other than the goal direction; :attr:`by_map` says which
            of them have an obstacle of the map (not only parked robots) on their straight path,
            or a gap between two parked robots (module docstring, "Gaps"): those take the plan
            at once.
        """
        positions = np.asarray(positions, dtype=float)
        to_goal = self.goals - positions
        ell = np.linalg.norm(to_goal, axis=1)
        directions = to_goal / np.where(ell > 1e-9, ell, 1.0)[:, None]
        blocked = np.zeros(len(positions), dtype=bool)
        self.by_map = np.zeros(len(positions), dtype=bool)
        parked = np.asarray(parked, dtype=bool)
        if not (self.obstacles or np.any(parked)):
            return directions, blocked
        key = tuple(int(j) for j in np.flatnonzero(parked))
        rows = np.flatnonzero(~parked & (ell > 1e-6))
        # one pass over every robot and shape first: a robot whose straight path clears every
        # shape (before the goal's exclusions, which only remove shapes) keeps its goal direction
        table = _shape_table(self._shapes(key))
        if len(rows) == 0 or len(table[0]) == 0:
            return directions, blocked
        c_rows = self.clearance[rows]
        now = segment_clearance(
            table, positions[rows], positions[rows], directions=self.directions, enough=c_rows.max()
        )
        straight = segment_clearance(
            table,
            positions[rows],
            self.goals[rows],
            directions=self.directions,
            enough=c_rows.max(),
        )
        keep = np.minimum(c_rows[:, None], now) * (1 - 1e-6)
        hit = straight < keep
        by_map = np.any(hit[:, : len(self.obstacles)], axis=1)
        plugs = [None] * len(positions) if plugs is None else list(plugs)
        for k, i in enumerate(rows):
            plug = plugs[i]
            if plug is None or plug.signed_distance(self.goals[i][None])[0] < c_rows[k]:
                continue
            plug_table = _shape_table([plug])
            ends = (positions[i][None], self.goals[i][None])
            plug_now = segment_clearance(plug_table, ends[0], ends[0], enough=c_rows[k])[0, 0]
            plug_straight = segment_clearance(plug_table, *ends, enough=c_rows[k])[0, 0]
            if plug_straight < min(c_rows[k], plug_now) * (1 - 1e-6):
                by_map[k] = True
                hit[k, 0] = True
        # a straight path through a gap between two parked robots (PlanAround._gaps) is planned
        # for at once: waiting until the robot is stuck lets the barriers push it out of the gap
        gap = np.zeros(len(positions), dtype=bool)
        if self.gap_fraction is not None and len(key) >= 2:
            for k, i in enumerate(rows):
                if np.any(hit[k]) and not by_map[k]:
                    gap[i] = self._crosses_gap(int(i), key, positions[i])
        by_map = by_map | gap[rows]
        may = np.ones(len(rows), dtype=bool) if allowed is None else np.asarray(allowed)[rows]
        rows = rows[np.any(hit, axis=1) & (may | by_map)]
        for i in rows:
            table, vertices, dist, of_map, need = self._map(int(i), key, positions[i], plugs[i])
            if len(table[0]) == 0:
                continue
            c = self.clearance[i]
            here = positions[i]
            # a robot inside a shape's inflated set may leave along what does not get closer
            now = segment_clearance(
                table, here[None], here[None], directions=self.directions, enough=c
            )[0]
            keep = np.minimum(c, now) * (1 - 1e-6)
            straight = segment_clearance(
                table, here[None], self.goals[i][None], directions=self.directions, enough=c
            )[0]
            if np.all(straight >= keep) or len(vertices) == 0:
                continue
            reach = segment_clearance(
                table,
                np.broadcast_to(here, vertices.shape),
                vertices,
                directions=self.directions,
                enough=c,
            )
            # a gap node (PlanAround._gaps) only needs the gap clearance from its two discs
            reach_keep = np.minimum(need, now[None]) * (1 - 1e-6)
            visible = np.all(reach >= reach_keep, axis=1) & np.isfinite(dist)
            if not np.any(visible):
                continue
            cost = np.where(visible, np.linalg.norm(vertices - here, axis=1) + dist, np.inf)
            best = int(np.argmin(cost))
            step = vertices[best] - here
            norm = np.linalg.norm(step)
            if norm < 1e-9:
                continue
            directions[i] = step / norm
            blocked[i] = True
            self.by_map[i] = bool(np.any((straight < keep) & of_map)) or bool(gap[i])
        return directions, blocked


# ------------------------------------------------------------------------------ bottlenecks
@dataclass(frozen=True)
class Bottleneck:
    """Settings of the bottleneck rule (:class:`Bottlenecks`): who goes first through a passage
    too narrow for two robots to pass in, and how the other keeps out of it.

    Parameters
    ----------
    length : float
        Metres: a stretch of the line between two oncoming robots along which they cannot pass
        side by side (:func:`narrow_stretch`) is a bottleneck when it is at least this long
        (6 ``r_s``). A doorway in a thin wall is shorter (``models/doorway_swap.xml``: at most
        75 m; the robots pass either side of it), and so are the gaps between scattered
        obstacles (``models/cluttered_field.xml``: at most 42 m, 4.2 ``r_s``); the corridor of
        ``models/corridor_head_on.xml`` is 355 m. Scaled with ``r_s``.
    margin : float
        Metres added to the clearances of the passing test: each robot ``r_s + radius +
        margin`` from the walls, the two ``r_s + radius_i + radius_j + margin`` apart. Scaled.
    step : float
        Metres between the points of the passing test along the line and across it. Scaled.
    check_every : int
        Control periods between two searches for new bottlenecks (a rule in force is checked
        every period).
    reference_safety_distance : float or None
        The ``r_s`` at which the lengths are given (each is used times ``r_s /
        reference_safety_distance``); ``None``: as written.
    """

    length: float = 180.0
    margin: float = 3.0
    step: float = 5.0
    check_every: int = 10
    reference_safety_distance: float | None = 30.0

    def __post_init__(self) -> None:
        for name in ("length", "step"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise PlanAroundError(f"Bottleneck.{name} must be a positive number; got {value}")
        if not (np.isfinite(self.margin) and self.margin >= 0):
            raise PlanAroundError(f"Bottleneck.margin must be a number >= 0; got {self.margin}")
        if int(self.check_every) != self.check_every or self.check_every < 1:
            raise PlanAroundError(
                f"Bottleneck.check_every must be a positive integer; got {self.check_every}"
            )
        check_reference("Bottleneck", self.reference_safety_distance, PlanAroundError)

    def at_safety_distance(self, safety_distance: float) -> Bottleneck:
        """The settings with their lengths in metres for safety distance ``r_s``."""
        names = ("length", "margin", "step")
        return at_safety_distance(self, safety_distance, names, PlanAroundError)


class Stretch(NamedTuple):
    """A narrow stretch of a segment (:func:`narrow_stretch`)."""

    length: float
    """Metres along the segment (0: none)."""
    start: np.ndarray | None
    """(2,) array: its first point from the segment's start (``None``: none)."""
    end: np.ndarray | None
    """(2,) array: its last point."""
    middle: np.ndarray | None
    """(2,) array: its middle point."""
    half_width: float
    """The largest ``|o|`` free at the middle point, m."""


def narrow_stretch(
    obstacles: Sequence[Obstacle],
    start: np.ndarray,
    end: np.ndarray,
    *,
    wall_clearance: float,
    passing: float,
    step: float,
) -> Stretch:
    """The longest stretch of the segment ``start end`` along which two robots cannot pass.

    At points ``p`` of the segment, ``step`` apart, the offsets ``o`` across it (``|o| <=
    passing``, ``step`` apart) at which a robot keeps ``wall_clearance`` from every obstacle are
    the free ones; two robots can pass at ``p`` when two free offsets lie at least ``passing``
    apart. A point with some free offset but no such pair is *narrow*; a point without any
    (the segment crosses a wall) ends a stretch, since nobody passes there.

    Parameters
    ----------
    obstacles : sequence of Obstacle
    start, end : (2,) arrays
    wall_clearance : float
        Metres, centre to surface.
    passing : float
        Metres, centre to centre.
    step : float
        Metres.

    Returns
    -------
    Stretch
        Its length, first, last and middle points and half width.
    """
    start = np.asarray(start, dtype=float)
    end = np.asarray(end, dtype=float)
    span = end - start
    total = float(np.linalg.norm(span))
    if total < step or not obstacles:
        return Stretch(0.0, None, None, None, 0.0)
    along = span / total
    across = np.array([-along[1], along[0]])
    t = np.linspace(0.0, total, int(np.ceil(total / step)) + 1)
    o = np.linspace(-passing, passing, 2 * int(np.ceil(passing / step)) + 1)
    points = start + t[:, None, None] * along + o[None, :, None] * across  # (m, l, 2)
    flat = points.reshape(-1, 2)
    clear = np.min(np.stack([ob.signed_distance(flat) for ob in obstacles]), axis=0)
    free = (clear >= wall_clearance).reshape(len(t), len(o))
    high = np.where(free, o[None, :], -np.inf).max(axis=1)
    low = np.where(free, o[None, :], np.inf).min(axis=1)
    narrow = np.any(free, axis=1) & (high - low < passing)
    best, best_at, run = 0, -1, 0
    for m, flag in enumerate(narrow):
        run = run + 1 if flag else 0
        if run > best:
            best, best_at = run, m
    if best == 0:
        return Stretch(0.0, None, None, None, 0.0)
    first = best_at - best + 1
    length = float(t[best_at] - t[first]) + (t[1] - t[0])
    mid = (first + best_at) // 2
    middle = start + 0.5 * (t[first] + t[best_at]) * along
    half = float(max(abs(high[mid]), abs(low[mid])))
    return Stretch(length, start + t[first] * along, start + t[best_at] * along, middle, half)


class Bottlenecks:
    """The bottleneck rule: one robot goes first, the other plans around a plug (module
    docstring, "Bottlenecks").

    Every ``check_every`` periods each pair of moving robots ``i, j`` that head for each other
    (each one's goal direction has a positive component towards the other) is tested: when
    the line between them runs through a stretch of at least ``length`` where they cannot pass
    side by side (:func:`narrow_stretch`), the robot already in the passage goes first (the
    lower index when both or neither are) and the other is given a *plug*, a thin
    box across the stretch's middle as wide as its free band, as one more shape of its map
    (:meth:`PlanAround.headings`): its plan then takes it round the passage (where there is
    no way round, the plan finds no path and gives up: the rule then changes nothing). The
    plug stays until the robot that goes first is parked (its disc then takes the plug's place
    in the map) or the yielding robot is.

    Parameters
    ----------
    obstacles : sequence of Obstacle
    goals : (n_robots, 2) array
    robot_radius : (n_robots,) array
    safety_distance : float
        ``r_s``, m.
    settings : Bottleneck
    """

    def __init__(
        self,
        obstacles: Sequence[Obstacle],
        goals: np.ndarray,
        robot_radius: np.ndarray,
        safety_distance: float,
        settings: Bottleneck,
    ) -> None:
        self.obstacles = tuple(obstacles)
        self.goals = np.asarray(goals, dtype=float)
        self.robot_radius = np.asarray(robot_radius, dtype=float)
        self.safety_distance = float(safety_distance)
        self.settings = settings.at_safety_distance(safety_distance)
        n = len(self.goals)
        self.plugs: list[Obstacle | None] = [None] * n
        self.first: list[int | None] = [None] * n  # the robot each yielding robot waits for
        self.events = 0  # how many times a robot was given a plug
        self._periods = 0

    def reset(self) -> None:
        """Forget every rule in force (a new run)."""
        n = len(self.goals)
        self.plugs = [None] * n
        self.first = [None] * n
        self.events = 0
        self._periods = 0

    def update(self, positions: np.ndarray, parked: np.ndarray) -> list[Obstacle | None]:
        """The plug of each robot (``None``: none) after this period's checks.

        Parameters
        ----------
        positions : (n_robots, 2) array
        parked : (n_robots,) bool array
        """
        positions = np.asarray(positions, dtype=float)
        parked = np.asarray(parked, dtype=bool)
        for i, j in enumerate(self.first):
            if j is not None and (parked[j] or parked[i]):
                self.plugs[i], self.first[i] = None, None
        self._periods += 1
        if self.obstacles and (self._periods - 1) % self.settings.check_every == 0:
            self._search(positions, parked)
        return self.plugs

    def _search(self, positions: np.ndarray, parked: np.ndarray) -> None:
        s = self.settings
        to_goal = self.goals - positions
        n = len(positions)
        for i in range(n):
            for j in range(i + 1, n):
                if parked[i] or parked[j] or self.first[i] is not None:
                    continue
                if self.first[j] is not None:
                    continue
                between = positions[j] - positions[i]
                if not (to_goal[i] @ between > 0 and to_goal[j] @ between < 0):
                    continue
                wide = max(self.robot_radius[i], self.robot_radius[j])
                stretch = narrow_stretch(
                    self.obstacles,
                    positions[i],
                    positions[j],
                    wall_clearance=self.safety_distance + wide + s.margin,
                    passing=self.safety_distance
                    + self.robot_radius[i]
                    + self.robot_radius[j]
                    + s.margin,
                    step=s.step,
                )
                if stretch.length < s.length or stretch.middle is None:
                    continue
                # a robot already in the passage (the stretch reaches it) goes first
                in_i = np.linalg.norm(positions[i] - stretch.start) < 0.5 * s.step
                in_j = np.linalg.norm(positions[j] - stretch.end) < 0.5 * s.step
                first, waits = (j, i) if in_j and not in_i else (i, j)
                angle = float(np.arctan2(between[1], between[0]))
                sizes = (s.step, stretch.half_width + s.step)
                self.plugs[waits] = Obstacle(
                    f"bottleneck_{first}", "box", tuple(stretch.middle), angle, sizes
                )
                self.first[waits] = first
                self.events += 1

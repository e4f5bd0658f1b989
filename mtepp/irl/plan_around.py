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

import numpy as np

from mtepp.geometry import Obstacle
from mtepp.irl.obstacle_term import _KIND_CODE, _support

__all__ = ["PlanAround", "segment_clearance"]

_CHUNK = 4096  # segments per block of the distance computation (bounds the memory)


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
    ) -> None:
        self.obstacles = tuple(obstacles)
        self.goals = np.asarray(goals, dtype=float)
        self.robot_radius = np.asarray(robot_radius, dtype=float)
        self.clearance = np.asarray(clearance, dtype=float)
        self.sides = int(sides)
        self.directions = int(directions)
        self.slack = float(slack)
        self.max_parked = int(max_parked)
        self._maps: dict[tuple[int, tuple[int, ...]], tuple] = {}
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

    def _map(self, i: int, parked: tuple[int, ...], here: np.ndarray | None = None) -> tuple:
        """``(table, vertices (V, 2), distance to goal (V,), which shapes are the map's (K,))``
        of robot ``i``, cached.
        """
        key = (i, parked)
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
        shapes = [s for s in self._shapes(tuple(others)) if s.signed_distance(goal[None])[0] >= c]
        table = _shape_table(shapes)
        if not shapes:
            self._maps[key] = (table, np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=bool))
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
        nv = len(vertices)
        pts = np.concatenate([vertices, goal[None]])
        a_idx, b_idx = np.triu_indices(nv + 1, k=1)
        free = np.min(
            segment_clearance(table, pts[a_idx], pts[b_idx], directions=self.directions, enough=c),
            axis=1,
        ) >= c * (1 - 1e-6)
        weights = np.zeros((nv + 1, nv + 1))
        length = np.linalg.norm(pts[a_idx] - pts[b_idx], axis=1)
        weights[a_idx[free], b_idx[free]] = np.maximum(length[free], 1e-9)
        from scipy.sparse.csgraph import dijkstra  # only when a map is built (start-up)

        to_goal = dijkstra(weights, directed=False, indices=nv)[:nv]
        self._maps[key] = (table, vertices, to_goal, of_map)
        return self._maps[key]

    # -- the headings ------------------------------------------------------------------
    def headings(
        self, positions: np.ndarray, parked: np.ndarray, allowed: np.ndarray | None = None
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

        Returns
        -------
        directions : (n_robots, 2) array
            Unit headings: the goal direction where the straight path is clear (and for parked
            robots, robots at their goal and robots with no path around), else towards the best
            visible vertex.
        blocked : (n_robots,) bool array
            The robots given a heading other than the goal direction; :attr:`by_map` says which
            of them have an obstacle of the map (not only parked robots) on their straight path.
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
        may = np.ones(len(rows), dtype=bool) if allowed is None else np.asarray(allowed)[rows]
        rows = rows[np.any(hit, axis=1) & (may | by_map)]
        for i in rows:
            table, vertices, dist, of_map = self._map(int(i), key, positions[i])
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
            visible = np.all(reach >= keep[None], axis=1) & np.isfinite(dist)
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
            self.by_map[i] = bool(np.any((straight < keep) & of_map))
        return directions, blocked

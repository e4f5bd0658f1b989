"""The map side of the ORCA peer (:mod:`harness.controllers.orca`): each obstacle as an RVO2
polygon (:func:`obstacle_polygon`) and the roadmap of shortest paths around the inflated
obstacles to each robot's goal (:class:`Roadmap`), as in RVO2's own roadmap example.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from mtepp.geometry import Obstacle
from mtepp.irl.obstacle_term import support
from mtepp.problem import ProblemError, TeamProblem

if TYPE_CHECKING:
    from harness.controllers.orca import ORCAParameters

__all__ = ["Roadmap", "obstacle_polygon"]


def obstacle_polygon(obstacle: Obstacle, inflation: float, sides: int = 32) -> np.ndarray:
    """A convex polygon that holds ``obstacle`` grown by ``inflation`` metres, counter-clockwise.

    The polygon is the intersection of the half-planes ``d_k . x <= h(d_k) + inflation`` over
    ``sides`` directions ``d_k`` evenly spaced from the obstacle's own x axis (``h`` the
    support function of the shape), so its sides are tangent to the grown shape and a box keeps
    its faces; a grown disc of radius ``rho`` is overshot by at most ``rho (1/cos(pi/sides) -
    1)``.

    Parameters
    ----------
    obstacle : Obstacle
    inflation : float
        Metres, ``>= 0``.
    sides : int

    Returns
    -------
    (sides, 2) array
        Vertices in RVO2's order (counter-clockwise).
    """
    if not (math.isfinite(inflation) and inflation >= 0):
        raise ProblemError(f"obstacle_polygon: inflation must be >= 0 m; got {inflation}")
    if not (isinstance(sides, int) and sides >= 3):
        raise ProblemError(f"obstacle_polygon: sides must be an integer >= 3; got {sides}")
    theta = obstacle.angle + 2 * np.pi * np.arange(sides) / sides
    normals = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    offsets = support([obstacle], normals[:, None, :])[:, 0] + inflation
    # vertex k: where side k meets side k + 1 (a 2x2 solve per vertex)
    following = np.roll(normals, -1, axis=0)
    rhs = np.stack([offsets, np.roll(offsets, -1)], axis=1)
    det = normals[:, 0] * following[:, 1] - normals[:, 1] * following[:, 0]
    x = (rhs[:, 0] * following[:, 1] - rhs[:, 1] * normals[:, 1]) / det
    y = (normals[:, 0] * rhs[:, 1] - following[:, 0] * rhs[:, 0]) / det
    return np.stack([x, y], axis=1)


class Roadmap:
    """Shortest paths around the inflated obstacles to each robot's goal (module docstring)."""

    def __init__(self, orca: Any, problem: TeamProblem, parameters: ORCAParameters) -> None:
        from mtepp.geometry import clearance

        self._orca = orca
        p = parameters
        inflation = problem.safety_distance / 2 + p.obstacle_margin - p.radius_margin
        self.radius = (
            problem.safety_distance / 2 + float(problem.robot_radius.max()) + (p.radius_margin)
        )
        out = inflation + self.radius + p.roadmap_clearance
        candidates = np.concatenate(
            [obstacle_polygon(o, out, 8) for o in problem.obstacles], axis=0
        )
        room, _ = clearance(problem.obstacles, candidates)
        self.nodes = candidates[room >= inflation + self.radius + 0.5 * p.roadmap_clearance]
        n = len(self.nodes)
        node_list = [tuple(v) for v in self.nodes.tolist()]
        visible = np.zeros((n, n), dtype=bool)
        for a in range(n):
            for b in range(a + 1, n):
                visible[a, b] = visible[b, a] = orca.query_visibility(
                    node_list[a], node_list[b], self.radius
                )
        length = np.linalg.norm(self.nodes[:, None] - self.nodes[None], axis=2)
        self.to_goal = np.full((problem.n_robots, n), np.inf)
        for i, goal in enumerate(problem.goals):
            seen = [orca.query_visibility(tuple(goal.tolist()), v, self.radius) for v in node_list]
            start = np.where(seen, np.linalg.norm(self.nodes - goal, axis=1), np.inf)
            self.to_goal[i] = _dijkstra(start, np.where(visible, length, np.inf))
        self._node_list = node_list

        self._blockers: dict[int, np.ndarray] = {}
        self._visible, self._length, self._goals = visible, length, problem.goals

    def avoid(self, index: int, blockers: np.ndarray, clearance: float) -> None:
        """Replan robot ``index``'s paths around ``blockers`` ``(m, 2)`` (robots parked at
        their goals), discs of radius ``clearance``: no leg may pass closer to one.
        """
        self._blockers[index] = (np.asarray(blockers, dtype=float), float(clearance))
        goal = self._goals[index]
        free = self._visible & ~_crossing(self.nodes, self.nodes, blockers, clearance)
        seen = (
            np.array(
                [
                    self._orca.query_visibility(tuple(goal.tolist()), v, self.radius)
                    for v in self._node_list
                ]
            )
            & ~_crossing(goal[None], self.nodes, blockers, clearance)[0]
        )
        start = np.where(seen, np.linalg.norm(self.nodes - goal, axis=1), np.inf)
        self.to_goal[index] = _dijkstra(start, np.where(free, self._length, np.inf))

    def waypoint(self, position: tuple[float, float], goal: tuple[float, float], index: int):
        """``None`` when the goal is in sight, else the next roadmap point and the path length."""
        blockers, clear = self._blockers.get(index, (np.zeros((0, 2)), 0.0))
        here = np.asarray(position)[None]
        if (
            self._orca.query_visibility(position, goal, self.radius)
            and not _crossing(here, np.asarray(goal)[None], blockers, clear)[0, 0]
        ):
            return None
        open_legs = ~_crossing(here, self.nodes, blockers, clear)[0]
        for radius in (self.radius, 0.0):
            best, best_length = None, math.inf
            for k, node in enumerate(self._node_list):
                rest = self.to_goal[index, k]
                if not math.isfinite(rest) or not open_legs[k]:
                    continue
                length = math.dist(position, node) + rest
                if length < best_length and self._orca.query_visibility(position, node, radius):
                    best, best_length = node, length
            if best is not None:
                return np.asarray(best), best_length
        return None


def _crossing(
    starts: np.ndarray, ends: np.ndarray, centres: np.ndarray, radius: float
) -> np.ndarray:
    """``(len(starts), len(ends))``: whether segment ``starts[a] -> ends[b]`` passes within
    ``radius`` of any of ``centres`` ``(m, 2)``.
    """
    out = np.zeros((len(starts), len(ends)), dtype=bool)
    for centre in centres:
        d = ends[None] - starts[:, None]  # (a, b, 2)
        w = centre - starts[:, None]
        t = np.clip(np.sum(w * d, axis=2) / np.maximum(np.sum(d * d, axis=2), 1e-12), 0, 1)
        gap = w - t[..., None] * d
        out |= np.hypot(gap[..., 0], gap[..., 1]) < radius
    return out


def _dijkstra(start: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Shortest distances given ``start`` distances ``(n,)`` and an edge-weight matrix
    ``(n, n)`` (``inf``: no edge), by :func:`scipy.sparse.csgraph.dijkstra` from a virtual
    source joined to each node by its start distance.
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    n = len(start)
    graph = np.full((n + 1, n + 1), np.inf)
    graph[:n, :n] = weights
    graph[n, :n] = start
    rows, cols = np.nonzero(np.isfinite(graph))
    edges = csr_matrix((graph[rows, cols], (rows, cols)), shape=(n + 1, n + 1))
    return dijkstra(edges, directed=True, indices=n)[:n]

"""Static obstacles of the plane: what a controller may know of the map, as data.

An :class:`Obstacle` is a convex planar shape with a name, a ``kind``, a ``centre``, a planar
rotation ``angle`` (of its local x axis from the world x axis, counter-clockwise) and its
``sizes``, all in metres:

=========== ========================= ==============================================
kind        sizes                     shape in local coordinates ``q``
=========== ========================= ==============================================
``disc``    ``(radius,)``             ``|q| <= radius``
``box``     ``(half_x, half_y)``      ``|q_x| <= half_x`` and ``|q_y| <= half_y``
``capsule`` ``(half_length, radius)`` points within ``radius`` of the segment from
                                      ``(-half_length, 0)`` to ``(half_length, 0)``
``ellipse`` ``(semi_x, semi_y)``      ``(q_x / semi_x)^2 + (q_y / semi_y)^2 <= 1``
=========== ========================= ==============================================

:meth:`Obstacle.signed_distance` is the exact signed distance from points to the shape's
boundary (negative inside) and :meth:`Obstacle.gradient` its gradient, a unit vector pointing
away from the shape (the outward normal of the nearest boundary point). :func:`clearance` is the
smallest signed distance to any of several obstacles. Pure numpy; the harness measures the same
quantity with FCL (:mod:`harness.world.safety`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from mtepp.errors import ProblemError

__all__ = ["KINDS", "Obstacle", "ObstacleError", "clearance", "row_norms"]

Kind = Literal["disc", "box", "capsule", "ellipse"]
KINDS: dict[str, tuple[str, ...]] = {
    "disc": ("radius",),
    "box": ("half_x", "half_y"),
    "capsule": ("half_length", "radius"),
    "ellipse": ("semi_x", "semi_y"),
}
"""The planar kinds and the names of their sizes, in order."""

_BISECTIONS = 80  # the ellipse's root bracket halves to machine precision well before this


class ObstacleError(ProblemError):
    """An obstacle's kind, centre, angle or sizes are not usable."""


@dataclass(frozen=True)
class Obstacle:
    """One static convex obstacle in the plane.

    Parameters
    ----------
    name : str
        Used in reports (the scenario's geom name).
    kind : {"disc", "box", "capsule", "ellipse"}
    centre : (float, float)
        Centre ``(x, y)``, m.
    angle : float
        Rotation of the local x axis from the world x axis, rad, counter-clockwise.
    sizes : tuple of float
        Positive, finite; see the table of :mod:`mtepp.geometry` (``capsule`` allows
        ``half_length = 0``, a disc).

    Examples
    --------
    >>> wall = Obstacle("wall", "box", (0.0, 0.0), 0.0, (1.0, 10.0))
    >>> wall.signed_distance(np.array([[4.0, 0.0], [0.5, 0.0]])).tolist()
    [3.0, -0.5]
    """

    name: str
    kind: Kind
    centre: tuple[float, float]
    angle: float = 0.0
    sizes: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ObstacleError(f"obstacle name must be a non-empty string; got {self.name!r}")
        if self.kind not in KINDS:
            raise ObstacleError(
                f"obstacle '{self.name}': kind must be one of {', '.join(KINDS)}; got {self.kind!r}"
            )
        centre = tuple(float(c) for c in np.ravel(self.centre))
        if len(centre) != 2 or not all(math.isfinite(c) for c in centre):
            raise ObstacleError(
                f"obstacle '{self.name}': centre must be two finite numbers (x, y); "
                f"got {self.centre!r}"
            )
        angle = float(self.angle)
        if not math.isfinite(angle):
            raise ObstacleError(f"obstacle '{self.name}': angle must be finite; got {angle}")
        names = KINDS[self.kind]
        sizes = tuple(float(s) for s in np.ravel(self.sizes))
        if len(sizes) != len(names):
            raise ObstacleError(
                f"obstacle '{self.name}': a {self.kind} has {len(names)} size(s) "
                f"({', '.join(names)}); got {len(sizes)}"
            )
        for k, value in enumerate(sizes):
            allowed_zero = self.kind == "capsule" and k == 0
            if not math.isfinite(value) or value < 0 or (value == 0 and not allowed_zero):
                raise ObstacleError(
                    f"obstacle '{self.name}': {names[k]} must be a positive finite number of "
                    f"metres; got {value}"
                )
        object.__setattr__(self, "centre", centre)
        object.__setattr__(self, "angle", angle)
        object.__setattr__(self, "sizes", sizes)

    # --- frames ------------------------------------------------------------------------
    def _rotation(self) -> np.ndarray:
        cosine, sine = math.cos(self.angle), math.sin(self.angle)
        return np.array([[cosine, -sine], [sine, cosine]])

    def to_local(self, points: np.ndarray) -> np.ndarray:
        """World points ``(n, 2)`` in the obstacle's frame (centre at 0, unrotated)."""
        return (np.asarray(points, dtype=float) - self.centre) @ self._rotation()

    @property
    def bounding_radius(self) -> float:
        """Radius of the smallest disc about ``centre`` that holds the shape, m."""
        if self.kind == "disc":
            return self.sizes[0]
        if self.kind == "box":
            return math.hypot(*self.sizes)
        if self.kind == "capsule":
            return self.sizes[0] + self.sizes[1]
        return max(self.sizes)

    # --- distance ----------------------------------------------------------------------
    def distance_and_gradient(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance from each point to the boundary and its gradient.

        Parameters
        ----------
        points : (n, 2) array
            World positions, m.

        Returns
        -------
        distance : (n,) array
            Negative inside the shape, 0 on its boundary, m.
        gradient : (n, 2) array
            ``d distance / d point``, a unit vector (away from the shape).
        """
        points = np.asarray(points, dtype=float)
        if points.ndim != 2 or points.shape[1] != 2:
            raise ObstacleError(f"points must have shape (n, 2); got {points.shape}")
        local = self.to_local(points)
        distance, gradient = _LOCAL[self.kind](local, self.sizes)
        return distance, gradient @ self._rotation().T

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance from each of ``points`` ``(n, 2)`` to the shape, ``(n,)``, m."""
        return self.distance_and_gradient(points)[0]

    def gradient(self, points: np.ndarray) -> np.ndarray:
        """Gradient of :meth:`signed_distance` at each of ``points``, ``(n, 2)``."""
        return self.distance_and_gradient(points)[1]

    def outline(self, n_points: int = 64) -> np.ndarray:
        """Points on the boundary, counter-clockwise, ``(n_points, 2)`` (for drawing)."""
        theta = np.linspace(0.0, 2 * np.pi, n_points, endpoint=False)
        circle = np.stack([np.cos(theta), np.sin(theta)], axis=1)
        if self.kind in ("disc", "ellipse"):
            local = circle * (self.sizes if self.kind == "ellipse" else self.sizes[0])
        elif self.kind == "box":
            # the square through the circle's directions, scaled to the box
            local = circle / np.max(np.abs(circle), axis=1, keepdims=True) * self.sizes
        else:  # a stadium: arc length runs over both half circles and both flat sides
            half, radius = self.sizes
            perimeter = 2 * np.pi * radius + 4 * half
            s = np.linspace(0.0, perimeter, n_points, endpoint=False)
            arc, side = np.pi * radius, 2 * half
            local = np.empty((n_points, 2))
            for k, length in enumerate(s):
                if length < arc:  # right half circle, from the bottom up
                    angle = -np.pi / 2 + length / radius
                    local[k] = (half + radius * np.cos(angle), radius * np.sin(angle))
                elif length < arc + side:  # top side, right to left
                    local[k] = (half - (length - arc), radius)
                elif length < 2 * arc + side:  # left half circle
                    angle = np.pi / 2 + (length - arc - side) / radius
                    local[k] = (-half + radius * np.cos(angle), radius * np.sin(angle))
                else:  # bottom side, left to right
                    local[k] = (-half + (length - 2 * arc - side), -radius)
        return local @ self._rotation().T + self.centre

    def to_dict(self) -> dict[str, object]:
        """JSON-ready plain data."""
        return {
            "name": self.name,
            "kind": self.kind,
            "centre": list(self.centre),
            "angle": self.angle,
            "sizes": list(self.sizes),
        }


def row_norms(vectors: np.ndarray) -> np.ndarray:
    """The Euclidean length of each row of ``vectors`` ``(n, d)`` (real): the same numbers as
    ``np.linalg.norm(vectors, axis=1)``, to the bit (its arithmetic for real arrays), without
    its argument handling, which costs more than the arithmetic for the few rows of a control
    period.
    """
    return np.sqrt(np.add.reduce(vectors * vectors, axis=1))


def _unit(vectors: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    norms = np.hypot(vectors[:, 0], vectors[:, 1])
    safe = norms > 0
    return np.where(safe[:, None], vectors / np.where(safe, norms, 1.0)[:, None], fallback)


def _disc(q: np.ndarray, sizes: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    norms = np.hypot(q[:, 0], q[:, 1])
    return norms - sizes[0], _unit(q, np.array([1.0, 0.0]))


def _box(q: np.ndarray, sizes: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    half = np.asarray(sizes)
    signs = np.where(q >= 0, 1.0, -1.0)
    excess = np.abs(q) - half
    outside = np.maximum(excess, 0.0)
    outer = np.hypot(outside[:, 0], outside[:, 1])
    inner = np.minimum(np.max(excess, axis=1), 0.0)
    axis = np.argmax(excess, axis=1)
    face = np.zeros_like(q)
    face[np.arange(len(q)), axis] = signs[np.arange(len(q)), axis]
    is_out = outer > 0
    gradient = np.where(
        is_out[:, None], signs * outside / np.where(is_out, outer, 1.0)[:, None], face
    )
    return outer + inner, gradient


def _capsule(q: np.ndarray, sizes: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    half, radius = sizes
    offset = q.copy()
    offset[:, 0] -= np.clip(q[:, 0], -half, half)
    norms = np.hypot(offset[:, 0], offset[:, 1])
    fallback = np.where(q[:, 1:] >= 0, [0.0, 1.0], [0.0, -1.0]) if half > 0 else [1.0, 0.0]
    return norms - radius, _unit(offset, fallback)


def _ellipse(q: np.ndarray, sizes: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Eberly's robust bisection for the nearest point of an ellipse (first quadrant)."""
    a, b = sizes
    swap = a < b
    if swap:  # the method wants the longer semi-axis first
        q, (a, b) = q[:, ::-1], (b, a)
    signs = np.where(q >= 0, 1.0, -1.0)
    y0, y1 = np.abs(q[:, 0]), np.abs(q[:, 1])
    x0, x1 = np.empty_like(y0), np.empty_like(y1)
    # y1 > 0 and y0 > 0: the root of F(s) = (r0 z0 / (s + r0))^2 + (z1 / (s + 1))^2 - 1
    general = (y1 > 0) & (y0 > 0)
    z0, z1 = y0[general] / a, y1[general] / b
    g = z0 * z0 + z1 * z1 - 1
    r0 = (a / b) ** 2
    n0 = r0 * z0
    low = z1 - 1
    high = np.where(g < 0, 0.0, np.hypot(n0, z1) - 1)
    for _ in range(_BISECTIONS):
        s = 0.5 * (low + high)
        value = (n0 / (s + r0)) ** 2 + (z1 / (s + 1)) ** 2 - 1
        low = np.where(value > 0, s, low)
        high = np.where(value < 0, s, high)
    s = np.where(g == 0, 0.0, 0.5 * (low + high))
    x0[general] = np.where(g == 0, y0[general], r0 * y0[general] / (s + r0))
    x1[general] = np.where(g == 0, y1[general], y1[general] / (s + 1))
    # on the minor axis (y0 = 0, y1 > 0): the nearest point is the co-vertex
    minor = (y1 > 0) & ~general
    x0[minor], x1[minor] = 0.0, b
    # on the major axis (y1 = 0)
    major = y1 <= 0
    numerator, denominator = a * y0[major], a * a - b * b
    inner = numerator < denominator
    ratio = np.where(inner, numerator / (denominator if denominator > 0 else 1.0), 1.0)
    x0[major] = np.where(inner, a * ratio, a)
    x1[major] = np.where(inner, b * np.sqrt(np.maximum(1 - ratio * ratio, 0.0)), 0.0)

    nearest = np.stack([x0, x1], axis=1)
    offset = np.stack([y0, y1], axis=1) - nearest
    distance = np.hypot(offset[:, 0], offset[:, 1])
    inside = (y0 / a) ** 2 + (y1 / b) ** 2 < 1
    signed = np.where(inside, -distance, distance)
    normal = _unit(nearest / np.array([a * a, b * b]), np.array([1.0, 0.0]))
    away = distance > 0
    gradient = np.where(away[:, None], offset / np.where(away, signed, 1.0)[:, None], normal)
    gradient = gradient * signs
    if swap:
        gradient = gradient[:, ::-1]
    return signed, gradient


_LOCAL = {"disc": _disc, "box": _box, "capsule": _capsule, "ellipse": _ellipse}


def clearance(obstacles: Sequence[Obstacle], points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Smallest signed distance from each point to any obstacle, and which obstacle.

    Parameters
    ----------
    obstacles : sequence of Obstacle
    points : (n, 2) array

    Returns
    -------
    distance : (n,) array
        ``min_k obstacles[k].signed_distance(points)``; ``inf`` without obstacles, m.
    index : (n,) int array
        The nearest obstacle's index (-1 without obstacles).
    """
    points = np.asarray(points, dtype=float)
    if not obstacles:
        return np.full(len(points), np.inf), np.full(len(points), -1)
    table = np.stack([obstacle.signed_distance(points) for obstacle in obstacles])
    index = np.argmin(table, axis=0)
    return table[index, np.arange(len(points))], index

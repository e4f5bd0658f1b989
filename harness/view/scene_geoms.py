"""Decorative geoms added to a MuJoCo scene after ``mjv_updateScene``: lines, arrows, discs and
the map's background slab (what :class:`harness.view.render.Frames` draws on top of the model).

Each function appends to ``scene.geoms`` and does nothing once the scene is full
(``scene.ngeom == scene.maxgeom``).
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

__all__ = ["add_arrow", "add_disc", "add_polyline", "add_slab", "rgba"]


def rgba(rgb: tuple[float, float, float], alpha: float = 1.0) -> np.ndarray:
    """A colour as MuJoCo's float32 ``(4,)`` RGBA."""
    return np.array([*rgb, alpha], dtype=np.float32)


def _new_geom(scene: mujoco.MjvScene) -> mujoco.MjvGeom | None:
    if scene.ngeom >= scene.maxgeom:
        return None
    geom = scene.geoms[scene.ngeom]
    scene.ngeom += 1
    return geom


def _init(geom: mujoco.MjvGeom, kind: int, size, centre, color: np.ndarray) -> None:
    mujoco.mjv_initGeom(
        geom,
        kind,
        np.asarray(size, dtype=float),
        np.asarray(centre, dtype=float),
        np.eye(3).ravel(),
        color,
    )


def add_polyline(
    scene: mujoco.MjvScene,
    points: np.ndarray,
    z: float,
    width: float,
    colors: Sequence[np.ndarray],
) -> None:
    """Line segments through ``points`` ``(n, 2)`` at height ``z``, ``width`` in pixels; one
    colour, or one per segment.
    """
    line = mujoco.mjtGeom.mjGEOM_LINE
    for s in range(len(points) - 1):
        geom = _new_geom(scene)
        if geom is None:
            return
        _init(geom, line, np.zeros(3), np.zeros(3), colors[s] if len(colors) > 1 else colors[0])
        mujoco.mjv_connector(
            geom,
            line,
            width,
            np.array([points[s, 0], points[s, 1], z]),
            np.array([points[s + 1, 0], points[s + 1, 1], z]),
        )


def add_arrow(scene: mujoco.MjvScene, start, end, width: float) -> None:
    """A grey arrow from ``start`` to ``end`` (3-vectors, m), shaft ``width`` m."""
    geom = _new_geom(scene)
    if geom is None:
        return
    arrow = mujoco.mjtGeom.mjGEOM_ARROW
    _init(geom, arrow, np.zeros(3), np.zeros(3), rgba((0.25, 0.25, 0.3), 0.9))
    mujoco.mjv_connector(
        geom, arrow, width, np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    )


def add_disc(scene: mujoco.MjvScene, centre, radius: float, color: np.ndarray) -> None:
    """A flat disc of ``radius`` m at ``centre`` (3-vector, m)."""
    geom = _new_geom(scene)
    if geom is not None:
        _init(geom, mujoco.mjtGeom.mjGEOM_CYLINDER, [radius, radius, 0.1], centre, color)


def add_slab(scene: mujoco.MjvScene, centre, half_sizes, color: np.ndarray) -> None:
    """A box of ``half_sizes`` m at ``centre`` (3-vectors): the map under everything."""
    geom = _new_geom(scene)
    if geom is not None:
        _init(geom, mujoco.mjtGeom.mjGEOM_BOX, half_sizes, centre, color)

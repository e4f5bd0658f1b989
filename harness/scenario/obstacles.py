"""Scenario geometry: the static obstacles of the worldbody and the robots' shapes.

Conventions (``models/README.md``):

* every geom that is not part of a robot is an **obstacle**, unless it is *decoration*: a geom in
  ``group="2"`` (MuJoCo's visual group, as in the MuJoCo Menagerie), a ``plane`` (a floor) or
  an ``hfield``. An obstacle must be static: a non-decoration geom on a body that moves (a
  joint, a free joint, a mocap body) is an error.
* a robot's **shape** is its geom named ``robot_k_shape`` (a sphere, capsule, cylinder, box or
  ellipsoid); without one the robot is a disc of radius ``mtepp_robot_radius`` (0: a point).

The world is planar: every shape is centred on the robots' plane (its z and the robots' z are
ignored) and must be *upright*, one of its local axes along world z (any rotation about z is
allowed; a capsule or cylinder may lie flat). Such a shape is symmetric about the plane, so the
distance between two of them in 3-D (what FCL measures) is the distance between their
cross-sections in the plane (what :class:`mtepp.geometry.Obstacle` gives the controllers).

:func:`read_geometry` reads both, with findings; :func:`fcl_object` builds an FCL object for a
shape; :func:`check_clearance` refuses starts and goals inside or within ``r_s`` of an obstacle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import fcl
import mujoco
import numpy as np

from harness.scenario.findings import Findings
from harness.scenario.robots import RobotHandles
from mtepp.geometry import Obstacle

__all__ = [
    "DECORATION_GROUP",
    "GeomShape",
    "check_clearance",
    "fcl_object",
    "planar_depth",
    "read_geometry",
    "shape_distance",
]

DECORATION_GROUP = 2
"""Geoms in this MuJoCo geom group only show: they are never obstacles."""

_GEOM = mujoco.mjtGeom
_KINDS = {
    _GEOM.mjGEOM_SPHERE: "sphere",
    _GEOM.mjGEOM_CAPSULE: "capsule",
    _GEOM.mjGEOM_CYLINDER: "cylinder",
    _GEOM.mjGEOM_BOX: "box",
    _GEOM.mjGEOM_ELLIPSOID: "ellipsoid",
}
_DECORATION_TYPES = (_GEOM.mjGEOM_PLANE, _GEOM.mjGEOM_HFIELD)
_UPRIGHT = 1e-6  # |cos| of a local axis with world z that counts as along it


@dataclass(frozen=True, eq=False)
class GeomShape:
    """One MuJoCo geom as a shape of the plane.

    Attributes
    ----------
    name : str
        The geom's name (``geom #k`` if it has none).
    geom : int
        Its index in the compiled model.
    kind : {"sphere", "capsule", "cylinder", "box", "ellipsoid"}
        MuJoCo's geom type.
    size : (float, float, float)
        MuJoCo's ``geom_size`` (half sizes; unused entries 0).
    rotation : (3, 3) array
        The geom's orientation in the world (``geom_xmat``).
    planar : Obstacle
        Its cross-section in the plane. For an obstacle ``centre`` is in world coordinates;
        for a robot's shape it is the offset from the robot's position.
    """

    name: str
    geom: int
    kind: str
    size: tuple[float, float, float]
    rotation: np.ndarray
    planar: Obstacle

    @property
    def offset(self) -> np.ndarray:
        """Centre in the plane, ``(2,)``: world position, or offset from the robot."""
        return np.asarray(self.planar.centre)

    @property
    def is_disc(self) -> bool:
        """Its cross-section is a disc about its centre (distances have a closed form)."""
        return self.planar.kind == "disc"


def _name(model: mujoco.MjModel, geom: int) -> str:
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, geom) or f"geom #{geom}"


def _planar(
    name: str, kind: str, size: np.ndarray, rotation: np.ndarray, centre: np.ndarray
) -> Obstacle | str:
    """The cross-section, or a message saying why the geom is not upright."""
    if kind == "sphere":
        return Obstacle(name, "disc", tuple(centre), 0.0, (float(size[0]),))
    if kind in ("capsule", "cylinder"):  # symmetric about its axis, the local z
        radius = float(size[0])
        tilt = abs(rotation[2, 2])
        if abs(tilt - 1.0) <= _UPRIGHT:
            return Obstacle(name, "disc", tuple(centre), 0.0, (radius,))
        if tilt > _UPRIGHT:
            return "is tilted out of the plane (stand it upright, or lay it flat)"
        axis = rotation[:2, 2]  # the local z axis lies in the plane
        angle = math.atan2(axis[1], axis[0])
        planar_kind = "capsule" if kind == "capsule" else "box"
        return Obstacle(name, planar_kind, tuple(centre), angle, (float(size[1]), radius))
    vertical = np.flatnonzero(np.abs(np.abs(rotation[2]) - 1.0) <= _UPRIGHT)
    if vertical.size == 0:
        return "is tilted out of the plane (rotate it about z only)"
    up = int(vertical[0])  # the local axis along world z
    # box, ellipsoid: the two other local axes span the plane
    first, second = (k for k in range(3) if k != up)
    axis = rotation[:2, first]
    angle = math.atan2(axis[1], axis[0])
    planar_kind = "box" if kind == "box" else "ellipse"
    return Obstacle(
        name, planar_kind, tuple(centre), angle, (float(size[first]), float(size[second]))
    )


def _shape(
    model: mujoco.MjModel, data: mujoco.MjData, geom: int, origin: np.ndarray, found: Findings
) -> GeomShape | None:
    name = _name(model, geom)
    kind = _KINDS.get(int(model.geom_type[geom]))
    if kind is None:
        type_name = mujoco.mjtGeom(int(model.geom_type[geom])).name[len("mjGEOM_") :].lower()
        found.error(
            f"geom '{name}'",
            f"is a {type_name}, which the safety monitor cannot measure (use a sphere, capsule, "
            f'cylinder, box or ellipsoid, or mark it decoration with group="{DECORATION_GROUP}")',
        )
        return None
    rotation = data.geom_xmat[geom].reshape(3, 3).copy()
    size = model.geom_size[geom].copy()
    planar = _planar(name, kind, size, rotation, data.geom_xpos[geom][:2] - origin)
    if isinstance(planar, str):
        found.error(f"geom '{name}'", planar)
        return None
    return GeomShape(
        name=name,
        geom=geom,
        kind=kind,
        size=(float(size[0]), float(size[1]), float(size[2])),
        rotation=rotation,
        planar=planar,
    )


def read_geometry(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    robots: list[RobotHandles],
    radius: np.ndarray,
    found: Findings,
) -> tuple[tuple[GeomShape, ...], tuple[GeomShape | None, ...]]:
    """The obstacles of the model and each robot's shape (``None``: a disc of ``radius``).

    Parameters
    ----------
    robots : list of RobotHandles
        The checked robots, in order.
    radius : (n_robots,) array
        ``mtepp_robot_radius``; a robot with a shape geom must leave it 0.

    Returns
    -------
    obstacles : tuple of GeomShape
        In geom order.
    shapes : tuple of GeomShape or None
        Per robot.
    """
    root = model.body_rootid
    owner = {robot.body: k for k, robot in enumerate(robots)}
    shapes: list[GeomShape | None] = [None] * len(robots)
    obstacles: list[GeomShape] = []
    for geom in range(model.ngeom):
        body = int(model.geom_bodyid[geom])
        robot = owner.get(int(root[body]))
        name = _name(model, geom)
        if robot is not None:
            if name != f"{robots[robot].name}_shape":
                continue
            origin = data.xpos[robots[robot].body][:2]
            shape = _shape(model, data, geom, origin, found)
            if shape is not None and radius[robot] != 0:
                found.error(
                    f"geom '{name}'",
                    f"gives {robots[robot].name} its shape, and mtepp_robot_radius gives it a "
                    f"radius {radius[robot]:g} m too (give one: remove the radius, or the shape)",
                )
            shapes[robot] = shape
            continue
        if (
            int(model.geom_group[geom]) == DECORATION_GROUP
            or int(model.geom_type[geom]) in _DECORATION_TYPES
        ):
            continue
        if model.body_weldid[body] != 0 or model.body_mocapid[body] >= 0:
            body_name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body) or f"#{body}"
            found.error(
                f"geom '{name}'",
                f"is an obstacle on body '{body_name}', which moves (a joint or mocap); "
                "obstacles are static (put it on a body without joints, or mark it decoration "
                f'with group="{DECORATION_GROUP}")',
            )
            continue
        shape = _shape(model, data, geom, np.zeros(2), found)
        if shape is not None:
            obstacles.append(shape)
    return tuple(obstacles), tuple(shapes)


def fcl_object(shape: GeomShape | None, radius: float = 0.0) -> fcl.CollisionObject:
    """An FCL object of ``shape`` (at its offset, on the plane z = 0), or a sphere of
    ``radius`` for a robot without a shape. Move it with ``setTranslation``.
    """
    if shape is None:
        return fcl.CollisionObject(fcl.Sphere(float(radius)))
    a, b, c = shape.size
    geometry = {
        "sphere": lambda: fcl.Sphere(a),
        "capsule": lambda: fcl.Capsule(a, 2 * b),
        "cylinder": lambda: fcl.Cylinder(a, 2 * b),
        "box": lambda: fcl.Box(2 * a, 2 * b, 2 * c),
        "ellipsoid": lambda: fcl.Ellipsoid(a, b, c),
    }[shape.kind]()
    position = np.array([*shape.offset, 0.0])
    return fcl.CollisionObject(geometry, fcl.Transform(shape.rotation, position))


_PLAIN = fcl.DistanceRequest(enable_nearest_points=True)


def planar_depth(
    first: Obstacle | None, radius: float, first_at: np.ndarray, second: Obstacle, second_at
) -> tuple[float, np.ndarray]:
    """Signed distance of two overlapping shapes in the plane (<= 0) and a normal (the second
    shape's gradient at the first's centre). ``first`` is ``None`` for a disc of ``radius``;
    each shape's ``centre`` is its offset from ``*_at``.

    A disc against a convex shape is exact (the shape's signed distance at the disc's centre
    minus its radius); two other shapes give the deepest point of either outline in the other.
    """
    first_at, second_at = np.asarray(first_at, dtype=float), np.asarray(second_at, dtype=float)
    if first is None or (first.kind == "disc" and radius == 0):
        centre = first_at if first is None else first_at + first.centre
        reach = radius if first is None else first.sizes[0]
        distance, gradient = second.distance_and_gradient((centre - second_at)[None])
        return min(float(distance[0]) - reach, 0.0), gradient[0]
    if first.kind == "disc":
        return planar_depth(None, first.sizes[0], first_at + first.centre, second, second_at)
    centre = first_at + first.centre
    gradient = second.gradient((centre - second_at)[None])[0]
    into_second = second.signed_distance(first.outline(64) + first_at - second_at).min()
    if second.kind == "disc":
        into_first = (
            first.signed_distance((second_at + second.centre - first_at)[None])[0] - second.sizes[0]
        )
    else:
        into_first = first.signed_distance(second.outline(64) + second_at - first_at).min()
    return min(float(into_second), float(into_first), 0.0), gradient


def shape_distance(
    first: fcl.CollisionObject, second: fcl.CollisionObject
) -> tuple[float, np.ndarray]:
    """Surface distance of two FCL objects and the unit normal from ``second`` to ``first``
    (the gradient of the distance as ``first`` translates), ``(2,)``.

    FCL's plain query, exact for the primitive pairs it solves in closed form; a value <= 0
    means the shapes overlap, and the caller measures how deep with :func:`planar_depth` (FCL's
    signed query gives the 3-D penetration, through a cylinder's cap, not the planar one, and
    does not return for two concentric spheres).
    """
    result = fcl.DistanceResult()
    distance = fcl.distance(first, second, _PLAIN, result)
    if distance <= 0:
        return float(distance), np.zeros(2)
    on_first, on_second = result.nearest_points
    offset = (np.asarray(on_first) - np.asarray(on_second))[:2]
    norm = math.hypot(offset[0], offset[1])
    return float(distance), (offset / norm if norm > 0 else np.zeros(2))


def check_clearance(
    names: tuple[str, ...],
    starts: np.ndarray,
    goals: np.ndarray,
    radius: np.ndarray,
    shapes: tuple[GeomShape | None, ...],
    obstacles: tuple[GeomShape, ...],
    safety_distance: float,
    found: Findings,
) -> None:
    """Starts and goals must keep ``r_s`` from every obstacle (surface to surface)."""
    if not obstacles:
        return
    solid = [fcl_object(obstacle) for obstacle in obstacles]
    for k, name in enumerate(names):
        robot = fcl_object(shapes[k], radius[k])
        base = robot.getTranslation()
        for what, point in (("start", starts[k]), ("goal", goals[k])):
            robot.setTranslation(base + np.array([point[0], point[1], 0.0]))
            for obstacle, body in zip(obstacles, solid, strict=True):
                distance, _ = shape_distance(robot, body)
                if distance >= safety_distance:
                    continue
                place = (
                    f"inside obstacle '{obstacle.name}'"
                    if distance < 0
                    else f"{distance:.2f} m from obstacle '{obstacle.name}'"
                )
                found.error(
                    name,
                    f"{what} {place} (surfaces), closer than the safety distance "
                    f"{safety_distance:g} m (move the {what} or the obstacle)",
                )

"""The 3D scene of an MCAP log: ``/scene`` (``foxglove.SceneUpdate``) and ``/tf`` messages.

:class:`FoxgloveScene` turns each :class:`~harness.runner.PeriodSample` into the messages
Foxglove's 3D panel draws: robots as spheres with their names, ``r_s / 2`` circles (they touch
when a pair is ``r_s`` apart; red while a pair is closer), wind arrows, trails of the last
:data:`TRAIL_SECONDS`, goals, the obstacles (their outlines in the plane, and a thin
outline ``r_s`` out, in the first update; static entities with ids ``obstacle/<name>``), and a
frame per robot under :data:`WORLD_FRAME`.
:class:`~harness.log.writer.McapLogger` logs them.
"""

from __future__ import annotations

import bisect
import math

import numpy as np
from foxglove.messages import (
    ArrowPrimitive,
    Color,
    CylinderPrimitive,
    FrameTransform,
    FrameTransforms,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Vector3,
)

from harness.log.format import timestamp
from harness.runner import PeriodSample
from harness.scenario import Scenario
from harness.view.colors import robot_color

__all__ = ["TRAIL_POINTS", "TRAIL_SECONDS", "WORLD_FRAME", "FoxgloveScene"]

WORLD_FRAME = "world"
"""The fixed frame of the scene and the parent of every robot's frame in ``/tf``."""
TRAIL_SECONDS = 30.0
"""Length of the trails in the 3D scene (simulated seconds)."""
TRAIL_POINTS = 90
"""Most points per trail (older samples are decimated)."""
_CIRCLE_POINTS = 64


def _color(rgb: tuple[float, float, float], alpha: float = 1.0) -> Color:
    return Color(r=rgb[0], g=rgb[1], b=rgb[2], a=alpha)


def _pose(x: float, y: float, z: float = 0.0) -> Pose:
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=Quaternion(w=1.0))


class FoxgloveScene:
    """The 3D scene of one run, sample by sample; it keeps the robots' trails.

    Parameters
    ----------
    scenario : Scenario
        Sphere sizes come from the robots' geoms (at least ``robot_radius`` and 0.5 m), circle
        radii from ``r_s / 2 + robot_radius``.
    """

    def __init__(self, scenario: Scenario) -> None:
        self.problem = problem = scenario.problem
        self._trail: list[list[Point3]] = [[] for _ in scenario.robots]
        self._trail_times: list[float] = []
        model = scenario.model
        self._visual_radius = [
            float(
                max(
                    np.max(model.geom_rbound[model.geom_bodyid == robot.body], initial=0.0),
                    problem.robot_radius[k],
                    0.5,
                )
            )
            for k, robot in enumerate(scenario.robots)
        ]
        angles = np.linspace(0.0, 2 * np.pi, _CIRCLE_POINTS, endpoint=False)
        self._rings = [
            [Point3(x=r * math.cos(a), y=r * math.sin(a), z=0.0) for a in angles]
            for r in 0.5 * problem.safety_distance + problem.robot_radius
        ]

    def update(self, sample: PeriodSample, *, violation: bool) -> SceneUpdate:
        """Add ``sample`` to the trails and return its ``/scene`` message.

        Parameters
        ----------
        sample : PeriodSample
        violation : bool
            Some pair is closer than ``r_s`` (the circles are drawn red).

        Returns
        -------
        SceneUpdate
            Three entities per robot: ``<name>`` (sphere, circle, wind arrow, label),
            ``<name>/trail`` and ``<name>/goal``; in the first update also one
            ``obstacle/<name>`` per obstacle.
        """
        time = float(sample.time)
        for k, position in enumerate(sample.positions):
            self._trail[k].append(Point3(x=float(position[0]), y=float(position[1]), z=0.0))
        self._trail_times.append(time)
        return self._scene_update(sample, violation)

    def _obstacles(self, sample: PeriodSample) -> list[SceneEntity]:
        """One static entity per obstacle: its outline, solid, and the ``r_s`` clearance line."""
        stamp = timestamp(sample.time)
        entities = []
        for obstacle in self.problem.obstacles:
            outline = [Point3(x=float(x), y=float(y), z=0.0) for x, y in obstacle.outline(64)]
            grown = [  # r_s out along the outward normal of each outline point
                Point3(x=float(x), y=float(y), z=0.0)
                for x, y in obstacle.outline(64)
                + self.problem.safety_distance * obstacle.gradient(obstacle.outline(64))
            ]
            entities.append(
                SceneEntity(
                    timestamp=stamp,
                    frame_id=WORLD_FRAME,
                    id=f"obstacle/{obstacle.name}",
                    lines=[
                        LinePrimitive(
                            type=LinePrimitiveLineType.LineLoop,
                            pose=_pose(0, 0),
                            thickness=3.0,
                            scale_invariant=True,
                            points=outline,
                            color=Color(r=0.35, g=0.33, b=0.3, a=1.0),
                        ),
                        LinePrimitive(
                            type=LinePrimitiveLineType.LineLoop,
                            pose=_pose(0, 0),
                            thickness=1.0,
                            scale_invariant=True,
                            points=grown,
                            color=Color(r=0.35, g=0.33, b=0.3, a=0.4),
                        ),
                    ],
                    texts=[
                        TextPrimitive(
                            pose=_pose(*obstacle.centre, 2.0),
                            billboard=True,
                            font_size=11.0,
                            scale_invariant=True,
                            color=Color(r=0.2, g=0.2, b=0.2, a=1.0),
                            text=obstacle.name,
                        )
                    ],
                )
            )
        return entities

    def transforms(self, sample: PeriodSample) -> FrameTransforms:
        """The ``/tf`` message of ``sample``: :data:`WORLD_FRAME` to each robot's frame."""
        stamp = timestamp(float(sample.time))
        return FrameTransforms(
            transforms=[
                FrameTransform(
                    timestamp=stamp,
                    parent_frame_id=WORLD_FRAME,
                    child_frame_id=name,
                    translation=Vector3(x=float(p[0]), y=float(p[1]), z=0.0),
                    rotation=Quaternion(w=1.0),
                )
                for name, p in zip(self.problem.robot_names, sample.positions)
            ]
        )

    def _trail_indices(self) -> list[int]:
        """Samples of the last :data:`TRAIL_SECONDS`, at most about :data:`TRAIL_POINTS`, on a
        stride that does not move from one sample to the next (no flicker).
        """
        times = self._trail_times
        last = len(times) - 1
        first = bisect.bisect_left(times, times[last] - TRAIL_SECONDS)
        stride = max(1, -(-(last - first + 1) // TRAIL_POINTS))
        indices = list(range(first + (-first) % stride, last, stride))
        return [*indices, last]

    def _scene_update(self, sample: PeriodSample, violation: bool) -> SceneUpdate:
        problem = self.problem
        stamp = timestamp(sample.time)
        trail = self._trail_indices()
        entities = []
        for k, name in enumerate(problem.robot_names):
            rgb = robot_color(k)
            x, y = (float(v) for v in sample.positions[k])
            gx, gy = (float(v) for v in problem.goals[k])
            diameter = 2 * self._visual_radius[k]
            wind = sample.wind[k]
            speed = float(np.linalg.norm(wind))
            arrows = []
            if speed > 1e-9:
                heading = math.atan2(float(wind[1]), float(wind[0]))
                arrows.append(
                    ArrowPrimitive(
                        pose=Pose(
                            position=Vector3(x=x, y=y, z=0.5),
                            orientation=Quaternion(
                                z=math.sin(heading / 2), w=math.cos(heading / 2)
                            ),
                        ),
                        shaft_length=3.0 * speed,
                        shaft_diameter=0.6,
                        head_length=2.0,
                        head_diameter=1.5,
                        color=Color(r=0.3, g=0.3, b=0.3, a=0.8),
                    )
                )
            entities.append(
                SceneEntity(
                    timestamp=stamp,
                    frame_id=WORLD_FRAME,
                    id=name,
                    spheres=[
                        SpherePrimitive(
                            pose=_pose(x, y),
                            size=Vector3(x=diameter, y=diameter, z=diameter),
                            color=_color(rgb),
                        )
                    ],
                    lines=[
                        LinePrimitive(
                            type=LinePrimitiveLineType.LineLoop,
                            pose=_pose(x, y),
                            thickness=2.0,
                            scale_invariant=True,
                            points=self._rings[k],
                            color=Color(r=0.9, g=0.1, b=0.1, a=1.0)
                            if violation
                            else _color(rgb, 0.6),
                        )
                    ],
                    arrows=arrows,
                    texts=[
                        TextPrimitive(
                            pose=_pose(x, y, diameter),
                            billboard=True,
                            font_size=14.0,
                            scale_invariant=True,
                            color=_color(rgb),
                            text=name,
                        )
                    ],
                )
            )
            entities.append(
                SceneEntity(
                    timestamp=stamp,
                    frame_id=WORLD_FRAME,
                    id=f"{name}/trail",
                    lines=[
                        LinePrimitive(
                            type=LinePrimitiveLineType.LineStrip,
                            pose=_pose(0, 0),
                            thickness=2.0,
                            scale_invariant=True,
                            points=[self._trail[k][i] for i in trail],
                            color=_color(rgb, 0.5),
                        )
                    ],
                )
            )
            entities.append(
                SceneEntity(
                    timestamp=stamp,
                    frame_id=WORLD_FRAME,
                    id=f"{name}/goal",
                    cylinders=[
                        CylinderPrimitive(
                            pose=_pose(gx, gy, -0.1),
                            size=Vector3(x=4.0, y=4.0, z=0.2),
                            bottom_scale=1.0,
                            top_scale=1.0,
                            color=_color(rgb, 0.5),
                        )
                    ],
                    texts=[
                        TextPrimitive(
                            pose=_pose(gx, gy, 2.0),
                            billboard=True,
                            font_size=12.0,
                            scale_invariant=True,
                            color=_color(rgb),
                            text=f"goal of {name}",
                        )
                    ],
                )
            )
        if sample.index == 0:  # static: drawn once, from the start
            entities += self._obstacles(sample)
        return SceneUpdate(entities=entities)

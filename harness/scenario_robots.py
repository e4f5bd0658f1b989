"""Scenario robots: bodies ``robot_k`` with their joints, motors and goal sites.

Robot ``k`` is a ``<body name="robot_k">`` at its start, a direct child of ``<worldbody>``, with
slide joints ``robot_k_x`` / ``robot_k_y`` (world axes x, y) and ``<motor>`` actuators
``robot_k_ux`` / ``robot_k_uy`` on them with a symmetric ``ctrlrange="-U_M U_M"``;
``B_s = gear / (mass + armature)``. Its goal is ``<site name="goal_k" pos="x y 0"/>`` in the
worldbody. :class:`RobotHandles` says where a robot lives in the compiled model.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import mujoco
import numpy as np

from harness.scenario_findings import _Findings

__all__ = ["RobotHandles"]

_FARTHEST = 1e9  # metres; MuJoCo calls |qpos| > 1e10 unstable
_ROBOT = re.compile(r"^robot_([A-Za-z0-9]+)$")


@dataclass(frozen=True)
class RobotHandles:
    """Where robot ``name`` lives in the compiled model (indices, not names)."""

    name: str
    body: int
    qpos: tuple[int, int]
    dof: tuple[int, int]
    actuators: tuple[int, int]
    mass: float


def _robot_key(name: str) -> tuple[int, int, str]:
    suffix = _ROBOT.match(name).group(1)
    return (0, int(suffix), suffix) if suffix.isdigit() else (1, 0, suffix)


@dataclass
class _RobotTable:
    robots: list[RobotHandles] = field(default_factory=list)
    starts: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    goals: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    bounds: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    gains: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))


def _read_robots(
    spec: mujoco.MjSpec, model: mujoco.MjModel, data: mujoco.MjData, found: _Findings
) -> _RobotTable:
    names = sorted((b.name for b in spec.bodies if _ROBOT.match(b.name or "")), key=_robot_key)
    table = _RobotTable()
    if not names:
        found.error(
            "worldbody", "no robots: add bodies named robot_1, robot_2, ... (see models/README.md)"
        )
        return table
    inertia = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, inertia)
    starts, goals, bounds, gains = [], [], [], []
    for name in names:
        suffix = name[len("robot_"):]
        read = _read_robot(model, data, inertia, name, found)
        goal = _read_goal(model, data, name, suffix, found)
        if read is None or goal is None:
            continue
        robot, bound, gain = read
        start = data.xpos[robot.body][:2].copy()
        for label, point in ((name, start), (f"site 'goal_{suffix}'", goal)):
            if np.max(np.abs(point)) > _FARTHEST:
                found.error(
                    label,
                    f"position {point.tolist()} is farther than {_FARTHEST:g} m from the origin, "
                    "where MuJoCo's numbers lose their precision (move the scene near the origin)",
                )
        table.robots.append(robot)
        starts.append(start)
        goals.append(goal)
        bounds.append(bound)
        gains.append(gain)
    _check_foreign_actuators(model, table.robots, found)
    if table.robots:
        table.starts, table.goals = np.array(starts), np.array(goals)
        table.bounds, table.gains = np.array(bounds), np.array(gains)
    return table


def _read_goal(
    model: mujoco.MjModel, data: mujoco.MjData, name: str, suffix: str, found: _Findings
) -> np.ndarray | None:
    goal = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"goal_{suffix}")
    if goal < 0:
        found.error(
            name,
            f"has no goal site 'goal_{suffix}' "
            f'(add <site name="goal_{suffix}" pos="x y 0"/> to the worldbody)',
        )
        return None
    if model.body_weldid[model.site_bodyid[goal]] != 0:
        found.error(
            f"site 'goal_{suffix}'",
            "is on a moving body; a goal is fixed (put the site in the worldbody)",
        )
        return None
    return data.site_xpos[goal][:2].copy()


def _read_robot(
    model: mujoco.MjModel, data: mujoco.MjData, inertia: np.ndarray, name: str, found: _Findings
) -> tuple[RobotHandles, list[float], list[float]] | None:
    """Joints, actuators, bound and gain of one robot, or ``None`` after recording errors."""
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    errors_before = found.n_errors
    if model.body_parentid[body] != 0:
        found.error(name, "must be a direct child of <worldbody> (robots are not nested)")
    joints = [_read_joint(model, data, body, name, axis, found) for axis in "xy"]
    expected = {f"{name}_x", f"{name}_y"}
    extra = [
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"(unnamed joint {j})"
        for j in range(model.njnt)
        if model.jnt_bodyid[j] == body
        and mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) not in expected
    ]
    if extra:
        found.error(name, f"has extra joints {extra} (a robot has exactly the two slide joints)")
    if found.n_errors > errors_before:
        return None
    dofs = [int(model.jnt_dofadr[j]) for j in joints]
    for dof, axis in zip(dofs, "xy"):
        if not (math.isfinite(inertia[dof, dof]) and inertia[dof, dof] > 0):
            found.error(name, f"mass along {axis} is {inertia[dof, dof]:g}; give the geom a mass")
            return None
    _warn_passive(model, name, joints, dofs, body, found)
    actuators, bounds, gains = [], [], []
    for joint, dof, axis in zip(joints, dofs, "xy"):
        read = _read_actuator(model, name, axis, joint, found)
        if read is not None:
            actuator, bound, gear = read
            actuators.append(actuator)
            bounds.append(bound)
            gains.append(gear / inertia[dof, dof])
    if found.n_errors > errors_before:
        return None
    handles = RobotHandles(
        name=name,
        body=body,
        qpos=tuple(int(model.jnt_qposadr[j]) for j in joints),
        dof=tuple(dofs),
        actuators=tuple(actuators),
        mass=float(model.body_mass[body]),
    )
    return handles, bounds, gains


def _axis_text(axis: str) -> str:
    return "1 0 0" if axis == "x" else "0 1 0"


def _read_joint(
    model: mujoco.MjModel, data: mujoco.MjData, body: int, name: str, axis: str, found: _Findings
) -> int:
    """The joint id of ``{name}_{axis}`` if it is a usable slide joint, else -1 (recorded)."""
    joint_name = f"{name}_{axis}"
    element = f"joint '{joint_name}'"
    joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint_name)
    expected = np.eye(3)["xy".index(axis)]
    if joint < 0:
        found.error(
            name,
            f"has no joint '{joint_name}' (add <joint name=\"{joint_name}\" type=\"slide\" "
            f'axis="{_axis_text(axis)}"/> to the body)',
        )
    elif model.jnt_bodyid[joint] != body:
        found.error(element, f"is not in body '{name}' (move it there)")
    elif model.jnt_type[joint] != mujoco.mjtJoint.mjJNT_SLIDE:
        found.error(element, 'must be type="slide" (robots are planar point masses)')
    elif not np.allclose(data.xaxis[joint], expected, atol=1e-9):
        found.error(
            element,
            f"axis is {np.round(data.xaxis[joint], 6).tolist()} in the world, expected the world "
            f'{axis} axis (axis="{_axis_text(axis)}" on an unrotated body)',
        )
    elif model.qpos0[model.jnt_qposadr[joint]] != 0:
        found.error(element, "has a nonzero ref; the body's pos is the start (remove ref)")
    else:
        return joint
    return -1


def _warn_passive(
    model: mujoco.MjModel, name: str, joints: list[int], dofs: list[int], body: int,
    found: _Findings,
) -> None:
    passive = {
        "damping": model.dof_damping[dofs],
        "stiffness": model.jnt_stiffness[joints],
        "frictionloss": model.dof_frictionloss[dofs],
    }
    for label, values in passive.items():
        if np.any(values != 0):
            found.warning(
                name,
                f"joint {label} is not zero: it adds a force that eq. 1 does not model "
                f'({label}="0")',
            )
    if np.any(model.jnt_limited[joints]):
        found.warning(name, 'a joint is limited: the robot stops at its range (limited="false")')
    for geom in range(model.ngeom):
        if model.geom_bodyid[geom] == body and (
            model.geom_contype[geom] or model.geom_conaffinity[geom]
        ):
            found.warning(
                name,
                'geoms collide physically; safety is measured, not simulated (contype="0" '
                'conaffinity="0")',
            )
            break


def _read_actuator(
    model: mujoco.MjModel, name: str, axis: str, joint: int, found: _Findings
) -> tuple[int, float, float] | None:
    """``(actuator id, U_M, gear)`` of ``{name}_u{axis}``, or ``None`` after recording errors."""
    actuator_name = f"{name}_u{axis}"
    joint_name = f"{name}_{axis}"
    element = f"actuator '{actuator_name}'"
    actuator = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, actuator_name)
    if actuator < 0:
        found.error(
            name,
            f"has no actuator '{actuator_name}' (add <motor name=\"{actuator_name}\" "
            f'joint="{joint_name}" ctrlrange="-1 1"/> to <actuator>)',
        )
        return None
    if (
        model.actuator_trntype[actuator] != mujoco.mjtTrn.mjTRN_JOINT
        or model.actuator_trnid[actuator, 0] != joint
    ):
        found.error(element, f"must act on joint '{joint_name}' (set joint=\"{joint_name}\")")
        return None
    if (
        model.actuator_dyntype[actuator] != mujoco.mjtDyn.mjDYN_NONE
        or model.actuator_biastype[actuator] != mujoco.mjtBias.mjBIAS_NONE
        or model.actuator_gaintype[actuator] != mujoco.mjtGain.mjGAIN_FIXED
        or model.actuator_gainprm[actuator, 0] != 1
    ):
        found.error(element, "must be a plain <motor> (force = gear * ctrl)")
        return None
    low, high = (float(x) for x in model.actuator_ctrlrange[actuator])
    if not model.actuator_ctrllimited[actuator]:
        given = "" if low == high == 0 else f' (MuJoCo ignores ctrlrange="{low:g} {high:g}")'
        found.error(
            element,
            f'has no valid ctrlrange{given}; the input bound U_M is ctrlrange="-U_M U_M" with '
            'U_M > 0, e.g. ctrlrange="-1 1"',
        )
        return None
    if not np.isclose(low, -high) or high <= 0:
        fix = f"-{high:g} {high:g}" if high > 0 else f"{low:g} {-low:g}"
        found.error(
            element,
            f'ctrlrange "{low:g} {high:g}" is not symmetric about 0; the input bound is '
            f'ctrlrange="-U_M U_M" (e.g. ctrlrange="{fix}")',
        )
        return None
    gear = float(model.actuator_gear[actuator, 0])
    if not gear > 0:
        found.error(element, f'gear must be positive; got {gear:g} (gear="1")')
        return None
    if model.actuator_forcelimited[actuator]:
        force_low, force_high = model.actuator_forcerange[actuator]
        if force_high < gear * high or force_low > -gear * high:
            found.warning(
                element,
                f'forcerange "{force_low:g} {force_high:g}" clips gear * U_M = {gear * high:g}, '
                "so the input bound is not the ctrlrange (remove forcerange)",
            )
    return actuator, high, gear


def _check_foreign_actuators(
    model: mujoco.MjModel, robots: list[RobotHandles], found: _Findings
) -> None:
    """Only a robot's two motors may drive its joints."""
    own = {a for robot in robots for a in robot.actuators}
    joints = {
        j: robot.name for robot in robots for j in range(model.njnt)
        if model.jnt_bodyid[j] == robot.body
    }
    for actuator in range(model.nu):
        if actuator in own or model.actuator_trntype[actuator] != mujoco.mjtTrn.mjTRN_JOINT:
            continue
        joint = int(model.actuator_trnid[actuator, 0])
        if joint in joints:
            label = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, actuator)
            found.error(
                f"actuator '{label or actuator}'",
                f"drives a joint of {joints[joint]}; only {joints[joint]}_ux and "
                f"{joints[joint]}_uy may (remove it)",
            )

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

from harness.scenario.findings import Findings
from harness.scenario.parameters import RANGES

__all__ = [
    "RobotHandles",
    "read_robots",
    "robot_bodies",
]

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


def robot_bodies(model: mujoco.MjModel) -> dict[int, str]:
    """Body id -> name of every body named like a robot, ``robot_k`` (checked or not)."""
    bodies = {}
    for body in range(model.nbody):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body) or ""
        if _ROBOT.match(name):
            bodies[body] = name
    return bodies


def read_robots(model: mujoco.MjModel, data: mujoco.MjData, found: Findings) -> _RobotTable:
    """The robots of ``model`` (``robot_k``): bodies, joints, motors and goals, with findings."""
    names = sorted(robot_bodies(model).values(), key=_robot_key)
    table = _RobotTable()
    if not names:
        found.error(
            "worldbody", "no robots: add bodies named robot_1, robot_2, ... (see models/README.md)"
        )
        return table
    subtree_joints: dict[int, list[int]] = {}
    for joint in range(model.njnt):
        subtree_joints.setdefault(int(model.body_rootid[model.jnt_bodyid[joint]]), []).append(joint)
    starts, goals, bounds, gains = [], [], [], []
    for name in names:
        suffix = name[len("robot_") :]
        read = _read_robot(model, data, subtree_joints, name, found)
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
    if table.robots:
        table.starts, table.goals = np.array(starts), np.array(goals)
        table.bounds, table.gains = np.array(bounds), np.array(gains)
    return table


def _read_goal(
    model: mujoco.MjModel, data: mujoco.MjData, name: str, suffix: str, found: Findings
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
    model: mujoco.MjModel,
    data: mujoco.MjData,
    subtree_joints: dict[int, list[int]],
    name: str,
    found: Findings,
) -> tuple[RobotHandles, list[float], list[float]] | None:
    """Joints, actuators, bound and gain of one robot, or ``None`` after recording errors."""
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    errors_before = found.n_errors
    if model.body_parentid[body] != 0:
        found.error(name, "must be a direct child of <worldbody> (robots are not nested)")
    joints = [_read_joint(model, data, body, name, axis, found) for axis in "xy"]
    expected = {f"{name}_x", f"{name}_y"}
    extra = []
    for j in subtree_joints.get(body, []):
        joint_name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        owner = int(model.jnt_bodyid[j])
        if owner == body and joint_name in expected:
            continue
        label = repr(joint_name) if joint_name else f"(unnamed joint {j})"
        if owner != body:
            child = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, owner)
            label += f" in child body {child or owner!r}"
        extra.append(label)
    if extra:
        found.error(
            name,
            f"has extra joints [{', '.join(extra)}] (a robot has exactly the two slide joints, "
            "and its child bodies none: remove them)",
        )
    if found.n_errors > errors_before:
        return None
    dofs = [int(model.jnt_dofadr[j]) for j in joints]
    masses = [_dof_inertia(model, data, dof) for dof in dofs]
    for mass, axis in zip(masses, "xy"):
        if not (math.isfinite(mass) and mass > 0):
            found.error(name, f"mass along {axis} is {mass:g}; give the geom a mass")
            return None
    _check_passive(model, name, joints, dofs, body, found)
    actuators, bounds, gains = [], [], []
    for joint, mass, axis in zip(joints, masses, "xy"):
        read = _read_actuator(model, name, axis, joint, found)
        if read is not None:
            actuator, bound, gear = read
            gain = gear / mass
            low, high = RANGES["input_gain"]
            if not low <= gain <= high:
                found.error(
                    f"actuator '{name}_u{axis}'",
                    f"input gain B = gear / (mass + armature) = {gain:g} is outside the allowed "
                    f"range [{low:g}, {high:g}] (rescale gear or the mass)",
                )
                continue
            actuators.append(actuator)
            bounds.append(bound)
            gains.append(gain)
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


def _dof_inertia(model: mujoco.MjModel, data: mujoco.MjData, dof: int) -> float:
    """``M[dof, dof]``: mass plus armature along a slide (one column of ``M``, ``O(nv)``)."""
    unit = np.zeros(model.nv)
    unit[dof] = 1.0
    column = np.zeros(model.nv)
    mujoco.mj_mulM(model, data, column, unit)
    return float(column[dof])


def _axis_text(axis: str) -> str:
    return "1 0 0" if axis == "x" else "0 1 0"


def _read_joint(
    model: mujoco.MjModel, data: mujoco.MjData, body: int, name: str, axis: str, found: Findings
) -> int:
    """The joint id of ``{name}_{axis}`` if it is a usable slide joint, else -1 (recorded)."""
    joint_name = f"{name}_{axis}"
    element = f"joint '{joint_name}'"
    joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint_name)
    expected = np.eye(3)["xy".index(axis)]
    if joint < 0:
        found.error(
            name,
            f'has no joint \'{joint_name}\' (add <joint name="{joint_name}" type="slide" '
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


def _check_passive(
    model: mujoco.MjModel,
    name: str,
    joints: list[int],
    dofs: list[int],
    body: int,
    found: Findings,
) -> None:
    """Passive joint forces and limits change the motion without the report showing them."""
    passive = {
        "damping": np.concatenate([model.dof_damping[dofs], model.dof_dampingpoly[dofs].ravel()]),
        "stiffness": np.concatenate(
            [model.jnt_stiffness[joints], model.jnt_stiffnesspoly[joints].ravel()]
        ),
        "frictionloss": model.dof_frictionloss[dofs],
    }
    for label, values in passive.items():
        if np.any(values != 0):
            found.error(
                name,
                f"joint {label} is not zero: it adds a force that eq. 1 does not model and the "
                f'report does not show ({label}="0" on robot_k_x and robot_k_y)',
            )
    if np.any(model.jnt_limited[joints]):
        found.error(
            name,
            "a joint is limited: the robot would stop at its range, unseen by the report "
            '(limited="false")',
        )
    if np.any(model.jnt_actfrclimited[joints]):
        found.error(
            name,
            "a joint has an actuatorfrcrange: it clips the motors' force, so the input bound is "
            "not the ctrlrange (remove actuatorfrcrange)",
        )
    geoms = model.body_rootid[model.geom_bodyid] == body  # its own and its child bodies'
    if np.any(geoms & ((model.geom_contype != 0) | (model.geom_conaffinity != 0))):
        found.warning(
            name,
            'geoms collide physically; safety is measured, not simulated (contype="0" '
            'conaffinity="0")',
        )


def _read_actuator(
    model: mujoco.MjModel, name: str, axis: str, joint: int, found: Findings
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
        or model.actuator_plugin[actuator] != -1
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
    bound_low, bound_high = RANGES["input_bound"]
    if not bound_low <= high <= bound_high:
        found.error(
            element,
            f'input bound U_M = {high:g} (ctrlrange="{low:g} {high:g}") is outside the allowed '
            f"range [{bound_low:g}, {bound_high:g}] (larger bounds overflow the energy cost; "
            "rescale the units)",
        )
        return None
    gear = float(model.actuator_gear[actuator, 0])
    if not gear > 0:
        found.error(element, f'gear must be positive; got {gear:g} (gear="1")')
        return None
    if model.actuator_forcelimited[actuator]:
        force_low, force_high = model.actuator_forcerange[actuator]
        if force_high < gear * high or force_low > -gear * high:
            found.error(
                element,
                f'forcerange "{force_low:g} {force_high:g}" clips gear * U_M = {gear * high:g}, '
                "so the input bound is not the ctrlrange (remove forcerange)",
            )
            return None
    for attribute, value in (
        ("delay", model.actuator_delay[actuator]),
        ("damping", model.actuator_damping[actuator]),
    ):
        if value != 0:
            found.error(
                element,
                f"has {attribute}={value:g}: the input would not act as eq. 1 says and the "
                f'report would not show it (remove {attribute}="...")',
            )
            return None
    return actuator, high, gear

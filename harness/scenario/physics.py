"""Scenario physics: nothing but a robot's two motors (and the harness's wind) may move it.

MuJoCo has physics of its own that the run report would not show: a medium with its own wind
(``<option wind density viscosity>``), equality constraints, tendons with springs, actuators on
tendons or sites, option flags that switch the motors off or put the robots to sleep, joints on a
robot's child bodies, explicit contact pairs, flexes and plugins. This stage refuses each of them
where it touches a robot, with one line naming the element and the fix; then
:func:`probe_dynamics` checks, at test states, that every robot's acceleration is exactly
``B u`` of eq. 1, which catches what the named checks do not know about.

It also refuses bodies that look like robots but are not named ``robot_k`` (they would be
neither driven nor monitored) and goal sites without their robot. No public names:
:func:`~harness.scenario.check_scenario` runs these checks.
"""

from __future__ import annotations

import copy
import difflib
import re

import mujoco
import numpy as np

from harness.scenario.findings import Findings
from harness.scenario.robots import RobotHandles, robot_bodies

__all__ = [
    "check_physics",
    "probe_dynamics",
]

_GOAL = re.compile(r"^goal_([A-Za-z0-9]+)$")
_LOOKALIKE = 0.8  # difflib ratio above which a body's name reads as a misspelt robot_k
_PROBE_TOLERANCE = 1e-9  # relative, on the robots' accelerations
_OBJ = mujoco.mjtObj


def _name(model: mujoco.MjModel, kind: mujoco.mjtObj, index: int) -> str:
    return mujoco.mj_id2name(model, kind, index) or f"#{index}"


class _Robots:
    """Which bodies, joints, sites, geoms and tendons belong to a robot (its whole subtree)."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.names = robot_bodies(model)  # body id -> robot name
        root = model.body_rootid
        self.of_body = {
            b: self.names[int(root[b])] for b in range(model.nbody) if int(root[b]) in self.names
        }
        self.misnamed: set[str] = set()  # robot names suggested for misnamed bodies
        self.of_tendon = {}
        for tendon in range(model.ntendon):
            start = model.tendon_adr[tendon]
            for wrap in range(start, start + model.tendon_num[tendon]):
                owner = self._wrap_owner(int(model.wrap_type[wrap]), int(model.wrap_objid[wrap]))
                if owner is not None:
                    self.of_tendon[tendon] = owner
                    break

    def _wrap_owner(self, kind: int, index: int) -> str | None:
        model = self.model
        if index < 0:
            return None
        if kind == mujoco.mjtWrap.mjWRAP_JOINT:
            return self.of_body.get(int(model.jnt_bodyid[index]))
        if kind == mujoco.mjtWrap.mjWRAP_SITE:
            return self.of_body.get(int(model.site_bodyid[index]))
        if kind in (
            mujoco.mjtWrap.mjWRAP_SPHERE,
            mujoco.mjtWrap.mjWRAP_CYLINDER,
            mujoco.mjtWrap.mjWRAP_SPOOL,
        ):
            return self.of_body.get(int(model.geom_bodyid[index]))
        return None

    def owner(self, kind: mujoco.mjtObj, index: int) -> str | None:
        """The robot an object belongs to, or ``None``."""
        model = self.model
        if index < 0:
            return None
        body = {
            _OBJ.mjOBJ_BODY: lambda: index,
            _OBJ.mjOBJ_XBODY: lambda: index,
            _OBJ.mjOBJ_JOINT: lambda: int(model.jnt_bodyid[index]),
            _OBJ.mjOBJ_SITE: lambda: int(model.site_bodyid[index]),
            _OBJ.mjOBJ_GEOM: lambda: int(model.geom_bodyid[index]),
        }.get(kind)
        if body is not None:
            return self.of_body.get(body())
        if kind == _OBJ.mjOBJ_TENDON:
            return self.of_tendon.get(index)
        if kind == _OBJ.mjOBJ_FLEX:
            start = model.flex_vertadr[index]
            bodies = model.flex_vertbodyid[start : start + model.flex_vertnum[index]]
            return next((self.of_body[int(b)] for b in bodies if int(b) in self.of_body), None)
        return None


def check_physics(model: mujoco.MjModel, found: Findings) -> None:
    """Every named check of this module (the probe runs later, on the checked robots)."""
    robots = _Robots(model)
    _check_medium(model, found)
    _check_flags(model, robots, found)
    _check_equalities(model, robots, found)
    _check_tendons(model, robots, found)
    _check_pairs(model, robots, found)
    _check_flexes(model, robots, found)
    _check_plugins(model, found)
    _check_actuators(model, robots, found)
    _check_goals(model, robots, found)


def _check_medium(model: mujoco.MjModel, found: Findings) -> None:
    wind = model.opt.wind
    if np.any(wind != 0):
        found.error(
            "option",
            f'wind="{" ".join(f"{w:g}" for w in wind)}" is MuJoCo\'s own wind, which the run '
            "does not report (remove wind=...; choose the wind with mtepp_wind or --wind)",
        )
    for attribute in ("density", "viscosity"):
        value = float(getattr(model.opt, attribute))
        if value != 0:
            found.error(
                "option",
                f'{attribute}="{value:g}" makes MuJoCo drag the robots through a medium, a force '
                f"eq. 1 does not model and the run does not report (remove {attribute}=...; "
                "choose the wind with mtepp_wind or --wind)",
            )


def _check_flags(model: mujoco.MjModel, robots: _Robots, found: Findings) -> None:
    disabled, enabled = model.opt.disableflags, model.opt.enableflags
    flags = (
        (
            disabled & mujoco.mjtDisableBit.mjDSBL_ACTUATION,
            'actuation="disable"',
            "switches every motor off: the robots never move, yet the report shows inputs",
        ),
        (
            disabled & mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL,
            'clampctrl="disable"',
            "stops MuJoCo clamping the inputs to ctrlrange, the input bound U_M",
        ),
        (
            enabled & mujoco.mjtEnableBit.mjENBL_SLEEP,
            'sleep="enable"',
            "lets MuJoCo put resting robots to sleep, and the motors do not wake them",
        ),
    )
    for flag, attribute, effect in flags:
        if flag:
            found.error(
                f"option/flag {attribute}", f"{effect} (remove {attribute.split('=')[0]}=...)"
            )
    if model.opt.disableactuator:
        for actuator in range(model.nu):
            name = _name(model, _OBJ.mjOBJ_ACTUATOR, actuator)
            group = int(model.actuator_group[actuator])
            if (
                name.rsplit("_u", 1)[0] in robots.names.values()
                and 0 <= group < 31
                and model.opt.disableactuator & (1 << group)
            ):
                found.error(
                    f"actuator '{name}'",
                    f"is in actuator group {group}, which <option actuatorgroupdisable> switches "
                    "off: the robot would not move (remove actuatorgroupdisable, or put the motor "
                    "in another group)",
                )


_EQUALITY_OBJECTS = {  # what obj1id, obj2id name (connect and weld say it in eq_objtype)
    mujoco.mjtEq.mjEQ_JOINT: _OBJ.mjOBJ_JOINT,
    mujoco.mjtEq.mjEQ_TENDON: _OBJ.mjOBJ_TENDON,
    mujoco.mjtEq.mjEQ_FLEX: _OBJ.mjOBJ_FLEX,
    mujoco.mjtEq.mjEQ_FLEXVERT: _OBJ.mjOBJ_FLEX,
    mujoco.mjtEq.mjEQ_FLEXSTRAIN: _OBJ.mjOBJ_FLEX,
    mujoco.mjtEq.mjEQ_DISTANCE: _OBJ.mjOBJ_GEOM,
}


def _check_equalities(model: mujoco.MjModel, robots: _Robots, found: Findings) -> None:
    for eq in range(model.neq):
        kind = _EQUALITY_OBJECTS.get(int(model.eq_type[eq])) or _OBJ(int(model.eq_objtype[eq]))
        touched = robots.owner(kind, int(model.eq_obj1id[eq])) or robots.owner(
            kind, int(model.eq_obj2id[eq])
        )
        if touched is None:
            continue
        if kind in (_OBJ.mjOBJ_BODY, _OBJ.mjOBJ_XBODY) and model.eq_obj2id[eq] in (-1, 0):
            what = f"welds or connects {touched} to the world"
        else:
            what = f"constrains {touched}"
        found.error(
            f"equality '{_name(model, _OBJ.mjOBJ_EQUALITY, eq)}'",
            f"{what}: a robot moves only by its motors and the wind (remove the constraint "
            "from <equality>)",
        )


def _check_tendons(model: mujoco.MjModel, robots: _Robots, found: Findings) -> None:
    for tendon, robot in robots.of_tendon.items():
        forces = {
            "stiffness": np.r_[model.tendon_stiffness[tendon], model.tendon_stiffnesspoly[tendon]],
            "damping": np.r_[model.tendon_damping[tendon], model.tendon_dampingpoly[tendon]],
            "frictionloss": model.tendon_frictionloss[tendon],
            "armature": model.tendon_armature[tendon],
            "limited": model.tendon_limited[tendon],
        }
        given = [name for name, values in forces.items() if np.any(values != 0)]
        if given:
            found.error(
                f"tendon '{_name(model, _OBJ.mjOBJ_TENDON, tendon)}'",
                f"has {', '.join(given)} and pulls on {robot}, a force eq. 1 does not model "
                f"(remove {', '.join(f'{g}=...' for g in given)}, or the tendon)",
            )


def _check_pairs(model: mujoco.MjModel, robots: _Robots, found: Findings) -> None:
    for pair in range(model.npair):
        touched = robots.owner(_OBJ.mjOBJ_GEOM, int(model.pair_geom1[pair])) or robots.owner(
            _OBJ.mjOBJ_GEOM, int(model.pair_geom2[pair])
        )
        if touched is not None:
            found.error(
                f"contact pair '{_name(model, _OBJ.mjOBJ_PAIR, pair)}'",
                f"makes {touched} collide physically; safety is measured by the harness, not "
                "simulated (remove the <pair> from <contact>)",
            )


def _check_flexes(model: mujoco.MjModel, robots: _Robots, found: Findings) -> None:
    for flex in range(model.nflex):
        touched = robots.owner(_OBJ.mjOBJ_FLEX, flex)
        if touched is not None:
            found.error(
                f"flex '{_name(model, _OBJ.mjOBJ_FLEX, flex)}'",
                f"has a vertex on {touched}: its elastic forces would move the robot (remove the "
                "flex, or keep it off the robots)",
            )


def _check_plugins(model: mujoco.MjModel, found: Findings) -> None:
    for plugin in range(model.nplugin):
        found.error(
            f"plugin '{_name(model, _OBJ.mjOBJ_PLUGIN, plugin)}'",
            "a plugin may apply any force, which the checker cannot see (remove the <plugin>)",
        )


def _transmission_targets(model: mujoco.MjModel, actuator: int) -> list[tuple[mujoco.mjtObj, int]]:
    kind = int(model.actuator_trntype[actuator])
    first, second = (int(i) for i in model.actuator_trnid[actuator])
    trn = mujoco.mjtTrn
    if kind in (trn.mjTRN_JOINT, trn.mjTRN_JOINTINPARENT):
        return [(_OBJ.mjOBJ_JOINT, first)]
    if kind == trn.mjTRN_TENDON:
        return [(_OBJ.mjOBJ_TENDON, first)]
    if kind == trn.mjTRN_BODY:
        return [(_OBJ.mjOBJ_BODY, first)]
    return [(_OBJ.mjOBJ_SITE, first), (_OBJ.mjOBJ_SITE, second)]  # site, slider-crank, SO3


_THROUGH = {
    _OBJ.mjOBJ_JOINT: "a joint",
    _OBJ.mjOBJ_TENDON: "a tendon",
    _OBJ.mjOBJ_BODY: "its body",
    _OBJ.mjOBJ_SITE: "a site",
}


def _check_actuators(model: mujoco.MjModel, robots: _Robots, found: Findings) -> None:
    """Only robots have actuators: any other one drives a robot unseen, or drives nothing the
    harness sets (a misnamed robot, never driven nor monitored).
    """
    own = {f"{robot}_u{axis}" for robot in robots.names.values() for axis in "xy"}
    driven: dict[int, list[str]] = {}  # non-robot world-child body -> its actuators
    for actuator in range(model.nu):
        name = _name(model, _OBJ.mjOBJ_ACTUATOR, actuator)
        if name in own:
            continue  # checked with its robot
        targets = _transmission_targets(model, actuator)
        touched = [(robots.owner(k, i), k) for k, i in targets if robots.owner(k, i)]
        if touched:
            robot, kind = touched[0]
            what = (
                f"a joint of {robot}"
                if kind == _OBJ.mjOBJ_JOINT
                else (f"{robot} through {_THROUGH[kind]}")
            )
            found.error(
                f"actuator '{name}'",
                f"drives {what}; only {robot}_ux and {robot}_uy may (remove it)",
            )
            continue
        body = _target_body(model, targets)
        if body is not None and body != 0:
            driven.setdefault(int(model.body_rootid[body]), []).append(name)
        else:
            found.error(
                f"actuator '{name}'",
                "is not a robot's motor; the harness sets only robot_k_ux and robot_k_uy, so it "
                "would never act (remove it)",
            )
    moving = {int(model.body_rootid[b]) for b in model.jnt_bodyid}
    for body in range(1, model.nbody):
        if body in robots.names or model.body_parentid[body] != 0:
            continue
        name = mujoco.mj_id2name(model, _OBJ.mjOBJ_BODY, body) or ""
        if body in driven or (body in moving and _lookalike(name)):
            robots.misnamed.add(_not_a_robot(name or f"#{body}", driven.get(body, []), found))


def _target_body(model: mujoco.MjModel, targets: list[tuple[mujoco.mjtObj, int]]) -> int | None:
    kind, index = targets[0]
    if index < 0:
        return None
    return {
        _OBJ.mjOBJ_JOINT: lambda: int(model.jnt_bodyid[index]),
        _OBJ.mjOBJ_BODY: lambda: index,
        _OBJ.mjOBJ_SITE: lambda: int(model.site_bodyid[index]),
    }.get(kind, lambda: None)()


def _lookalike(name: str) -> str | None:
    """``robot_k`` if ``name`` reads like a misspelt or mis-cased robot name, else ``None``.

    ``Robot_3``, ``robot-3``, ``robot3``, ``robt_3``, ``rbot_3`` do; ``robotic_arm``, ``rotor_1``,
    ``root`` do not.
    """
    lowered = name.lower()
    digits = re.findall(r"\d+", name)
    candidate = f"robot_{digits[-1]}" if digits else "robot_<k>"
    if re.match(r"^robot(?![a-z])", lowered):
        return candidate
    if digits and difflib.SequenceMatcher(None, lowered, candidate).ratio() >= _LOOKALIKE:
        return candidate
    return None


def _not_a_robot(name: str, actuators: list[str], found: Findings) -> str:
    candidate = _lookalike(name) or "robot_<k>"
    driven = f"is driven by {actuators} but " if actuators else "has joints like a robot but "
    found.error(
        f"body '{name}'",
        f"{driven}is not named robot_k, so the harness would neither drive nor monitor it "
        f"(rename it {candidate}, with joints {candidate}_x, {candidate}_y and motors "
        f"{candidate}_ux, {candidate}_uy; or remove its "
        f"{'actuators' if actuators else 'joints'})",
    )
    return candidate


def _check_goals(model: mujoco.MjModel, robots: _Robots, found: Findings) -> None:
    """A goal ``goal_k`` needs its robot ``robot_k`` (unless a misnamed body was reported as
    the one to rename ``robot_k``).
    """
    names = set(robots.names.values()) | robots.misnamed
    for site in range(model.nsite):
        name = mujoco.mj_id2name(model, _OBJ.mjOBJ_SITE, site) or ""
        match = _GOAL.match(name)
        if match and f"robot_{match.group(1)}" not in names:
            robot = f"robot_{match.group(1)}"
            found.error(
                f"site '{name}'",
                f"is a goal without its robot: there is no body '{robot}' (add the robot, or "
                "rename or remove the site)",
            )


def probe_dynamics(
    model: mujoco.MjModel,
    robots: list[RobotHandles],
    gains: np.ndarray,
    bounds: np.ndarray,
    found: Findings,
) -> None:
    """Each robot's acceleration must be ``B u`` (eq. 1) at test states away from the start.

    The robots are moved off their starts, set moving and given inputs inside their bounds, on
    a copy of the model with contacts off (colliding geoms are only warned about); anything else
    that accelerates a robot (a spring, a constraint, a delay, a medium, ...) shows as a
    difference. One line per robot.
    """
    probe = copy.deepcopy(model)
    probe.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    data = mujoco.MjData(probe)
    n = len(robots)
    offsets = np.stack([np.linspace(3.7, -2.9, n), np.linspace(-1.3, 2.3, n)], axis=1)
    velocities = np.stack([np.linspace(1.1, -0.7, n), np.linspace(-0.9, 0.6, n)], axis=1)
    shares = np.stack([np.linspace(0.6, -0.8, n), np.linspace(-0.4, 0.7, n)], axis=1)
    for k, robot in enumerate(robots):
        data.qpos[list(robot.qpos)] = offsets[k]
        data.qvel[list(robot.dof)] = velocities[k]
        data.ctrl[list(robot.actuators)] = shares[k] * bounds[k]
    mujoco.mj_forward(probe, data)
    for k, robot in enumerate(robots):
        expected = gains[k] * shares[k] * bounds[k]
        actual = data.qacc[list(robot.dof)]
        if not np.all(np.abs(actual - expected) <= _PROBE_TOLERANCE * (1 + np.abs(expected))):
            found.error(
                robot.name,
                f"something other than its motors accelerates it: moved by "
                f"{np.round(offsets[k], 2).tolist()} m at {np.round(velocities[k], 2).tolist()} "
                f"m/s with u = {np.round(shares[k] * bounds[k], 3).tolist()}, MuJoCo gives "
                f"{np.round(actual, 6).tolist()} m/s^2 where eq. 1 gives B u = "
                f"{np.round(expected, 6).tolist()} (remove the extra physics acting on it; see "
                "models/README.md)",
            )

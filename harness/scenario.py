"""Scenarios: MJCF files that describe a team problem (see ``models/README.md``).

Conventions, read by *name*:

* robot ``k``: ``<body name="robot_k">`` at its start, a direct child of ``<worldbody>``, slide
  joints ``robot_k_x`` / ``robot_k_y`` (world axes x, y), ``<motor>`` actuators ``robot_k_ux`` /
  ``robot_k_uy`` on them with a symmetric ``ctrlrange="-U_M U_M"``;
  ``B_s = gear / (mass + armature)``;
* goal ``k``: ``<site name="goal_k" pos="x y 0"/>`` in the worldbody;
* parameters: ``<custom>`` numerics ``mtepp_*`` (:data:`NUMERICS`; defaults: the paper's
  section V) and the test environment's wind ``<text name="mtepp_wind" data="constant:2,2"/>``.

:func:`check_scenario` lists every problem of a file; :func:`load_scenario` returns a
:class:`Scenario` or raises :class:`ScenarioError` with those problems.

MuJoCo's own errors (markup, unknown attributes, repeated names, zero masses) become findings, and
so do its warnings (it would otherwise print them and write ``MUJOCO_LOG.TXT``). MuJoCo accepts
``nan`` and ``inf`` in any number silently; the checker rejects them before MuJoCo sees the file.
A bug in the checker itself is not turned into a finding: it raises.
"""

from __future__ import annotations

import difflib
import math
import re
import threading
import warnings
import xml.parsers.expat
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from harness.disturbance import DisturbanceError, parse_disturbance
from mtepp.problem import ProblemError, TeamProblem

__all__ = [
    "NUMERICS",
    "TEXTS",
    "Finding",
    "RobotHandles",
    "Scenario",
    "ScenarioError",
    "check_scenario",
    "load_scenario",
]

# name -> (allowed value counts, default); 0 means "2 * n_robots", -1 "n_robots".
NUMERICS: dict[str, tuple[tuple[int, ...], tuple[float, ...]]] = {
    "mtepp_rho": ((1,), (1.0,)),
    "mtepp_beta": ((1,), (1.0,)),
    "mtepp_safety_distance": ((1,), (30.0,)),
    "mtepp_repulsor_kappa": ((2,), (0.95, 0.2)),
    "mtepp_repulsor_delta": ((1,), (1.0,)),
    "mtepp_energy_weight": ((1, 2, 0), (1.0,)),
    "mtepp_robot_radius": ((1, -1), (0.0,)),
}
TEXTS = ("mtepp_wind",)
_WARNING_HANDLER_LOCK = threading.Lock()
_FARTHEST = 1e9  # metres; MuJoCo calls |qpos| > 1e10 unstable
_ROBOT = re.compile(r"^robot_([A-Za-z0-9]+)$")
_POSITIVE = ("mtepp_rho", "mtepp_beta", "mtepp_safety_distance", "mtepp_repulsor_delta",
             "mtepp_energy_weight")
# attributes that hold names or paths, never numbers (a joint may be called "inf")
_NAME_ATTRIBUTES = frozenset({
    "name", "class", "childclass", "file", "model", "prefix", "joint", "joint1", "joint2",
    "site", "body", "body1", "body2", "geom", "geom1", "geom2", "tendon", "target", "mesh",
    "material", "texture", "hfield", "actuator", "objname", "refname", "content_type",
})


class ScenarioError(ValueError):
    """A scenario file has errors; ``findings`` lists them all."""

    def __init__(self, path: Path, findings: list[Finding]) -> None:
        self.path = path
        self.findings = findings
        errors = [f for f in findings if f.severity == "error"]
        lines = "\n".join(f"  {f}" for f in errors)
        super().__init__(f"scenario '{path}' has {len(errors)} error(s):\n{lines}")


@dataclass(frozen=True)
class Finding:
    """One problem of a scenario: ``severity`` is ``"error"`` or ``"warning"``."""

    severity: str
    element: str
    message: str

    def __str__(self) -> str:
        return f"{self.severity}: {self.element}: {self.message}"


@dataclass(frozen=True)
class RobotHandles:
    """Where robot ``name`` lives in the compiled model (indices, not names)."""

    name: str
    body: int
    qpos: tuple[int, int]
    dof: tuple[int, int]
    actuators: tuple[int, int]
    mass: float


@dataclass(frozen=True, eq=False)
class Scenario:
    """A checked scenario: the MuJoCo model, the robots in it and the team problem."""

    path: Path
    name: str
    model: mujoco.MjModel
    robots: tuple[RobotHandles, ...]
    problem: TeamProblem
    wind: str | None
    findings: tuple[Finding, ...]

    @property
    def warnings(self) -> tuple[Finding, ...]:
        return tuple(f for f in self.findings if f.severity == "warning")

    def source_text(self) -> str:
        """The scenario file's text (for logs)."""
        return self.path.read_text()


def load_scenario(path: str | Path) -> Scenario:
    """Load and check a scenario; raise :class:`ScenarioError` listing every error."""
    findings, scenario = _check(Path(path))
    if scenario is None:
        raise ScenarioError(Path(path), findings)
    return scenario


def check_scenario(path: str | Path) -> list[Finding]:
    """Every problem of a scenario file (errors and warnings); empty when all is well."""
    return _check(Path(path))[0]


class _Findings(list):
    def error(self, element: str, message: str) -> None:
        self.append(Finding("error", element, message))

    def warning(self, element: str, message: str) -> None:
        self.append(Finding("warning", element, message))

    @property
    def has_errors(self) -> bool:
        return any(f.severity == "error" for f in self)

    @property
    def n_errors(self) -> int:
        return sum(f.severity == "error" for f in self)


def _check(path: Path) -> tuple[list[Finding], Scenario | None]:
    found = _Findings()
    if not path.is_file():
        found.error(str(path), "no such file (give the path of an MJCF .xml scenario)")
        return found, None
    elements = _read_markup(path, found)
    if found.has_errors:
        return found, None
    _check_finite(elements, found)
    if found.has_errors:
        return found, None
    with _mujoco_warnings() as warned:
        try:
            spec = mujoco.MjSpec.from_file(str(path))
            model = spec.compile()
        except (ValueError, mujoco.FatalError, mujoco.UnexpectedError) as exc:
            message = " ".join(str(exc).split())
            found.error("mujoco", f"MuJoCo cannot load the model: {message}")
            return found, None
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
    for message in dict.fromkeys(" ".join(m.split()) for m in warned):
        found.warning("mujoco", f"MuJoCo warns: {message}")
    _check_options(model, found)
    raw = _read_parameters(spec, found)
    table = _read_robots(spec, model, data, found)
    if found.has_errors:
        return found, None
    robots = table.robots
    parameters = _resolve_parameters(raw, len(robots), found)
    if found.has_errors:
        return found, None
    try:
        problem = TeamProblem(
            starts=table.starts,
            goals=table.goals,
            input_bound=table.bounds,
            input_gain=table.gains,
            rho=parameters["mtepp_rho"][0],
            beta=parameters["mtepp_beta"][0],
            energy_weight=_energy_weight(parameters["mtepp_energy_weight"]),
            safety_distance=parameters["mtepp_safety_distance"][0],
            repulsor_kappa=tuple(parameters["mtepp_repulsor_kappa"]),
            repulsor_delta=parameters["mtepp_repulsor_delta"][0],
            robot_radius=_per_robot(parameters["mtepp_robot_radius"]),
            robot_names=tuple(r.name for r in robots),
        )
    except ProblemError as exc:  # a gap in the checks above; still the user's file
        found.error("custom", f"{exc} (set the mtepp_* numerics in <custom>)")
        return found, None
    _check_geometry(problem, found)
    if found.has_errors:
        return found, None
    name = model.names[: model.names.index(b"\0")].decode() if model.names else path.stem
    scenario = Scenario(
        path=path, name=name or path.stem, model=model, robots=tuple(robots),
        problem=problem, wind=raw["wind"], findings=tuple(found),
    )
    return found, scenario


@contextmanager
def _mujoco_warnings() -> Iterator[list[str]]:
    """Collect MuJoCo's warnings instead of printing them and writing ``MUJOCO_LOG.TXT``.

    MuJoCo's warning handler and Python's warning filters are process-wide: a lock keeps two
    threads checking scenarios from restoring each other's handlers out of order.
    """
    messages: list[str] = []
    with _WARNING_HANDLER_LOCK:
        previous = mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(messages.append)
        try:
            with warnings.catch_warnings(record=True) as caught:  # MjSpec.compile's own
                warnings.simplefilter("always")
                yield messages
            messages += [str(w.message) for w in caught]
        finally:
            mujoco.set_mju_user_warning(previous)


# ---------------------------------------------------------------------------------------------
# markup: well-formed XML, <mujoco> root, includes inside the folder, finite numbers


@dataclass(frozen=True)
class _Element:
    file: str
    line: int
    tag: str
    attributes: dict[str, str]

    def label(self) -> str:
        name = self.attributes.get("name")
        named = f' name="{name}"' if name is not None else ""
        return f"<{self.tag}{named}> ({self.file} line {self.line})"


def _parse_elements(path: Path, label: str, found: _Findings) -> list[_Element] | None:
    elements: list[_Element] = []
    parser = xml.parsers.expat.ParserCreate()

    def start(tag: str, attributes: dict[str, str]) -> None:
        elements.append(_Element(label, parser.CurrentLineNumber, tag, attributes))

    parser.StartElementHandler = start
    try:
        parser.Parse(path.read_bytes(), True)
    except xml.parsers.expat.ExpatError as exc:
        reason = xml.parsers.expat.ErrorString(exc.code)
        found.error(
            "xml",
            f"unparsable XML in {label} at line {exc.lineno}, column {exc.offset + 1}: {reason} "
            "(fix the markup there)",
        )
        return None
    except OSError as exc:
        found.error("xml", f"cannot read {label}: {exc}")
        return None
    return elements


def _read_markup(path: Path, found: _Findings) -> list[_Element]:
    """Every element of the scenario and of the files it includes (recursively)."""
    elements = _parse_elements(path, path.name, found)
    if elements is None:
        return []
    if not elements or elements[0].tag != "mujoco":
        tag = elements[0].tag if elements else "(none)"
        found.error("xml", f"the root element is <{tag}>, expected <mujoco> (an MJCF file)")
        return []
    folder = path.resolve().parent
    everything, pending, seen = list(elements), list(elements), {path.resolve()}
    while pending:
        element = pending.pop(0)
        if element.tag != "include":
            continue
        target = element.attributes.get("file")
        if target is None:
            found.error(element.label(), '<include> without a file attribute (add file="...")')
            continue
        resolved = (folder / target).resolve()  # MuJoCo resolves every include from this folder
        where = f"include '{target}' ({element.file} line {element.line})"
        if not resolved.is_relative_to(folder):
            found.error(
                where,
                f"leaves the scenario's folder {folder} (keep included files beside the "
                "scenario, or in a folder below it)",
            )
        elif not resolved.is_file():
            found.error(where, f"no such file {resolved} (paths are relative to {folder})")
        elif resolved not in seen:  # a repeated include is MuJoCo's to report
            seen.add(resolved)
            included = _parse_elements(resolved, str(resolved.relative_to(folder)), found)
            everything += included or []
            pending += included or []
    return everything


def _check_finite(elements: list[_Element], found: _Findings) -> None:
    """MuJoCo reads ``nan``, ``inf`` and ``infinity`` without an error: reject them here."""
    for element in elements:
        if element.tag == "text":
            continue
        for attribute, value in element.attributes.items():
            if attribute in _NAME_ATTRIBUTES:
                continue
            for token in value.split():
                try:
                    number = float(token)
                except ValueError:
                    continue
                if not math.isfinite(number):
                    found.error(
                        element.label(),
                        f'{attribute}="{value}" holds the non-finite number {token!r}; MuJoCo '
                        "would accept it silently and the simulation would be meaningless "
                        "(write a finite number)",
                    )
                    break


# ---------------------------------------------------------------------------------------------
# options and parameters


def _check_options(model: mujoco.MjModel, found: _Findings) -> None:
    timestep = float(model.opt.timestep)
    if not timestep > 0:
        found.error("option", f'timestep must be positive; got {timestep:g} (timestep="0.01")')
    if model.opt.integrator != mujoco.mjtIntegrator.mjINT_RK4:
        found.warning(
            "option",
            "integrator is not RK4: the wind coupling and cost integrals are exact to O(dt) only "
            '(add <option integrator="RK4"/>)',
        )
    if np.any(model.opt.gravity[:2] != 0):
        found.warning(
            "option",
            f"gravity {model.opt.gravity.tolist()} pushes the robots in the plane, a force eq. 1 "
            'does not model (gravity="0 0 0")',
        )


def _read_parameters(spec: mujoco.MjSpec, found: _Findings) -> dict:
    """The ``mtepp_*`` numerics as given (counts and ranges are checked later) and the wind."""
    values: dict = {}
    known = list(NUMERICS) + list(TEXTS)

    def unknown(kind: str, name: str) -> None:
        close = difflib.get_close_matches(name, known, n=1, cutoff=0.75)
        if name.startswith("mtepp") or close:
            hint = f"did you mean '{close[0]}'?" if close else f"known: {', '.join(known)}"
            found.error(f"{kind} '{name}'", f"unknown mtepp parameter ({hint})")

    for numeric in spec.numerics:
        name = numeric.name
        if name in TEXTS:
            found.error(f"numeric '{name}'", f'must be a <text name="{name}" data="..."/>')
        elif name not in NUMERICS:
            unknown("numeric", name)
        else:
            values[name] = [float(x) for x in numeric.data]
    values["wind"] = None
    for text in spec.texts:
        name = text.name
        if name in NUMERICS:
            found.error(f"text '{name}'", f'must be a <numeric name="{name}" data="..."/>')
        elif name not in TEXTS:
            unknown("text", name)
        else:
            try:
                parse_disturbance(text.data)
            except DisturbanceError as exc:
                found.error(f"text '{name}'", str(exc))
            values["wind"] = text.data
    return values


def _count_label(count: int, n_robots: int) -> str:
    return {0: f"2*N = {2 * n_robots}", -1: f"N = {n_robots}"}.get(count, str(count))


def _resolve_parameters(raw: dict, n_robots: int, found: _Findings) -> dict[str, list[float]]:
    """Defaults filled in; counts and ranges checked now that ``N`` is known."""
    values = {name: list(default) for name, (_, default) in NUMERICS.items()}
    for name, (counts, _) in NUMERICS.items():
        if name not in raw:
            continue
        data = raw[name]
        element = f"numeric '{name}'"
        allowed = [{0: 2 * n_robots, -1: n_robots}.get(c, c) for c in counts]
        if len(data) not in allowed:
            labels = " or ".join(_count_label(c, n_robots) for c in counts)
            found.error(
                element,
                f"expects {labels} value(s); got {len(data)} (set data=\"...\" accordingly)",
            )
            continue
        if name in _POSITIVE and not all(x > 0 for x in data):
            found.error(element, f"values must be positive; got {data}")
            continue
        if name == "mtepp_robot_radius" and not all(x >= 0 for x in data):
            found.error(element, f"radii must be >= 0 (0: point masses); got {data}")
            continue
        if name == "mtepp_repulsor_kappa" and not 0 < data[1] < data[0] < 1:
            found.error(
                element,
                f"needs 0 < kappa_2 < kappa_1 < 1 (eqs. 9-10); got kappa_1 = {data[0]:g}, "
                f'kappa_2 = {data[1]:g} (the paper uses data="0.95 0.2")',
            )
            continue
        values[name] = data
    return values


def _energy_weight(data: list[float]) -> np.ndarray | float:
    if len(data) == 1:
        return data[0]
    if len(data) == 2:
        return np.asarray(data)
    return np.asarray(data).reshape(-1, 2)


def _per_robot(data: list[float]) -> np.ndarray | float:
    return data[0] if len(data) == 1 else np.asarray(data)


# ---------------------------------------------------------------------------------------------
# robots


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


# ---------------------------------------------------------------------------------------------
# geometry


def _check_geometry(problem: TeamProblem, found: _Findings) -> None:
    """Starts must keep r_s; goals should be well separated (the paper assumes >> r_s)."""
    names = problem.robot_names
    radius = problem.robot_radius
    what = "surfaces" if np.any(radius > 0) else "centres"
    for i, j in problem.pairs:
        gap = math.dist(problem.starts[i], problem.starts[j]) - radius[i] - radius[j]
        if not gap >= problem.safety_distance:
            found.error(
                f"{names[i]}, {names[j]}",
                f"start {gap:.2f} m apart ({what}), closer than the safety distance "
                f"{problem.safety_distance:g} m (move a start or lower mtepp_safety_distance)",
            )
        gap = math.dist(problem.goals[i], problem.goals[j]) - radius[i] - radius[j]
        if not gap >= 2 * problem.safety_distance:
            found.warning(
                f"goal of {names[i]}, goal of {names[j]}",
                f"{gap:.2f} m apart ({what}), closer than 2 r_s = "
                f"{2 * problem.safety_distance:g} m (the paper assumes well-separated goals; "
                "robots may not be able to rest at both)",
            )

"""Scenarios: MJCF files that describe a team problem (see ``models/README.md``).

Conventions, read by *name*:

* robot ``k``: ``<body name="robot_k">`` at its start, slide joints ``robot_k_x`` / ``robot_k_y``
  (axes x, y), ``<motor>`` actuators ``robot_k_ux`` / ``robot_k_uy`` on them with a symmetric
  ``ctrlrange="-U_M U_M"``; ``B_s = gear / (mass + armature)``;
* goal ``k``: ``<site name="goal_k" pos="x y 0"/>``;
* parameters: ``<custom>`` numerics ``mtepp_*`` (defaults: the paper's section V) and the
  test environment's wind ``<text name="mtepp_wind" data="constant:2,2"/>``.

:func:`check_scenario` lists every problem of a file; :func:`load_scenario` returns a
:class:`Scenario` or raises :class:`ScenarioError` with those problems.
"""

from __future__ import annotations

import difflib
import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from harness.disturbance import DisturbanceError, parse_disturbance
from mtepp.problem import ProblemError, TeamProblem

__all__ = [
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
_ROBOT = re.compile(r"^robot_([A-Za-z0-9]+)$")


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


def _check(path: Path) -> tuple[list[Finding], Scenario | None]:
    found = _Findings()
    if not path.is_file():
        found.error(str(path), "no such file (give the path of an MJCF .xml scenario)")
        return found, None
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        found.error("xml", f"unparsable XML: {exc} (fix the markup at that line and column)")
        return found, None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        found.error("xml", f"cannot read the file: {exc}")
        return found, None
    if root.tag != "mujoco":
        found.error("xml", f"the root element is <{root.tag}>, expected <mujoco> (an MJCF file)")
        return found, None
    _check_includes(path, root, found)
    if found.has_errors:
        return found, None
    try:
        spec = mujoco.MjSpec.from_file(str(path))
        model = spec.compile()
    except Exception as exc:  # MuJoCo reports parse and compile errors as ValueError
        message = " ".join(str(exc).split())
        found.error("mujoco", f"MuJoCo cannot load the model: {message}")
        return found, None
    parameters = _read_parameters(spec, found)
    table = _read_robots(spec, model, found)
    if found.has_errors:
        return found, None
    robots = table.robots
    wind = parameters["wind"]
    try:
        problem = TeamProblem(
            starts=table.starts,
            goals=table.goals,
            input_bound=table.bounds,
            input_gain=table.gains,
            rho=parameters["mtepp_rho"][0],
            beta=parameters["mtepp_beta"][0],
            energy_weight=_energy_weight(parameters["mtepp_energy_weight"], len(robots)),
            safety_distance=parameters["mtepp_safety_distance"][0],
            repulsor_kappa=tuple(parameters["mtepp_repulsor_kappa"]),
            repulsor_delta=parameters["mtepp_repulsor_delta"][0],
            robot_radius=_per_robot(parameters["mtepp_robot_radius"], len(robots)),
            robot_names=tuple(r.name for r in robots),
        )
    except ProblemError as exc:
        found.error("custom", f"{exc} (set the mtepp_* numerics in <custom>)")
        return found, None
    _check_geometry(problem, found)
    if model.opt.integrator != mujoco.mjtIntegrator.mjINT_RK4:
        found.warning(
            "option",
            "integrator is not RK4: the wind coupling and cost integrals are exact to O(dt) only "
            '(add <option integrator="RK4"/>)',
        )
    if found.has_errors:
        return found, None
    name = model.names[: model.names.index(b"\0")].decode() if model.names else path.stem
    scenario = Scenario(
        path=path, name=name or path.stem, model=model, robots=tuple(robots),
        problem=problem, wind=wind, findings=tuple(found),
    )
    return found, scenario


def _check_includes(path: Path, root: ET.Element, found: _Findings) -> None:
    folder = path.resolve().parent
    for element in root.iter("include"):
        target = element.get("file")
        if target is None:
            found.error("include", "<include> without a file attribute (add file=\"...\")")
            continue
        resolved = (folder / target).resolve()
        if not resolved.is_relative_to(folder):
            found.error(
                f"include '{target}'",
                f"leaves the scenario's folder {folder} (keep included files beside the scenario)",
            )
        elif not resolved.is_file():
            found.error(f"include '{target}'", f"no such file {resolved}")


def _read_parameters(spec: mujoco.MjSpec, found: _Findings) -> dict:
    values: dict = {name: list(default) for name, (_, default) in NUMERICS.items()}
    known = list(NUMERICS) + list(TEXTS)
    for numeric in spec.numerics:
        name = numeric.name
        if name not in NUMERICS:
            close = difflib.get_close_matches(name, known, n=1, cutoff=0.75)
            if name.startswith("mtepp") or close:
                hint = f"did you mean '{close[0]}'?" if close else f"known: {', '.join(known)}"
                found.error(f"numeric '{name}'", f"unknown mtepp parameter ({hint})")
            continue
        data = [float(x) for x in numeric.data]
        counts, _ = NUMERICS[name]
        if not all(math.isfinite(x) for x in data):
            found.error(f"numeric '{name}'", f"values must be finite numbers; got {data}")
            continue
        if len(data) not in counts and not (0 in counts or -1 in counts):
            labels = {0: "2*N", -1: "N"}
            found.error(
                f"numeric '{name}'",
                f"expects {' or '.join(labels.get(c, str(c)) for c in counts)} value(s); "
                f"got {len(data)} (set data=\"...\" accordingly)",
            )
            continue
        values[name] = data
    values["wind"] = None
    for text in spec.texts:
        if text.name in TEXTS:
            try:
                parse_disturbance(text.data)
            except DisturbanceError as exc:
                found.error(f"text '{text.name}'", str(exc))
            values["wind"] = text.data
        else:
            close = difflib.get_close_matches(text.name, known, n=1, cutoff=0.75)
            if text.name.startswith("mtepp") or close:
                hint = f"did you mean '{close[0]}'?" if close else f"known: {', '.join(TEXTS)}"
                found.error(f"text '{text.name}'", f"unknown mtepp parameter ({hint})")
    return values


def _energy_weight(data: list[float], n_robots: int) -> np.ndarray | float:
    if len(data) == 1:
        return data[0]
    if len(data) == 2:
        return np.asarray(data)
    return np.asarray(data).reshape(-1, 2)


def _per_robot(data: list[float], n_robots: int) -> np.ndarray | float:
    return data[0] if len(data) == 1 else np.asarray(data)


def _robot_key(name: str) -> tuple[int, object]:
    suffix = _ROBOT.match(name).group(1)
    return (0, int(suffix)) if suffix.isdigit() else (1, suffix)


@dataclass
class _RobotTable:
    robots: list[RobotHandles]
    starts: np.ndarray
    goals: np.ndarray
    bounds: np.ndarray
    gains: np.ndarray


def _read_robots(spec: mujoco.MjSpec, model: mujoco.MjModel, found: _Findings) -> _RobotTable:
    names = sorted((b.name for b in spec.bodies if _ROBOT.match(b.name or "")), key=_robot_key)
    table = _RobotTable([], np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2)))
    if not names:
        found.error(
            "worldbody", "no robots: add bodies named robot_1, robot_2, ... (see models/README.md)"
        )
        return table
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    starts, goals, bounds, gains = [], [], [], []
    for name in names:
        suffix = name[len("robot_"):]
        read = _read_robot(model, data, name, suffix, found)
        goal_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"goal_{suffix}")
        if goal_id < 0:
            found.error(
                name,
                f"has no goal site 'goal_{suffix}' "
                f'(add <site name="goal_{suffix}" pos="x y 0"/> to the worldbody)',
            )
        if read is None or goal_id < 0:
            continue
        robot, bound, gain = read
        table.robots.append(robot)
        starts.append(data.xpos[robot.body][:2].copy())
        goals.append(data.site_xpos[goal_id][:2].copy())
        bounds.append(bound)
        gains.append(gain)
    if table.robots:
        table.starts, table.goals = np.array(starts), np.array(goals)
        table.bounds, table.gains = np.array(bounds), np.array(gains)
        if not np.all(np.isfinite(np.concatenate([table.starts, table.goals]))):
            found.error("worldbody", "robot or goal positions are not finite numbers")
    return table


def _read_robot(
    model: mujoco.MjModel, data: mujoco.MjData, name: str, suffix: str, found: _Findings
) -> tuple[RobotHandles, list[float], list[float]] | None:
    """Joints, actuators, bound and gain of one robot, or ``None`` after recording errors."""
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    errors_before = len([f for f in found if f.severity == "error"])
    joints = []
    for axis_index, axis in enumerate("xy"):
        joint_name = f"{name}_{axis}"
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint_name)
        expected_axis = np.eye(3)[axis_index]
        if joint < 0:
            found.error(
                name,
                f"has no joint '{joint_name}' (add <joint name=\"{joint_name}\" type=\"slide\" "
                f'axis="{" ".join(str(int(v)) for v in expected_axis)}"/> to the body)',
            )
        elif model.jnt_bodyid[joint] != body:
            found.error(f"joint '{joint_name}'", f"is not in body '{name}' (move it there)")
        elif model.jnt_type[joint] != mujoco.mjtJoint.mjJNT_SLIDE:
            found.error(f"joint '{joint_name}'", 'must be type="slide" (robots are planar point masses)')
        elif not np.allclose(model.jnt_axis[joint], expected_axis):
            found.error(
                f"joint '{joint_name}'",
                f"axis is {model.jnt_axis[joint].tolist()}, expected the world {axis} axis "
                f'(axis="{" ".join(str(int(v)) for v in expected_axis)}")',
            )
        joints.append(joint)
    extra = [
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        for j in range(model.njnt)
        if model.jnt_bodyid[j] == body and j not in joints
    ]
    if extra:
        found.error(name, f"has extra joints {extra} (a robot has exactly the two slide joints)")
    if model.body_parentid[body] != 0:
        found.error(name, "must be a direct child of <worldbody> (robots are not nested)")
    actuators, bounds, gains = [], [], []
    for joint, axis in zip(joints, "xy"):
        actuator_name = f"{name}_u{axis}"
        actuator = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, actuator_name)
        element = f"actuator '{actuator_name}'"
        if actuator < 0:
            found.error(
                name,
                f"has no actuator '{actuator_name}' (add <motor name=\"{actuator_name}\" "
                f'joint="{name}_{axis}" ctrlrange="-1 1"/> to <actuator>)',
            )
            continue
        actuators.append(actuator)
        if joint < 0:
            continue
        if (
            model.actuator_trntype[actuator] != mujoco.mjtTrn.mjTRN_JOINT
            or model.actuator_trnid[actuator, 0] != joint
        ):
            found.error(element, f"must act on joint '{name}_{axis}' (set joint=\"{name}_{axis}\")")
            continue
        if (
            model.actuator_dyntype[actuator] != mujoco.mjtDyn.mjDYN_NONE
            or model.actuator_biastype[actuator] != mujoco.mjtBias.mjBIAS_NONE
            or model.actuator_gaintype[actuator] != mujoco.mjtGain.mjGAIN_FIXED
            or model.actuator_gainprm[actuator, 0] != 1
        ):
            found.error(element, "must be a plain <motor> (force = gear * ctrl)")
            continue
        low, high = model.actuator_ctrlrange[actuator]
        if not model.actuator_ctrllimited[actuator] or high <= 0:
            found.error(element, 'has no ctrlrange; the input bound is ctrlrange="-U_M U_M"')
            continue
        if not np.isclose(low, -high):
            found.error(
                element,
                f'ctrlrange "{low:g} {high:g}" is not symmetric (use ctrlrange="-{high:g} {high:g}")',
            )
            continue
        gear = model.actuator_gear[actuator, 0]
        if not gear > 0:
            found.error(element, f"gear must be positive; got {gear:g}")
            continue
        inertia = _mass_matrix(model, data)[model.jnt_dofadr[joint], model.jnt_dofadr[joint]]
        bounds.append(float(high))
        gains.append(float(gear / inertia))
    if model.jnt_dofadr[joints].min(initial=0) >= 0 and any(
        model.dof_damping[model.jnt_dofadr[j]] != 0 for j in joints if j >= 0
    ):
        found.warning(name, "joint damping is not zero: it adds drag that eq. 1 does not model")
    for geom in range(model.ngeom):
        if model.geom_bodyid[geom] == body and (model.geom_contype[geom] or model.geom_conaffinity[geom]):
            found.warning(
                name,
                'geoms collide physically; safety is measured, not simulated (contype="0" '
                'conaffinity="0")',
            )
            break
    errors_after = len([f for f in found if f.severity == "error"])
    if errors_after > errors_before:
        return None
    handles = RobotHandles(
        name=name,
        body=body,
        qpos=tuple(int(model.jnt_qposadr[j]) for j in joints),
        dof=tuple(int(model.jnt_dofadr[j]) for j in joints),
        actuators=tuple(actuators),
        mass=float(model.body_mass[body]),
    )
    return handles, bounds, gains


def _mass_matrix(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """The dense joint-space inertia (mass plus armature on the diagonal), ``(nv, nv)``."""
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    return full


def _check_geometry(problem: TeamProblem, found: _Findings) -> None:
    """Starts must keep r_s; goals should be well separated (the paper assumes >> r_s)."""
    names = problem.robot_names
    radius = problem.robot_radius
    for i, j in problem.pairs:
        gap = np.linalg.norm(problem.starts[i] - problem.starts[j]) - radius[i] - radius[j]
        if gap < problem.safety_distance:
            found.error(
                f"{names[i]}, {names[j]}",
                f"start {gap:.2f} m apart, closer than the safety distance "
                f"{problem.safety_distance:g} m (move a start or lower mtepp_safety_distance)",
            )
        gap = np.linalg.norm(problem.goals[i] - problem.goals[j]) - radius[i] - radius[j]
        if gap < 2 * problem.safety_distance:
            found.warning(
                f"goal of {names[i]}, goal of {names[j]}",
                f"{gap:.2f} m apart, closer than 2 r_s = {2 * problem.safety_distance:g} m "
                "(the paper assumes well-separated goals)",
            )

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

The checker's stages live beside this module: :mod:`harness.scenario.findings` (what it
reports), :mod:`harness.scenario.markup` (UTF-8 XML, includes and model files, size, finite
numbers), :mod:`harness.scenario.parameters` (options, ``mtepp_*`` parameters and their ranges,
the control period), :mod:`harness.scenario.robots` (robots and goals) and
:mod:`harness.scenario.physics` (MuJoCo physics that would move a robot unreported, misnamed
robots, orphan goals, and a probe that each robot's acceleration is ``B u``); this module
compiles the model, runs them, checks the geometry and builds the
:class:`~mtepp.problem.TeamProblem`. :func:`check_control_period` checks another controller's
period against a loaded scenario.
"""

from __future__ import annotations

import math
import threading
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from harness.scenario.findings import Finding, Findings, ScenarioError
from harness.scenario.markup import check_finite, read_markup
from harness.scenario.obstacles import GeomShape, check_clearance, read_geometry
from harness.scenario.parameters import (
    CONTROL_PERIOD,
    NUMERICS,
    RANGES,
    TEXTS,
    check_options,
    control_period_problem,
    read_energy_weight,
    read_parameters,
    read_per_robot,
    resolve_parameters,
)
from harness.scenario.physics import check_physics, probe_dynamics
from harness.scenario.robots import RobotHandles, read_robots
from mtepp.problem import ProblemError, TeamProblem

__all__ = [
    "CONTROL_PERIOD",
    "NUMERICS",
    "RANGES",
    "TEXTS",
    "Finding",
    "GeomShape",
    "RobotHandles",
    "Scenario",
    "ScenarioError",
    "check_control_period",
    "check_scenario",
    "load_scenario",
]

_WARNING_HANDLER_LOCK = threading.Lock()


@dataclass(frozen=True, eq=False)
class Scenario:
    """A checked scenario: the MuJoCo model, the robots in it and the team problem.

    ``obstacles`` are the static obstacle geoms (their cross-sections are
    ``problem.obstacles``); ``robot_shapes`` holds each robot's shape geom, ``None`` for a
    robot that is a disc of ``problem.robot_radius`` (see :mod:`harness.scenario.obstacles`).
    """

    path: Path
    name: str
    model: mujoco.MjModel
    robots: tuple[RobotHandles, ...]
    problem: TeamProblem
    wind: str | None
    findings: tuple[Finding, ...]
    obstacles: tuple[GeomShape, ...] = ()
    robot_shapes: tuple[GeomShape | None, ...] = ()

    @property
    def warnings(self) -> tuple[Finding, ...]:
        """The checker's warnings about the file (it loaded)."""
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


def _check(path: Path) -> tuple[list[Finding], Scenario | None]:
    found = Findings()
    if not path.is_file():
        what = (
            "no such file"
            if not path.exists()
            else "is a folder, not a file"
            if path.is_dir()
            else "is not a regular file"
        )
        found.error(str(path), f"{what} (give the path of an MJCF .xml scenario)")
        return found, None
    elements = read_markup(path, found)
    if found.has_errors:
        return found, None
    check_finite(elements, found)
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
        try:
            data = mujoco.MjData(model)
            mujoco.mj_forward(model, data)
        except (ValueError, mujoco.FatalError, mujoco.UnexpectedError) as exc:
            message = " ".join(str(exc).split())
            found.error("mujoco", f"MuJoCo cannot simulate the model: {message}")
            return found, None
    for message in dict.fromkeys(" ".join(m.split()) for m in warned):
        found.warning("mujoco", f"MuJoCo warns: {message}")
    check_options(model, found)
    raw = read_parameters(spec, found)
    table = read_robots(model, data, found)
    check_physics(model, found)
    if found.has_errors:
        return found, None
    robots = table.robots
    probe_dynamics(model, robots, table.gains, table.bounds, found)
    if found.has_errors:
        return found, None
    parameters = resolve_parameters(raw, len(robots), found)
    if found.has_errors:
        return found, None
    radius = np.broadcast_to(
        np.asarray(read_per_robot(parameters["mtepp_robot_radius"]), dtype=float), (len(robots),)
    ).copy()
    obstacles, shapes = read_geometry(model, data, robots, radius, found)
    if found.has_errors:
        return found, None
    for k, shape in enumerate(shapes):  # controllers see a shaped robot as its bounding disc
        if shape is not None:
            radius[k] = math.hypot(*shape.offset) + shape.planar.bounding_radius
    try:
        problem = TeamProblem(
            starts=table.starts,
            goals=table.goals,
            input_bound=table.bounds,
            input_gain=table.gains,
            rho=parameters["mtepp_rho"][0],
            beta=parameters["mtepp_beta"][0],
            energy_weight=read_energy_weight(parameters["mtepp_energy_weight"]),
            safety_distance=parameters["mtepp_safety_distance"][0],
            repulsor_kappa=tuple(parameters["mtepp_repulsor_kappa"]),
            repulsor_delta=parameters["mtepp_repulsor_delta"][0],
            robot_radius=radius,
            robot_names=tuple(r.name for r in robots),
            obstacles=tuple(obstacle.planar for obstacle in obstacles),
        )
    except ProblemError as exc:  # a gap in the checks above; still the user's file
        found.error("custom", f"{exc} (set the mtepp_* numerics in <custom>)")
        return found, None
    _check_repulsor(problem, found)
    _check_geometry(problem, found)
    check_clearance(
        problem.robot_names,
        problem.starts,
        problem.goals,
        np.where([shape is None for shape in shapes], problem.robot_radius, 0.0),
        shapes,
        obstacles,
        problem.safety_distance,
        found,
    )
    if found.has_errors:
        return found, None
    name = model.names[: model.names.index(b"\0")].decode() if model.names else path.stem
    scenario = Scenario(
        path=path,
        name=name or path.stem,
        model=model,
        robots=tuple(robots),
        problem=problem,
        wind=raw["wind"],
        findings=tuple(found),
        obstacles=obstacles,
        robot_shapes=shapes,
    )
    return found, scenario


def check_control_period(scenario: Scenario, control_period: float, controller: str) -> None:
    """Raise :class:`ScenarioError` unless ``control_period`` is a whole number of the
    scenario's physics steps (the runner holds each input for one period).

    :func:`load_scenario` checks the default controller's period, :data:`CONTROL_PERIOD`;
    ``mtepp run`` checks the chosen controller's with this.
    """
    problem = control_period_problem(
        float(scenario.model.opt.timestep), control_period, f"the {controller}"
    )
    if problem:
        raise ScenarioError(scenario.path, [Finding("error", "option", problem)])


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
# geometry


def _check_repulsor(problem: TeamProblem, found: Findings) -> None:
    """The repulsor's ``c`` and ``sigma`` (eq. 10) must be usable numbers: kappa values too
    close together (or a huge Delta / r_s) make ``c`` vanish and ``sigma`` underflow to 0.
    """
    c, sigma = problem.repulsor_shape
    ratio = sigma / problem.safety_distance
    if not (math.isfinite(c) and c > 0 and math.isfinite(ratio) and 1e-3 <= ratio <= 1e3):
        found.error(
            "custom",
            f"mtepp_repulsor_kappa {problem.repulsor_kappa}, mtepp_repulsor_delta "
            f"{problem.repulsor_delta:g} and mtepp_safety_distance {problem.safety_distance:g} "
            f"give a repulsor with c = {c:.3g}, sigma = {sigma:.3g} m (eq. 10), which the cost "
            "cannot use (move kappa_1 and kappa_2 apart, e.g. the paper's 0.95 0.2, or bring "
            "Delta closer to r_s)",
        )


def _check_geometry(problem: TeamProblem, found: Findings) -> None:
    """Starts must keep r_s; goals should be well separated (the paper assumes >> r_s)."""
    names = problem.robot_names
    radius = problem.robot_radius
    what = "surfaces" if np.any(radius > 0) else "centres"
    pairs = problem.pairs
    rim = radius[pairs[:, 0]] + radius[pairs[:, 1]]

    def gaps(points: np.ndarray) -> np.ndarray:
        return np.hypot(*(points[pairs[:, 0]] - points[pairs[:, 1]]).T) - rim

    slack = 1 + 1e-9  # numpy and math.dist may round differently: re-checked below
    start_gaps, goal_gaps = gaps(problem.starts), gaps(problem.goals)
    close = ~(start_gaps >= slack * problem.safety_distance) | ~(
        goal_gaps >= slack * 2 * problem.safety_distance
    )
    for index in np.flatnonzero(close):  # the pairs that may have a finding, in pair order
        i, j = pairs[index]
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

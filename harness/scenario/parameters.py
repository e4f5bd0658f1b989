"""Scenario options and parameters: ``<option>`` and the ``mtepp_*`` ``<custom>`` elements.

:data:`NUMERICS` are the ``<numeric>`` parameters of the team problem (defaults: the paper's
section V) and :data:`TEXTS` the ``<text>`` ones (the test environment's wind). Their values are
read as given, then checked against the number of robots ``N`` once the robots are known, and
against :data:`RANGES` (finite numbers far outside them overflow the costs to ``inf``/``nan``).

The physics timestep must divide :data:`CONTROL_PERIOD`, the control period of the default
controller (and of every shipped one); :func:`control_period_problem` checks any other period.
"""

from __future__ import annotations

import difflib

import mujoco
import numpy as np

from harness.scenario.findings import Findings
from harness.wind import DisturbanceError, parse_disturbance
from mtepp.irl.config import IRLConfig

__all__ = [
    "CONTROL_PERIOD",
    "NUMERICS",
    "RANGES",
    "TEXTS",
    "check_options",
    "control_period_problem",
    "read_energy_weight",
    "read_parameters",
    "read_per_robot",
    "resolve_parameters",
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
_POSITIVE = (
    "mtepp_rho",
    "mtepp_beta",
    "mtepp_safety_distance",
    "mtepp_repulsor_delta",
    "mtepp_energy_weight",
)

RANGES: dict[str, tuple[float, float]] = {
    "mtepp_rho": (1e-6, 1e6),
    "mtepp_beta": (1e-6, 1e6),
    "mtepp_safety_distance": (1e-3, 1e6),
    "mtepp_repulsor_delta": (1e-3, 1e6),
    "mtepp_energy_weight": (1e-6, 1e6),
    "mtepp_robot_radius": (0.0, 1e6),
    "input_bound": (1e-6, 1e6),
    "input_gain": (1e-6, 1e6),
    "timestep": (1e-4, 0.05),
}
"""Allowed ``(low, high)`` of each number, inclusive: the ``mtepp_*`` numerics (``kappa`` has
its own rule, ``0 < kappa_2 < kappa_1 < 1``), the input bound ``U_M`` (ctrlrange), the input
gain ``B = gear / (mass + armature)`` and the physics timestep (s)."""

CONTROL_PERIOD = IRLConfig().control_period
"""The default controller's control period, s (every shipped controller uses it)."""
_STEP_TOLERANCE = 1e-6


def check_options(model: mujoco.MjModel, found: Findings) -> None:
    """Check the ``<option>`` values a valid scenario needs (timestep, integrator, flags)."""
    timestep = float(model.opt.timestep)
    low, high = RANGES["timestep"]
    if not timestep > 0:
        found.error("option", f'timestep must be positive; got {timestep:g} (timestep="0.01")')
    elif not low <= timestep <= high:
        found.error(
            "option",
            f"timestep {timestep:g} s is outside the allowed range [{low:g}, {high:g}] s "
            '(timestep="0.01")',
        )
    else:
        problem = control_period_problem(timestep, CONTROL_PERIOD, "the default (irl)")
        if problem:
            found.error("option", problem)
    if model.opt.integrator != mujoco.mjtIntegrator.mjINT_RK4:
        found.warning(
            "option",
            "integrator is not RK4: the wind coupling and cost integrals are exact to O(dt) only "
            '(add <option integrator="RK4"/>)',
        )
    if np.any(model.opt.gravity[:2] != 0):
        found.error(
            "option",
            f"gravity {model.opt.gravity.tolist()} pushes the robots in the plane, a force eq. 1 "
            'does not model and the report does not show (gravity="0 0 0")',
        )


def control_period_problem(timestep: float, period: float, controller: str) -> str | None:
    """Why ``period`` is not a whole number of physics steps of ``timestep``, or ``None``.

    The runner holds each input for one control period, so a period must be ``k >= 1`` steps.
    """
    ratio = period / timestep
    steps = round(ratio)
    if steps >= 1 and abs(ratio - steps) <= _STEP_TOLERANCE:
        return None
    return (
        f"timestep {timestep:g} s does not divide the control period {period:g} s of "
        f"{controller} controller ({ratio:.4g} steps per period; a period must be a whole "
        f'number of physics steps): use a divisor of it, e.g. timestep="{period / 5:g}"'
    )


def read_parameters(spec: mujoco.MjSpec, found: Findings) -> dict:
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


def _in_range(name: str, data: list[float], element: str, found: Findings) -> bool:
    low, high = RANGES[name]
    outside = [x for x in data if not low <= x <= high]
    if outside:
        found.error(
            element,
            f"value {outside[0]:g} is outside the allowed range [{low:g}, {high:g}] "
            "(larger or smaller numbers overflow the costs; rescale the units)",
        )
    return not outside


def _count_label(count: int, n_robots: int) -> str:
    return {0: f"2*N = {2 * n_robots}", -1: f"N = {n_robots}"}.get(count, str(count))


def resolve_parameters(raw: dict, n_robots: int, found: Findings) -> dict[str, list[float]]:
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
                f'expects {labels} value(s); got {len(data)} (set data="..." accordingly)',
            )
            continue
        if name in _POSITIVE and not all(x > 0 for x in data):
            found.error(element, f"values must be positive; got {data}")
            continue
        if name == "mtepp_robot_radius" and not all(x >= 0 for x in data):
            found.error(element, f"radii must be >= 0 (0: point masses); got {data}")
            continue
        if name in RANGES and not _in_range(name, data, element, found):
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


def read_energy_weight(data: list[float]) -> np.ndarray | float:
    """The energy weight ``P``: one number for every input, or one per input."""
    if len(data) == 1:
        return data[0]
    if len(data) == 2:
        return np.asarray(data)
    return np.asarray(data).reshape(-1, 2)


def read_per_robot(data: list[float]) -> np.ndarray | float:
    """A per-robot numeric: one number for every robot, or one per robot."""
    return data[0] if len(data) == 1 else np.asarray(data)

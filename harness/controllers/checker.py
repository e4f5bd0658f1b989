"""A checker every controller should pass, in the manner of Gymnasium's environment checker.

:func:`check_controller` builds a controller twice from its factory and runs it on a scenario
through the harness's own runner, then checks the contract of :class:`mtepp.interface.Controller`:

===========================  ====================================================================
check                        holds when
===========================  ====================================================================
``interface``                ``name`` is a non-empty string; ``reset``, ``act``, ``summary`` are
                             callable; ``control_period`` a positive number of seconds
``reset``                    ``reset(problem, rng=...)`` runs and returns an
                             :class:`mtepp.interface.EpisodeSetup` with a
                             :class:`mtepp.cost.RunningCost`
``period``                   ``control_period`` is a whole number of the scenario's physics steps
``inputs``                   every ``act`` returns ``(n_robots, 2)`` finite inputs within
                             ``|u| <= U_M`` (the runner refuses anything else)
``determinism``              the same seed gives the same inputs, period by period
``summary``                  ``summary()`` is a :class:`mtepp.interface.ControllerReport` whose
                             ``to_dict()`` ``json.dumps`` writes as it is
===========================  ====================================================================

A failed check raises :class:`ControllerCheckError` naming the check, what was found and the fix.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from harness.runner import ControllerError, RunSettings, run_episode
from harness.scenario import Scenario, ScenarioError, check_control_period
from mtepp.cost import RunningCost
from mtepp.interface import Controller, ControllerReport, EpisodeSetup

__all__ = ["CHECKS", "CheckReport", "ControllerCheckError", "check_controller"]

CHECKS = ("interface", "reset", "period", "inputs", "determinism", "summary")
"""The checks of :func:`check_controller`, in the order they run."""


class ControllerCheckError(ValueError):
    """A controller broke its contract: the message names the check and the fix."""

    def __init__(self, check: str, message: str) -> None:
        super().__init__(f"controller check '{check}' failed: {message}")
        self.check = check


@dataclass(frozen=True)
class CheckReport:
    """A controller that passed every check.

    Attributes
    ----------
    name : str
    control_period : float
    periods : int
        Control periods each of the two runs took.
    max_abs_u : float
        Largest input component it applied.
    """

    name: str
    control_period: float
    periods: int
    max_abs_u: float


def _interface(controller: object) -> None:
    name = getattr(controller, "name", None)
    if not (isinstance(name, str) and name):
        raise ControllerCheckError(
            "interface", f"name must be a non-empty string; got {name!r} (e.g. name = 'mpc')"
        )
    for method in ("reset", "act", "summary"):
        if not callable(getattr(controller, method, None)):
            raise ControllerCheckError(
                "interface", f"'{name}' has no callable {method}() (see mtepp.interface.Controller)"
            )
    period = getattr(controller, "control_period", None)
    if not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0):
        raise ControllerCheckError(
            "interface",
            f"'{name}'.control_period must be a positive number of seconds; got {period!r}",
        )


def _summary(controller: Controller) -> None:
    report = controller.summary()
    if not isinstance(report, ControllerReport):
        raise ControllerCheckError(
            "summary",
            f"'{controller.name}'.summary() returned a {type(report).__name__}, not a "
            "mtepp.interface.ControllerReport(mode=..., details={...})",
        )
    try:
        json.dumps(report.to_dict())
    except (TypeError, ValueError) as exc:
        raise ControllerCheckError(
            "summary",
            f"'{controller.name}'.summary() is not JSON ({exc}); use str, int, float, bool, None, "
            "lists and dicts (convert numpy values with float() / .tolist())",
        ) from None


def _run(controller: Controller, scenario: Scenario, seed: int, duration: float):
    try:
        return run_episode(scenario, controller, settings=RunSettings(duration=duration), rng=seed)
    except ControllerError as exc:
        check = "summary" if "summary()" in str(exc) else "inputs"
        raise ControllerCheckError(check, str(exc)) from None


def check_controller(
    factory: Callable[[], Controller],
    scenario: Scenario,
    *,
    seed: int = 0,
    duration: float = 3.0,
) -> CheckReport:
    """Check a controller's contract on ``scenario`` (module table).

    Parameters
    ----------
    factory : callable
        Returns a fresh controller each call (e.g. ``lambda: make_controller("pd")``).
    scenario : Scenario
        Where to run it; its file's own wind applies.
    seed : int
        The seed of both runs.
    duration : float
        Simulated seconds of each run.

    Returns
    -------
    CheckReport

    Raises
    ------
    ControllerCheckError
        The first check that fails.
    """
    first = factory()
    _interface(first)
    probe = factory()
    try:
        setup = probe.reset(scenario.problem, rng=np.random.default_rng(seed))
    except Exception as exc:  # the controller's own code: report it as its check
        raise ControllerCheckError(
            "reset", f"'{first.name}'.reset(problem, rng=...) raised {type(exc).__name__}: {exc}"
        ) from exc
    if not isinstance(setup, EpisodeSetup) or not isinstance(setup.running_cost, RunningCost):
        raise ControllerCheckError(
            "reset",
            f"'{first.name}'.reset() returned a {type(setup).__name__}, not a "
            "mtepp.interface.EpisodeSetup(control_period=..., running_cost=RunningCost(...)) "
            "(the harness integrates that cost)",
        )
    _summary(probe)  # a report is due from reset on, before any period
    try:
        check_control_period(scenario, float(setup.control_period), first.name)
    except ScenarioError as exc:
        raise ControllerCheckError("period", str(exc.findings[0])) from None
    result = _run(first, scenario, seed, duration)
    again = _run(factory(), scenario, seed, duration)
    inputs, repeated = result.trajectory.inputs, again.trajectory.inputs
    if inputs.shape != repeated.shape or not np.array_equal(inputs, repeated):
        same_shape = inputs.shape == repeated.shape
        differs = np.flatnonzero(np.any(inputs != repeated, axis=(1, 2))) if same_shape else [0]
        period = int(differs[0])
        raise ControllerCheckError(
            "determinism",
            f"'{first.name}' gave other inputs for the same seed from period {period} "
            f"(t = {period * float(first.control_period):.2f} s); draw randomness only from the "
            "rng given to reset",
        )
    _summary(first)
    return CheckReport(
        name=first.name,
        control_period=float(first.control_period),
        periods=int(inputs.shape[0]),
        max_abs_u=float(np.max(np.abs(inputs), initial=0.0)),
    )

"""Scenarios: MJCF files read, checked and turned into a :class:`mtepp.problem.TeamProblem`.

The public API of :mod:`harness.scenario.loader`, re-exported.
"""

from harness.scenario.loader import (
    CONTROL_PERIOD,
    NUMERICS,
    RANGES,
    TEXTS,
    Finding,
    RobotHandles,
    Scenario,
    ScenarioError,
    check_control_period,
    check_scenario,
    load_scenario,
)

__all__ = [
    "CONTROL_PERIOD",
    "NUMERICS",
    "RANGES",
    "TEXTS",
    "Finding",
    "RobotHandles",
    "Scenario",
    "ScenarioError",
    "check_control_period",
    "check_scenario",
    "load_scenario",
]

"""The controllers ``mtepp run --controller NAME`` knows, built by name."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from mtepp.interface import Controller

__all__ = ["CONTROLLERS", "ControllerOptions", "UnknownControllerError", "make_controller"]


class UnknownControllerError(ValueError):
    """No controller of that name."""


@dataclass(frozen=True)
class ControllerOptions:
    """Options the CLI passes through to controllers that take them.

    Attributes
    ----------
    episodes : int or None
        Learn over this many simulated episodes before the run (episodic mode); ``None`` learns
        online during the run.
    safety_filter : bool
        Wrap the controller's inputs in the explicit, reported safety filter (``irl`` only).
    time_cost : {"per-robot", "team"} or None
        The time term the learner optimises (``irl`` only; default per-robot for a team).
    """

    episodes: int | None = None
    safety_filter: bool = False
    time_cost: str | None = None


def _pd(options: ControllerOptions) -> Controller:
    _refuse_learner_options("pd", options)
    from mtepp.pd import PDController

    return PDController()


def _irl(options: ControllerOptions) -> Controller:
    from mtepp.team import SafetyFilter, TeamConfig, TeamIRLController

    team = TeamConfig(
        time_accounting=options.time_cost or "per-robot",
        safety_filter=SafetyFilter() if options.safety_filter else None,
    )
    return TeamIRLController(episodes=options.episodes, team=team)


def _orca(options: ControllerOptions) -> Controller:
    _refuse_learner_options("orca", options)
    from harness.baselines.orca import ORCAController  # needs the optional extra "peers"

    return ORCAController()


def _cbf(options: ControllerOptions) -> Controller:
    _refuse_learner_options("cbf", options)
    from harness.baselines.cbf import CBFController  # needs the optional extra "peers"

    return CBFController()


CONTROLLERS: dict[str, Callable[[ControllerOptions], Controller]] = {
    "pd": _pd,
    "irl": _irl,
    "orca": _orca,
    "cbf": _cbf,
}


def make_controller(name: str, options: ControllerOptions | None = None) -> Controller:
    """Build controller ``name`` (one of :data:`CONTROLLERS`)."""
    if name not in CONTROLLERS:
        raise UnknownControllerError(
            f"unknown controller {name!r} (known: {', '.join(sorted(CONTROLLERS))})"
        )
    return CONTROLLERS[name](options or ControllerOptions())


def _refuse_learner_options(name: str, options: ControllerOptions) -> None:
    """Controllers that do not learn take none of the learner's options."""
    for flag, value in (
        ("--episodes", options.episodes),
        ("--safety-filter", options.safety_filter or None),
        ("--time-cost", options.time_cost),
    ):
        if value is not None:
            raise UnknownControllerError(
                f"{flag} applies to the learning controller only, not to '{name}' "
                "(use --controller irl)"
            )

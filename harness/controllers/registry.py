"""The controllers ``mtepp run --controller NAME`` knows, built by name or by factory.

``NAME`` is one of three forms, the same everywhere (``mtepp run``, ``mtepp montecarlo``, the
``mtepp_suite`` fixture):

* a built-in name (:data:`CONTROLLERS`: ``irl``, ``pd``, ``orca``, ``cbf``);
* a name an installed package registers in the entry-point group ``mtepp.controllers``
  (:data:`ENTRY_POINT_GROUP`), e.g. in its ``pyproject.toml``::

      [project.entry-points."mtepp.controllers"]
      mpc = "my_package.controllers:make_mpc"

* ``package.module:factory``, a callable importable from ``sys.path`` (e.g. through
  ``PYTHONPATH``).

A factory takes one :class:`ControllerOptions` and returns a controller
(:class:`mtepp.interface.Controller`); :func:`harness.controllers.checker.check_controller`
checks one.
``mtepp run`` and ``mtepp montecarlo`` resolve both forms through :func:`make_controller`, so a
suite's ``reproduce`` command replays a custom controller too.

Importing this module is cheap (no learner, no MuJoCo): the command line lists the names in its
help without loading any controller.
"""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from mtepp.interface import Controller

__all__ = [
    "CONTROLLERS",
    "CONTROLLER_ATTRIBUTES",
    "ENTRY_POINT_GROUP",
    "ControllerOptions",
    "UnknownControllerError",
    "controller_name",
    "make_controller",
]


class UnknownControllerError(ValueError):
    """No controller of that name, or its ``package.module:factory`` cannot build one."""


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
    stop_barrier : bool
        Keep room to brake should a neighbour stop dead where it is
        (:mod:`mtepp.irl.stop_barrier`; ``irl`` only).
    time_cost : {"per-robot", "team"} or None
        The time term the learner optimises (``irl`` only; default per-robot for a team).
    """

    episodes: int | None = None
    safety_filter: bool = False
    time_cost: str | None = None
    stop_barrier: bool = False


def _pd(options: ControllerOptions) -> Controller:
    _refuse_learner_options("pd", options)
    from mtepp.pd import PDController

    return PDController()


def _irl(options: ControllerOptions) -> Controller:
    from mtepp.irl.team import SafetyFilter, StopBarrier, TeamConfig, TeamIRLController

    team = TeamConfig(
        time_accounting=options.time_cost or "per-robot",
        safety_filter=SafetyFilter() if options.safety_filter else None,
        stop_barrier=StopBarrier() if options.stop_barrier else None,
    )
    return TeamIRLController(episodes=options.episodes, team=team)


def _orca(options: ControllerOptions) -> Controller:
    _refuse_learner_options("orca", options)
    from harness.controllers.orca import ORCAController  # needs the optional extra "peers"

    return ORCAController()


def _cbf(options: ControllerOptions) -> Controller:
    _refuse_learner_options("cbf", options)
    from harness.controllers.cbf import CBFController  # needs the optional extra "peers"

    return CBFController()


CONTROLLERS: dict[str, Callable[[ControllerOptions], Controller]] = {
    "pd": _pd,
    "irl": _irl,
    "orca": _orca,
    "cbf": _cbf,
}

CONTROLLER_ATTRIBUTES = ("name", "control_period", "reset", "act", "summary")
"""What the runner uses of a controller before ``reset`` (``running_cost`` is set by ``reset``);
a factory's result must have them all."""


ENTRY_POINT_GROUP = "mtepp.controllers"
"""The entry-point group in which installed packages register controller factories by name."""


def _registered() -> dict[str, object]:
    """Entry points of :data:`ENTRY_POINT_GROUP` by name (read from metadata; nothing imported)."""
    from importlib.metadata import entry_points

    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def _known() -> str:
    return ", ".join(sorted(CONTROLLERS) + sorted(set(_registered()) - set(CONTROLLERS)))


def _split_factory(name: str) -> tuple[str, str]:
    """``"package.module:factory"`` as ``(module, attribute)``, or an error saying the form."""
    module_name, _, attribute = name.partition(":")
    dotted_ok = all(part.isidentifier() for part in module_name.split("."))
    if not (module_name and dotted_ok and attribute.isidentifier()):
        raise UnknownControllerError(
            f"--controller {name!r}: expected a registered name ({_known()}) or "
            "'package.module:factory' (e.g. 'my_controllers:make')"
        )
    return module_name, attribute


def controller_name(text: str) -> str:
    """Argparse ``type=`` for ``--controller``: a registered name or ``module:factory``.

    Only the form is checked here (nothing is imported); :func:`make_controller` imports the
    factory when the controller is built.
    """
    if ":" in text:
        try:
            _split_factory(text)
        except UnknownControllerError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    elif text not in CONTROLLERS and text not in _registered():
        raise argparse.ArgumentTypeError(
            f"unknown controller {text!r} (known: {_known()}; or 'package.module:factory')"
        )
    return text


def _factory(name: str) -> Callable[[ControllerOptions], Controller]:
    if ":" not in name:  # an installed package's entry point
        entry = _registered()[name]
        try:
            return entry.load()
        except Exception as exc:  # the package's code: one line naming it
            raise UnknownControllerError(
                f"--controller {name!r}: cannot load {entry.value!r} registered by an installed "
                f"package in {ENTRY_POINT_GROUP!r} ({type(exc).__name__}: {exc})"
            ) from None
    module_name, attribute = _split_factory(name)
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise UnknownControllerError(
            f"--controller {name!r}: cannot import module {module_name!r} ({exc}); put its "
            "folder on PYTHONPATH or install it"
        ) from None
    factory = getattr(module, attribute, None)
    if factory is None:
        raise UnknownControllerError(
            f"--controller {name!r}: module {module_name!r} ({module.__file__}) has no "
            f"{attribute!r}"
        )
    if not callable(factory):
        raise UnknownControllerError(
            f"--controller {name!r}: {attribute!r} is a {type(factory).__name__}, not a callable "
            "taking ControllerOptions"
        )
    return factory


def make_controller(name: str, options: ControllerOptions | None = None) -> Controller:
    """Build controller ``name``: built in (:data:`CONTROLLERS`), registered by an installed
    package (:data:`ENTRY_POINT_GROUP`), or ``"package.module:factory"``.

    Parameters
    ----------
    name : str
        A registered name, or a factory importable from ``sys.path``; the factory is called with
        ``options`` (importable in every worker process of a suite, so users can plug in their
        own).
    options : ControllerOptions or None

    Returns
    -------
    Controller

    Raises
    ------
    UnknownControllerError
        An unknown name; a factory that cannot be imported, is not callable, raises, or returns
        something without :data:`CONTROLLER_ATTRIBUTES`.
    """
    options = options or ControllerOptions()
    if name in CONTROLLERS:
        return CONTROLLERS[name](options)
    if ":" not in name and name not in _registered():
        raise UnknownControllerError(
            f"unknown controller {name!r} (known: {_known()}; or 'package.module:factory')"
        )
    factory = _factory(name)
    try:
        controller = factory(options)
    except Exception as exc:  # the user's code: one line naming it, not a traceback
        raise UnknownControllerError(
            f"--controller {name!r}: the factory raised {type(exc).__name__}: {exc}"
        ) from exc
    missing = [a for a in CONTROLLER_ATTRIBUTES if not hasattr(controller, a)]
    if missing:
        raise UnknownControllerError(
            f"--controller {name!r}: the factory returned a {type(controller).__name__} without "
            f"{', '.join(missing)} (a controller has {', '.join(CONTROLLER_ATTRIBUTES)}; see "
            "mtepp.interface.Controller)"
        )
    return controller


def _refuse_learner_options(name: str, options: ControllerOptions) -> None:
    """Controllers that do not learn take none of the learner's options."""
    for flag, value in (
        ("--episodes", options.episodes),
        ("--safety-filter", options.safety_filter or None),
        ("--time-cost", options.time_cost),
        ("--stop-barrier", options.stop_barrier or None),
    ):
        if value is not None:
            raise UnknownControllerError(
                f"{flag} applies to the learning controller only, not to '{name}' "
                "(use --controller irl)"
            )

"""Monte Carlo suite configuration: what a suite is (:mod:`harness.suite`).

:class:`SuiteConfig` describes a suite and validates it; its :meth:`~SuiteConfig.identity` is
what ``suite.json`` stores, so that a rerun resumes only the same suite. :class:`SuiteError` is
raised when a suite cannot start or resume. The suite's controller is built by
:func:`harness.controllers.make_controller` (a registered name or ``"package.module:factory"``),
the same resolver as ``mtepp run``'s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from harness.controllers import ControllerOptions
from harness.faults import parse_faults
from harness.wind import parse_disturbance
from harness.world import COUPLINGS

__all__ = [
    "DEFAULT_BATCH",
    "DEFAULT_CONTROLLER",
    "SUITE_FORMAT",
    "SuiteConfig",
    "SuiteError",
    "check_batch",
]

SUITE_FORMAT = 1

DEFAULT_CONTROLLER = "irl"
"""The controller of a suite when none is named (``mtepp montecarlo``, the pytest fixture)."""


DEFAULT_BATCH = 32
"""Runs stepped together in lockstep by one worker (``mtepp montecarlo --batch``): a batch's
records are the runs' records alone, so this changes the throughput only
(``bench/montecarlo.py`` measures it)."""


class SuiteError(ValueError):
    """A suite cannot start or resume (bad argument, unwritable folder, different suite)."""


def check_batch(batch: object) -> int:
    """``batch`` as the number of runs per lockstep batch, or a :class:`SuiteError`."""
    if isinstance(batch, bool) or not isinstance(batch, (int, np.integer)) or batch < 1:
        raise SuiteError(
            f"--batch must be a whole number >= 1 (runs stepped together); got {batch!r} "
            "(e.g. --batch 8; 1 runs each run alone)"
        )
    return int(batch)


@dataclass(frozen=True)
class SuiteConfig:
    """What a suite is; everything except ``runs`` must match to resume a folder.

    Attributes
    ----------
    scenario : str
        Path of the MJCF scenario.
    runs : int
        Number of runs, >= 1 (a rerun with a larger ``runs`` extends the suite).
    disturbance : str
        Disturbance spec, e.g. ``"random-constant:max_speed=2"``, drawn once per run.
    coupling : {"current", "force"}
    controller : str
        A registered controller name (``"pd"``, ``"irl"``) or ``"package.module:factory"``, a
        callable taking :class:`~harness.controllers.ControllerOptions`; default
        :data:`DEFAULT_CONTROLLER` (``"irl"``).
    seed : int
        Suite seed, >= 0; run ``k`` uses :func:`~harness.suite.runs.run_seed` ``(seed, k)``.
    duration : float
        Simulated seconds per run.
    episodes : int or None
        Episodic learning over this many simulated episodes (``None``: online / no learning).
    safety_filter : bool
        Passed to the controller (:class:`~harness.controllers.ControllerOptions`).
    stop_barrier : bool
        Passed to the controller, like ``safety_filter``.
    learn_disturbance : str or None
        Wind of the one learning session of an episodic suite (default: the scenario's
        ``mtepp_wind``, else ``none``).
    faults : tuple of str
        Fault specs (:mod:`harness.faults`), drawn per run from its seed like the disturbance;
        none by default.
    """

    scenario: str
    runs: int
    disturbance: str
    coupling: str = "current"
    controller: str = DEFAULT_CONTROLLER
    seed: int = 0
    duration: float = 80.0
    episodes: int | None = None
    safety_filter: bool = False
    learn_disturbance: str | None = None
    stop_barrier: bool = False
    faults: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if isinstance(self.runs, bool) or not isinstance(self.runs, (int, np.integer)):
            raise SuiteError(f"runs must be a whole number >= 1; got {self.runs!r}")
        if self.runs < 1:
            raise SuiteError(f"--runs must be at least 1; got {self.runs} (e.g. --runs 50)")
        if not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise SuiteError(f"--seed must be a whole number >= 0; got {self.seed!r}")
        if self.coupling not in COUPLINGS:
            raise SuiteError(
                f"--coupling must be one of {', '.join(COUPLINGS)}; got {self.coupling!r}"
            )
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise SuiteError(
                f"--duration must be a positive number of seconds; got {self.duration}"
            )
        if self.episodes is not None and self.episodes < 1:
            raise SuiteError(f"--episodes must be at least 1; got {self.episodes}")
        parse_disturbance(self.disturbance)  # DisturbanceError names the problem
        if self.learn_disturbance is not None:
            parse_disturbance(self.learn_disturbance)
        if isinstance(self.faults, str) or not all(isinstance(f, str) for f in self.faults):
            raise SuiteError(
                f"faults must be a sequence of fault specs (text); got {self.faults!r} "
                "(e.g. faults=('latency:2',))"
            )
        object.__setattr__(self, "faults", tuple(self.faults))
        parse_faults(self.faults)  # FaultError names the problem

    @property
    def options(self) -> ControllerOptions:
        """The options the suite's controller is built with."""
        return ControllerOptions(
            episodes=self.episodes,
            safety_filter=self.safety_filter,
            stop_barrier=self.stop_barrier,
        )

    def identity(
        self, scenario_sha256: str, scenario_files: Mapping[str, str] | None = None
    ) -> dict[str, object]:
        """The suite's identity as stored in ``suite.json`` (``runs`` excluded).

        ``scenario_sha256`` identifies the whole model
        (:attr:`~harness.suite.source.ScenarioSource.sha256`), ``scenario_files`` is the
        SHA-256 of each included or asset file, to say which one changed.
        """
        identity: dict[str, object] = {
            "format": SUITE_FORMAT,
            "scenario": self.scenario,
            "scenario_sha256": scenario_sha256,
            "scenario_files": dict(scenario_files or {}),
            "disturbance": parse_disturbance(self.disturbance).canonical,
            "coupling": self.coupling,
            "controller": self.controller,
            "seed": int(self.seed),
            "duration": float(self.duration),
            "episodes": self.episodes,
            "safety_filter": self.safety_filter,
            "learn_disturbance": (
                None
                if self.learn_disturbance is None
                else parse_disturbance(self.learn_disturbance).canonical
            ),
        }
        if self.faults:  # a suite without faults keeps the identity it always had
            identity["faults"] = [spec.canonical for spec in parse_faults(self.faults)]
        if self.stop_barrier:  # and so does one without the stop barrier
            identity["stop_barrier"] = True
        return identity

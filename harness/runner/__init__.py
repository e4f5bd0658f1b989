"""Episodes: a controller drives a scenario's robots through the world, everything measured.

:func:`run_episode` is the one way to run a controller; the CLI, the benchmarks and the Monte
Carlo suites call it. Per physics step it applies the wind, integrates the running costs,
updates the safety monitor and the arrival test; per control period it hands the controller
an :class:`~mtepp.interface.Observation` and takes its inputs.

The package: :mod:`harness.runner.records` (settings, trajectory, samples, result),
:mod:`harness.runner.stepping` (the contract's checks, the period stepper, the simulator for
episodic learners), :mod:`harness.runner.episode` (:func:`run_episode` and the per-run state it
drives, :class:`EpisodeRun`) and :mod:`harness.runner.batch` (:func:`run_batch`: several runs in
lockstep, each with the result it has alone).
"""

from harness.runner.batch import BatchError, run_batch
from harness.runner.episode import EpisodeRun, run_episode
from harness.runner.records import (
    ARRIVAL_RADIUS,
    ARRIVAL_SPEED,
    SETTLE_RADIUS,
    EpisodeResult,
    PeriodSample,
    RunSettings,
    Trajectory,
)
from harness.runner.stepping import ControllerError, HarnessSimulator, PeriodStepper

__all__ = [
    "ARRIVAL_RADIUS",
    "ARRIVAL_SPEED",
    "SETTLE_RADIUS",
    "BatchError",
    "ControllerError",
    "EpisodeResult",
    "EpisodeRun",
    "HarnessSimulator",
    "PeriodSample",
    "PeriodStepper",
    "RunSettings",
    "Trajectory",
    "run_batch",
    "run_episode",
]

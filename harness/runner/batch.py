"""Lockstep batches: several runs of one scenario stepped together, period by period.

:func:`run_batch` runs ``B`` runs (the same scenario, each its own controller, seed, wind and
faults) in lockstep: every control period, the controllers of the runs still going act, then
every run's world advances one period and is measured. Each run is an
:class:`~harness.runner.episode.EpisodeRun`, the same per-run state :func:`run_episode` drives,
so a run's result is the one it has alone (to the bit; only ``wall_time_s`` differs).

The controllers act in one of two ways:

* **batched**: when every controller is of one class that offers ``act_batch`` (a static
  method ``batch(controllers) -> group or None``; the group's ``act(members, observations)``
  returns the inputs of the runs ``members`` for their ``observations``), one call acts for
  every run of the batch (:class:`mtepp.irl.controller.IRLController` does, for the settings
  it can batch exactly);
* **one by one** otherwise: each run's own controller is called in turn (every controller
  works).

A run whose world or controller raises leaves the batch (its result is the exception) and the
others go on; a run with fewer control periods (a shorter duration) leaves it when done.
"""

from __future__ import annotations

import time as wallclock
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from harness.faults import FaultSpec
from harness.runner.episode import EpisodeRun
from harness.runner.records import EpisodeResult, RunSettings
from harness.scenario import Scenario
from harness.wind import DisturbanceSpec
from mtepp.interface import Controller, Observation

__all__ = ["BatchError", "BatchGroup", "batch_group", "run_batch"]


class BatchError(ValueError):
    """The runs of a batch do not fit together (different lengths of arguments)."""


class BatchGroup(Protocol):
    """What a controller class's ``batch(controllers)`` returns: one object acting for all."""

    def act(self, members: Sequence[int], observations: Sequence[Observation]) -> list[np.ndarray]:
        """Inputs ``(n_robots, 2)`` of the runs ``members`` (indices into the controllers the
        group was made from), for their ``observations``, in that order.
        """
        ...


def batch_group(controllers: Sequence[Controller]) -> BatchGroup | None:
    """The controllers' one batched actor, or ``None`` (each is then called alone): a group
    only when every controller is of one class whose ``batch`` accepts them.
    """
    if not controllers:
        return None
    kind = type(controllers[0])
    make = getattr(kind, "batch", None)
    if make is None or any(type(c) is not kind for c in controllers):
        return None
    return make(list(controllers))


def run_batch(
    scenario: Scenario,
    controllers: Sequence[Controller],
    *,
    disturbances: Sequence[DisturbanceSpec | str | None],
    faults: Sequence[Sequence[FaultSpec | str]] | None = None,
    settings: RunSettings | Sequence[RunSettings] | None = None,
    rngs: Sequence[int | np.random.Generator | None],
    episodic: bool = False,
    batched: bool = True,
) -> list[EpisodeResult | Exception]:
    """Run ``len(controllers)`` runs of ``scenario`` in lockstep.

    Parameters
    ----------
    scenario : Scenario
    controllers : sequence of Controller
        One per run, each used by its run only.
    disturbances : sequence
        Each run's disturbance (:func:`~harness.runner.run_episode`'s ``disturbance``).
    faults : sequence of sequences, optional
        Each run's faults (none by default).
    settings : RunSettings or sequence of them
        One for every run, or each run's.
    rngs : sequence
        Each run's ``rng`` (one seed per run, as :func:`run_episode` takes it).
    episodic : bool
        Hand each controller its own simulator (:func:`run_episode`'s ``episodic``).
    batched : bool
        Let a controller class act for the whole batch when it can (:func:`batch_group`);
        ``False`` calls each controller alone.

    Returns
    -------
    list of EpisodeResult or Exception
        In run order: each run's result (equal to :func:`run_episode`'s with the same
        arguments, but for ``wall_time_s``: the batch's wall time over its runs), or the
        exception that ended it.

    Raises
    ------
    BatchError
        If the sequences differ in length.
    """
    n = len(controllers)
    faults = [()] * n if faults is None else list(faults)
    if settings is None or isinstance(settings, RunSettings):
        settings = [settings or RunSettings()] * n
    settings = list(settings)
    for name, values in (
        ("disturbances", disturbances),
        ("faults", faults),
        ("settings", settings),
        ("rngs", rngs),
    ):
        if len(values) != n:
            raise BatchError(
                f"run_batch: {name} has {len(values)} entries for {n} controllers "
                "(give one per run)"
            )
    started = wallclock.perf_counter()
    outcomes: list[EpisodeResult | Exception | None] = [None] * n
    runs: list[EpisodeRun | None] = [None] * n
    for b in range(n):
        try:
            runs[b] = EpisodeRun(
                scenario,
                controllers[b],
                disturbance=disturbances[b],
                faults=faults[b],
                settings=settings[b],
                rng=rngs[b],
                episodic=episodic,
            )
        except Exception as exc:  # this run never starts; the others do
            outcomes[b] = exc
    group = batch_group([c for b, c in enumerate(controllers) if runs[b] is not None])
    group = group if batched else None
    started_runs = [b for b in range(n) if runs[b] is not None]
    position = {b: k for k, b in enumerate(started_runs)}  # run -> index in the group

    def drop(b: int, exc: Exception) -> None:
        outcomes[b], runs[b] = exc, None

    while True:
        live = [b for b in started_runs if runs[b] is not None and not runs[b].done]
        if not live:
            break
        observations = []
        for b in list(live):
            try:
                observations.append(runs[b].observed())
            except Exception as exc:
                drop(b, exc)
        live = [b for b in live if runs[b] is not None]
        if group is not None:
            try:
                inputs = group.act([position[b] for b in live], observations)
            except Exception as exc:  # the group's state is shared: every live run ends
                for b in live:
                    drop(b, exc)
                continue
        else:
            inputs = []
            for b, observation in zip(list(live), observations):
                try:
                    inputs.append(controllers[b].act(observation))
                except Exception as exc:
                    inputs.append(None)
                    drop(b, exc)
        for b, u in zip(live, inputs):
            if runs[b] is None:
                continue
            try:
                runs[b].advance(u)
            except Exception as exc:
                drop(b, exc)
    wall = (wallclock.perf_counter() - started) / max(n, 1)
    for b in started_runs:
        if runs[b] is not None:
            try:
                outcomes[b] = runs[b].finish(wall_time_s=wall)
            except Exception as exc:
                outcomes[b] = exc
    return outcomes  # type: ignore[return-value]

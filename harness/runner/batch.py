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
from harness.runner.records import ARRIVAL_RADIUS, ARRIVAL_SPEED, EpisodeResult, RunSettings
from harness.runner.stepping import SeparationWatch
from harness.scenario import Scenario
from harness.wind import DisturbanceSpec
from harness.world.physics import check_worlds, sense_worlds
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
    together = _stepped_together([runs[b] for b in started_runs])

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
        if together:
            pending = [(b, u) for b, u in zip(live, inputs) if runs[b] is not None]
            for b, exc in _advance_together([(runs[b], u) for b, u in pending]).items():
                drop(pending[b][0], exc)
            continue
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


def _stepped_together(runs: Sequence[EpisodeRun]) -> bool:
    """Whether the runs' periods can be measured as arrays over runs (:func:`_advance_together`):
    one problem, the same period and costs, teams small enough to measure every pair.
    """
    if len(runs) < 2:
        return False
    first = runs[0]

    def key(run: EpisodeRun) -> tuple:
        stepper = run.stepper
        declared, paper = stepper.declared, stepper.paper
        return (
            run.substeps,
            run.world.timestep,
            stepper.same_time,
            stepper.same_collision,
            declared.time_cost,
            declared.goal_width,
            declared.beta,
            paper.time_cost,
            paper.goal_width,
            paper.beta,
        )

    return all(
        run.problem is first.problem
        and len(run.stepper.pairs) <= SeparationWatch.BRUTE_FORCE_PAIRS
        and key(run) == key(first)
        for run in runs
    )


def _advance_together(pending: Sequence[tuple[EpisodeRun, object]]) -> dict[int, Exception]:
    """:meth:`EpisodeRun.advance` of every run with its inputs, the physics run by run and
    the running costs and the arrival clocks as arrays over runs: the same operations, element
    by element, as each run alone (a reduction only ever runs over a run's own samples, robots
    or pairs; the integrals' dot products run by run). Returns the runs (by index into
    ``pending``) that raised, with their exceptions.
    """
    failed: dict[int, Exception] = {}
    delivered: list[tuple[int, EpisodeRun, np.ndarray]] = []
    checked = _checked_together(pending)
    for index, (run, inputs) in enumerate(pending):
        try:
            delivered.append((index, run, run.deliver(inputs, checked=checked[index])))
        except Exception as exc:
            failed[index] = exc
    if not delivered:
        return failed
    first = delivered[0][1]
    substeps, n = first.substeps, first.problem.n_robots
    count = len(delivered)
    positions = np.empty((count, substeps + 1, n, 2))
    ground = np.empty((count, substeps, n, 2))
    times = np.empty((count, substeps))
    stepped = np.ones(count, dtype=bool)
    starts = np.empty(count)
    for row, (index, run, inputs) in enumerate(delivered):
        world = run.world
        try:
            starts[row] = world.data.time
            positions[row, 0] = world.positions
            world.advance(inputs, positions[row, 1:], ground[row], times[row], check=False)
        except Exception as exc:
            failed[index] = exc
            stepped[row] = False
    # World.check of every stepped world at once; a world that may fail is checked alone
    rows = np.flatnonzero(stepped)
    for k in check_worlds(
        [delivered[row][1].world for row in rows],
        starts[rows],
        substeps,
        positions[rows, 1:],
        ground[rows],
        times[rows],
    ):
        row = int(rows[k])
        index, run, _ = delivered[row]
        try:
            run.world.check(float(starts[row]), substeps)
        except Exception as exc:
            failed[index] = exc
            stepped[row] = False
    if not np.all(stepped):
        delivered = [d for d, ok in zip(delivered, stepped) if ok]
        positions, ground, times = positions[stepped], ground[stepped], times[stepped]
        if not delivered:
            return failed
    inputs = np.array([d[2] for d in delivered])
    stepper = first.stepper
    dt = first.world.timestep
    # PeriodStepper.period, for every run at once
    weights = np.full(substeps + 1, dt)
    weights[[0, -1]] = 0.5 * dt
    duration = substeps * dt
    time_term, collision_term = stepper.paper.state_terms(positions)
    energies = stepper.paper.energy(inputs)
    declared_time = time_term if stepper.same_time else stepper.declared.time_term(positions)
    declared_collision = (
        collision_term if stepper.same_collision else stepper.declared.collision_term(positions)
    )
    for row, (_, run, _) in enumerate(delivered):
        energy = float(energies[row]) * duration
        own = run.stepper
        own.paper_terms += [weights @ time_term[row], energy, weights @ collision_term[row]]
        own.cost_integral += (
            float(weights @ (declared_time[row] + declared_collision[row])) + energy
        )
    # EpisodeRun._after_period, for every run at once (the safety watch run by run, called
    # only where the period's separations can change it)
    after = positions[:, 1:]
    watch = first.watch
    if watch.measured:
        nearest = _nearest_together(watch, after)
        finite = np.isfinite(nearest).all(axis=1)
        changes = _changes_together([d[1].watch for d in delivered], nearest)
    for row, (index, run, _) in enumerate(delivered):
        try:
            if not watch.measured or not finite[row]:
                run.watch(times[row], after[row])
            elif changes[row]:
                run.watch(times[row], after[row], nearest[row])
        except Exception as exc:
            failed[index] = exc
    offsets = after - first.problem.goals
    distance = np.sqrt(np.add.reduce(offsets * offsets, axis=3))
    slow = np.sqrt(np.add.reduce(ground * ground, axis=3)) < ARRIVAL_SPEED
    at_goal = (distance <= ARRIVAL_RADIUS) & slow
    held = np.array([d[1].held_since for d in delivered])
    reached = np.array([d[1].reached_at for d in delivered])
    drift = np.array([d[1].goal_drift for d in delivered])
    held = _arrivals_together(held, times, at_goal)
    reached, drift = _reached_together(reached, drift, times, distance, at_goal)
    # the samples' separations (PeriodStepper.separations of each run's last positions, which
    # its world reads again: the same numbers)
    i, j = stepper._pair_i, stepper._pair_j
    last = after[:, -1]
    offsets = last[:, i] - last[:, j]
    separations = (
        np.sqrt(np.add.reduce(offsets * offsets, axis=2)) - stepper.radius[i] - stepper.radius[j]
    )
    sensed = sense_worlds([d[1].world for d in delivered], last, ground[:, -1])
    for row, (index, run, _) in enumerate(delivered):
        if index in failed:
            continue
        run.held_since[:] = held[row]
        run.reached_at[:] = reached[row]
        run.goal_drift[:] = drift[row]
        try:
            run.close_period(separations=separations[row], sensed=sensed[row])
        except Exception as exc:
            failed[index] = exc
    return failed


def _checked_together(pending: Sequence[tuple[EpisodeRun, object]]) -> list[np.ndarray | None]:
    """Each run's inputs as :func:`~harness.runner.stepping.checked_inputs` returns them where
    they pass its checks (shape, finite, ``|u| <= U_M``), tested for all the runs at once;
    ``None`` where they do not (the run's own check then raises its message).
    """
    out: list[np.ndarray | None] = [None] * len(pending)
    if not pending:
        return out
    bound = pending[0][0].problem.input_bound
    arrays = []
    for run, inputs in pending:
        try:
            array = np.asarray(inputs, dtype=float)
        except Exception:
            return out
        if array.shape != bound.shape or run.problem.input_bound is not bound:
            return out
        arrays.append(array)
    stacked = np.stack(arrays)
    passed = np.isfinite(stacked).all(axis=(1, 2)) & ~(
        (np.abs(stacked) - bound) > 1e-9 * bound
    ).any(axis=(1, 2))
    return [a if ok else None for a, ok in zip(arrays, passed.tolist())]


def _nearest_together(watch: SeparationWatch, positions: np.ndarray) -> np.ndarray:
    """:meth:`SeparationWatch.nearest` of every run (every pair measured, the same operations
    element by element): ``positions`` ``(runs, n_samples, n_robots, 2)``, the smallest
    separation at each sample ``(runs, n_samples)`` (NaN where a position is not finite).
    """
    i, j = watch._pairs
    offsets = positions[:, :, i] - positions[:, :, j]
    return (np.sqrt((offsets * offsets).sum(axis=3)) - watch._pair_radii).min(axis=2)


def _changes_together(watches: Sequence[SeparationWatch], nearest: np.ndarray) -> list[bool]:
    """:meth:`SeparationWatch.changes` of every run's watch (one problem: the same ``r_s`` and
    slack) for its period's ``nearest`` ``(runs, n_samples)``, as arrays over the runs.
    """
    first = watches[0]
    inside = np.array([w.inside for w in watches])
    lowest = np.array([w.lowest for w in watches], dtype=float)
    level = np.maximum(first.safety_distance, lowest) + first.slack
    return (inside | ~(nearest >= level[:, None]).all(axis=1)).tolist()


def _arrivals_together(held: np.ndarray, times: np.ndarray, arrived: np.ndarray) -> np.ndarray:
    """:func:`~harness.runner.stepping.update_arrivals` of every run: ``held`` ``(runs, n)``,
    ``times`` ``(runs, samples)``, ``arrived`` ``(runs, samples, n)``; the new ``held``.
    """
    away = ~arrived
    n_samples = times.shape[1]
    ever_away = away.any(axis=1)
    last_away = n_samples - 1 - np.argmax(away[:, ::-1], axis=1)  # valid where ever_away
    start_now = ~ever_away & np.isnan(held)
    held = np.where(start_now, times[:, :1], held)
    left = ever_away & (last_away == n_samples - 1)
    held = np.where(left, np.nan, held)
    back = ever_away & ~left
    after = np.take_along_axis(times, np.minimum(last_away + 1, n_samples - 1), axis=1)
    return np.where(back, after, held)


def _reached_together(
    reached_at: np.ndarray,
    drift: np.ndarray,
    times: np.ndarray,
    distance: np.ndarray,
    arrived: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`~harness.runner.stepping.update_reached` of every run (shapes as
    :func:`_arrivals_together`); the new ``reached_at`` and ``drift``.
    """
    n_samples = times.shape[1]
    already = ~np.isnan(reached_at)
    first = np.argmax(arrived, axis=1)
    new = ~already & arrived.any(axis=1)
    reached_at = np.where(new, np.take_along_axis(times, first, axis=1), reached_at)
    start = np.where(already, 0, np.where(new, first, n_samples))
    counted = np.arange(n_samples)[None, :, None] >= start[:, None, :]
    farthest = np.where(counted, distance, -np.inf).max(axis=1)
    drift = np.where(already | new, np.fmax(drift, farthest), drift)
    return reached_at, drift

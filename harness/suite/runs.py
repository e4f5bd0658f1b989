"""One run of a Monte Carlo suite: its seed, its drawn disturbance, and its execution.

:func:`run_seed` gives run ``k`` of a suite its own seed. ``RunTask`` is everything a worker
needs for one run (picklable), and ``execute_run`` runs it, in the driver or in a worker, turning
any exception into an ``"error"`` record (``error_record``) that carries the disturbance the
run would have drawn (``drawn_disturbance``) and the ``mtepp run`` command that replays it.
``execute_batch`` runs several tasks of one suite in lockstep
(:func:`harness.runner.batch.run_batch`): the same records, one per task.
"""

from __future__ import annotations

import shlex
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from harness.controllers import ControllerOptions, make_controller
from harness.faults import draw_faults, parse_faults
from harness.runner import EpisodeResult, PeriodSample, RunSettings, run_episode
from harness.runner.batch import run_batch
from harness.suite.source import ScenarioSource
from harness.wind import parse_disturbance

__all__ = [
    "RunTask",
    "drawn_disturbance",
    "drawn_faults",
    "error_record",
    "execute_batch",
    "execute_run",
    "reproduce_command",
    "run_seed",
    "run_task",
]


def run_seed(seed: int, run: int) -> int:
    """The seed of run ``run`` of a suite seeded ``seed``: 63 bits of
    ``numpy.random.SeedSequence([seed, run])``, independent streams for every run, usable as
    ``mtepp run --seed``.
    """
    state = np.random.SeedSequence([int(seed), int(run)]).generate_state(1, dtype=np.uint64)[0]
    return int(state >> np.uint64(1))


@dataclass(frozen=True)
class RunTask:
    """Everything a worker needs for one run (picklable; carries the scenario's files, the
    included ones too, so a remote worker without them rebuilds the exact model).
    """

    run: int
    seed: int
    source: ScenarioSource = field(repr=False)
    controller: str
    options: ControllerOptions
    disturbance: str
    coupling: str
    duration: float
    episodic: bool
    learned_state: Mapping[str, object] | None = field(default=None, repr=False)
    faults: tuple[str, ...] = ()


def drawn_disturbance(spec_text: str, seed: int, coupling: str) -> dict[str, object]:
    """The disturbance :func:`run_episode` draws with ``rng=seed`` (same generator split)."""
    spec = parse_disturbance(spec_text)
    wind_rng, _ = np.random.default_rng(seed).spawn(2)
    return {"spec": spec.text, "coupling": coupling, **spec.draw(wind_rng).describe()}


def drawn_faults(
    specs: tuple[str, ...], seed: int, robot_names: Sequence[str]
) -> list[dict[str, object]]:
    """The faults :func:`run_episode` draws with ``rng=seed`` (its third child stream)."""
    generator = np.random.default_rng(seed)
    generator.spawn(2)  # the wind's and the controller's
    fault_rng = generator.spawn(1)[0]
    return draw_faults(parse_faults(specs), fault_rng, robot_names=robot_names).describe()


def reproduce_command(task: RunTask) -> str:
    """The ``mtepp run`` command that replays ``task`` alone."""
    words = [
        "mtepp",
        "run",
        task.source.path,
        "--controller",
        task.controller,
        "--wind",
        task.disturbance,
        "--coupling",
        task.coupling,
        "--duration",
        f"{task.duration:g}",
        "--seed",
        str(task.seed),
    ]
    for fault in task.faults:
        words += ["--fault", fault]
    if task.options.episodes is not None:
        words += ["--episodes", str(task.options.episodes)]
    if task.options.safety_filter:
        words.append("--safety-filter")
    if task.options.stop_barrier:
        words.append("--stop-barrier")
    return shlex.join(words)


def execute_run(task: RunTask) -> dict[str, object]:
    """Run one episode; any exception becomes an ``"error"`` record (never raises one).

    ``cpu_time_s`` is the CPU time of the process running it (``time.process_time``), scenario
    loading included.
    """
    return run_task(task)[0]


def run_task(
    task: RunTask, observers: Sequence[Callable[[PeriodSample], None]] = ()
) -> tuple[dict[str, object], EpisodeResult | None]:
    """:func:`execute_run` that also returns the episode (``None`` for an error record), with
    ``observers`` handed to :func:`run_episode` (a log writer, when a run is rendered again).
    """
    head: dict[str, object] = {"run": task.run, "status": "ok"}
    cpu_started = time.process_time()
    try:
        scenario = task.source.load()
        controller = make_controller(task.controller, task.options)
        if task.learned_state is not None:
            controller.load_state(task.learned_state)
        result = run_episode(
            scenario,
            controller,
            disturbance=task.disturbance,
            faults=task.faults,
            settings=RunSettings(duration=task.duration, coupling=task.coupling),
            rng=task.seed,
            episodic=task.episodic,
            observers=observers,
        )
        record = {
            **head,
            **result.to_dict(),
            "cpu_time_s": time.process_time() - cpu_started,
            "reproduce": reproduce_command(task),
        }
        return record, result
    except Exception as exc:
        return failed_record(task, exc), None


def failed_record(task: RunTask, exc: BaseException) -> dict[str, object]:
    """The ``"error"`` record of ``task`` ended by ``exc``: the disturbance and the faults the
    run drew (or their specs, if drawing fails too), the message and ``reproduce``.
    """
    try:
        drawn: object = drawn_disturbance(task.disturbance, task.seed, task.coupling)
    except Exception:
        drawn = {"spec": task.disturbance, "coupling": task.coupling}
    record = error_record(task, f"{type(exc).__name__}: {exc}", type(exc).__name__, drawn)
    if task.faults:
        try:
            names = task.source.load().problem.robot_names
            record["faults"] = drawn_faults(task.faults, task.seed, names)
        except Exception:
            record["faults"] = [{"spec": text} for text in task.faults]
    return record


def execute_batch(tasks: Sequence[RunTask]) -> list[dict[str, object]]:
    """Run ``tasks`` (runs of one suite) in lockstep; their records in the order given, each
    the record :func:`execute_run` gives the task alone, but for the timings: ``wall_time_s``
    and ``cpu_time_s`` are the batch's over its runs. Never raises; one task runs alone
    (:func:`execute_run`).
    """
    tasks = list(tasks)
    if len(tasks) == 1:
        return [execute_run(tasks[0])]
    first = tasks[0]
    if any((t.source, t.episodic) != (first.source, first.episodic) for t in tasks[1:]):
        return [execute_run(task) for task in tasks]  # not one suite's: one by one
    cpu_started = time.process_time()
    records: list[dict[str, object] | None] = [None] * len(tasks)
    try:
        scenario = first.source.load()
    except Exception as exc:
        return [failed_record(task, exc) for task in tasks]
    controllers, members = [], []
    for k, task in enumerate(tasks):
        try:
            controller = make_controller(task.controller, task.options)
            if task.learned_state is not None:
                controller.load_state(task.learned_state)
        except Exception as exc:
            records[k] = failed_record(task, exc)
            continue
        controllers.append(controller)
        members.append(k)
    outcomes = run_batch(
        scenario,
        controllers,
        disturbances=[tasks[k].disturbance for k in members],
        faults=[tasks[k].faults for k in members],
        settings=[
            RunSettings(duration=tasks[k].duration, coupling=tasks[k].coupling) for k in members
        ],
        rngs=[tasks[k].seed for k in members],
        episodic=first.episodic,
    )
    cpu = (time.process_time() - cpu_started) / len(tasks)
    for k, outcome in zip(members, outcomes):
        task = tasks[k]
        if isinstance(outcome, Exception):
            records[k] = failed_record(task, outcome)
            continue
        records[k] = {
            "run": task.run,
            "status": "ok",
            **outcome.to_dict(),
            "cpu_time_s": cpu,
            "reproduce": reproduce_command(task),
        }
    return [r for r in records if r is not None]


def error_record(task: RunTask, message: str, kind: str, drawn: object) -> dict[str, object]:
    """The record of a run that raised: seed, drawn disturbance, error and ``reproduce``."""
    return {
        "run": task.run,
        "status": "error",
        "seed": task.seed,
        "scenario": Path(task.source.path).stem,
        "controller": task.controller,
        "disturbance": drawn,
        "error": message,
        "error_type": kind,
        "reproduce": reproduce_command(task),
    }

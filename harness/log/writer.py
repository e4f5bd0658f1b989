"""MCAP logs of a run, for Foxglove and for :func:`~harness.log.reader.read_log`.

:class:`McapLogger` is an observer of :func:`~harness.runner.run_episode`: it writes every
:class:`~harness.runner.PeriodSample` as it arrives, so a log is complete up to the moment a run
stops, and :meth:`McapLogger.close` finishes the file (call it in a ``finally``).

A log survives a run that is killed: the logger finishes a chunk and flushes it to the file every
:data:`FLUSH_INTERVAL` simulated seconds (and once after the problem and scenario are written), so
a file cut at any moment by ``kill -9`` holds every sample up to its last flush;
:func:`~harness.log.reader.read_log` (and ``mtepp replay``) read such a file up to the cut.
While the logger is open, ``SIGTERM`` (what CI timeouts send) raises :class:`Terminated`, a
``KeyboardInterrupt``, in the main thread, so the run stops like on Ctrl-C and the ``finally``
closes the file cleanly (``status: interrupted``, a complete MCAP file).

Topics (``log_time`` is simulated time, nanoseconds from 0; every JSON message also has a
``time`` field in seconds):

* ``/robots/<name>/state`` (JSON ``mtepp.RobotState``), one per sample (``K + 1``): position,
  own velocity as sensed, ground velocity, wind at the robot, speed, distance to the goal;
* ``/robots/<name>/input`` (JSON ``mtepp.RobotInput``), one per control period (``K``), logged
  at the start of the period it is held over;
* ``/team/separations`` (JSON ``mtepp.Separations``), one per sample: the surface distance of
  each pair (``pairs.<a>__<b>``), the minimum, the margin to ``r_s``, a violation flag;
* ``/team/cost`` (JSON ``mtepp.CostTerms``), one per sample: cumulative time, energy and
  collision integrals of eq. 4 and their sum;
* ``/scene`` (``foxglove.SceneUpdate``), one per sample: robots as spheres with their names,
  ``r_s / 2`` circles (they touch when a pair is ``r_s`` apart; red while a pair is closer),
  wind arrows, trails of the last
  :data:`~harness.log.scene.TRAIL_SECONDS`, goals (built by :mod:`harness.log.scene`);
* ``/tf`` (``foxglove.FrameTransforms``), one per sample: ``world`` to each robot's frame;
* ``/learner/iterations`` (JSON ``mtepp.LearnerIteration``), one per learner iteration when
  the controller reports a ``history`` (written at the end, ``log_time`` 0).

Metadata records: ``mtepp.problem`` (the team problem, enough to replot), ``mtepp.run`` (command,
scenario, status ``complete`` or ``interrupted``, sample count) and, for a finished run,
``mtepp.summary`` (the JSON of ``mtepp run --json`` under ``json``, plus its scalar fields).
Attachments: the scenario file and, for a finished run, ``summary.json``.

The schemas and JSON conversions are in :mod:`harness.log.format`; :mod:`harness.log.reader`
reads a log back.
"""

from __future__ import annotations

import datetime
import importlib.metadata
import json
import math
import signal
import threading
from pathlib import Path
from types import FrameType

import numpy as np
from foxglove import Channel, Context, open_mcap
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel

from harness.jsondata import jsonable
from harness.log.format import (
    COST_SCHEMA,
    INPUT_SCHEMA,
    LEARNER_SCHEMA,
    SEPARATION_SCHEMA,
    STATE_SCHEMA,
    nanoseconds,
    pair_key,
    problem_to_json,
    xy,
)
from harness.log.scene import FoxgloveScene
from harness.runner import EpisodeResult, PeriodSample
from harness.scenario import Scenario

__all__ = ["FLUSH_INTERVAL", "McapLogger", "Terminated"]

FLUSH_INTERVAL = 1.0
"""Simulated seconds between two flushes of the log to its file."""


class Terminated(KeyboardInterrupt):
    """``SIGTERM`` arrived while a log was open: the run stops as if interrupted."""


class McapLogger:
    """Observer that writes a run to an MCAP file Foxglove opens without configuration.

    Parameters
    ----------
    path : str or Path
        The ``.mcap`` file (overwritten).
    scenario : Scenario
    command : list of str
        The command line that started the run (recorded in ``mtepp.run``).

    Notes
    -----
    Call the logger with each :class:`~harness.runner.PeriodSample` (``run_episode`` does when
    it is in ``observers``) and :meth:`close` once, in a ``finally``: the file is valid whether
    the run finished or not. Between the two, ``SIGTERM`` raises :class:`Terminated` (when the
    logger was made in the main thread) and the file is flushed every :data:`FLUSH_INTERVAL`
    simulated seconds.
    """

    def __init__(self, path: str | Path, scenario: Scenario, *, command: list[str]) -> None:
        self.path = Path(path)
        self.scenario = scenario
        self.problem = problem = scenario.problem
        self.command = list(command)
        self.samples = 0
        self._closed = False
        self._last_time: float | None = None
        self._next_flush = FLUSH_INTERVAL
        self._previous_handler: object = None
        self._catching = False
        self._started = datetime.datetime.now(datetime.timezone.utc)
        self._scene = FoxgloveScene(scenario)
        self._context = context = Context()
        self._writer = open_mcap(self.path, allow_overwrite=True, context=context)
        try:
            names = problem.robot_names
            self._state = [
                Channel(
                    f"/robots/{n}/state",
                    schema=STATE_SCHEMA,
                    message_encoding="json",
                    context=context,
                )
                for n in names
            ]
            self._input = [
                Channel(
                    f"/robots/{n}/input",
                    schema=INPUT_SCHEMA,
                    message_encoding="json",
                    context=context,
                )
                for n in names
            ]
            self._separations = Channel(
                "/team/separations",
                schema=SEPARATION_SCHEMA,
                message_encoding="json",
                context=context,
            )
            self._cost = Channel(
                "/team/cost", schema=COST_SCHEMA, message_encoding="json", context=context
            )
            self._scene_channel = SceneUpdateChannel("/scene", context=context)
            self._tf = FrameTransformsChannel("/tf", context=context)
            self._pair_keys = [pair_key(problem, pair) for pair in problem.pairs]
            self._writer.write_metadata("mtepp.problem", {"json": problem_to_json(problem)})
            self._attach_scenario()
            self._writer.flush()  # a log killed before its first second still names its problem
        except BaseException:
            self._writer.close()
            raise
        self._catch_sigterm()

    def _catch_sigterm(self) -> None:
        """Turn ``SIGTERM`` into :class:`Terminated` until :meth:`close` (main thread only;
        elsewhere Python cannot install handlers, and the flushed file is what survives).
        """
        if threading.current_thread() is not threading.main_thread():
            return

        def terminated(signum: int, frame: FrameType | None) -> None:
            if not self._closed:
                raise Terminated(f"signal {signal.Signals(signum).name}")

        previous = signal.signal(signal.SIGTERM, terminated)
        self._previous_handler = signal.SIG_DFL if previous is None else previous
        self._catching = True

    def _attach_scenario(self) -> None:
        path = Path(self.scenario.path)
        try:
            data = path.read_bytes()
        except OSError:  # a scenario built in memory: nothing to attach
            return
        now = nanoseconds(self._started.timestamp())
        self._writer.attach(
            log_time=0, create_time=now, name=path.name, media_type="application/xml", data=data
        )

    # --- per sample ---------------------------------------------------------------------
    def __call__(self, sample: PeriodSample) -> None:
        """Log one sample (``time = 0`` first, then one per control period)."""
        if self._closed:
            raise RuntimeError(f"McapLogger({self.path}): logged after close()")
        problem = self.problem
        time = float(sample.time)
        log_time = nanoseconds(time)
        for k in range(problem.n_robots):
            position = sample.positions[k]
            self._state[k].log(
                {
                    "time": time,
                    "position": xy(position),
                    "velocity": xy(sample.velocities[k]),
                    "ground_velocity": xy(sample.ground_velocities[k]),
                    "wind": xy(sample.wind[k]),
                    "speed": float(np.linalg.norm(sample.ground_velocities[k])),
                    "distance_to_goal": float(np.linalg.norm(position - problem.goals[k])),
                },
                log_time=log_time,
            )
            if sample.inputs is not None and self._last_time is not None:
                u = sample.inputs[k]
                self._input[k].log(
                    {
                        "time": self._last_time,
                        "until": time,
                        "u": xy(u),
                        "norm": float(np.linalg.norm(u)),
                        "bound": float(np.max(problem.input_bound[k])),
                    },
                    log_time=nanoseconds(self._last_time),
                )
        separations = np.asarray(sample.separations, dtype=float)
        smallest = float(separations.min()) if separations.size else None
        violation = smallest is not None and smallest < problem.safety_distance
        self._separations.log(
            {
                "time": time,
                "pairs": {key: float(d) for key, d in zip(self._pair_keys, separations)},
                "min": smallest,
                "margin": None if smallest is None else smallest - problem.safety_distance,
                "safety_distance": problem.safety_distance,
                "violation": violation,
            },
            log_time=log_time,
        )
        terms = np.asarray(sample.cost_terms, dtype=float)
        self._cost.log(
            {
                "time": time,
                "time_term": float(terms[0]),
                "energy": float(terms[1]),
                "collision": float(terms[2]),
                "total": float(terms.sum()),
            },
            log_time=log_time,
        )
        self._scene_channel.log(self._scene.update(sample, violation=violation), log_time=log_time)
        self._tf.log(self._scene.transforms(sample), log_time=log_time)
        self._last_time = time
        self.samples += 1
        if time + 1e-9 >= self._next_flush:  # a killed run keeps everything up to here
            self._writer.flush()
            self._next_flush = (math.floor((time + 1e-9) / FLUSH_INTERVAL) + 1) * FLUSH_INTERVAL

    # --- finish -------------------------------------------------------------------------
    def close(self, result: EpisodeResult | None = None) -> None:
        """Write the learner's iterations, the summary and the run record; finish the file.

        Parameters
        ----------
        result : EpisodeResult or None
            The finished run, or ``None`` when it was interrupted (the file then records
            ``status: interrupted`` and the samples logged so far).
        """
        if self._closed:
            return
        self._closed = True
        try:
            status = "interrupted" if result is None else "complete"
            if result is not None:
                self._write_result(result)
            try:
                version = importlib.metadata.version("mtepp")
            except importlib.metadata.PackageNotFoundError:
                version = "unknown"
            self._writer.write_metadata(
                "mtepp.run",
                {
                    "command": json.dumps(self.command),
                    "scenario": self.scenario.name,
                    "scenario_path": str(self.scenario.path),
                    "started": self._started.isoformat(),
                    "status": status,
                    "samples": str(self.samples),
                    "mtepp_version": version,
                },
            )
        finally:
            self._writer.close()
            if self._catching:
                signal.signal(signal.SIGTERM, self._previous_handler)  # type: ignore[arg-type]
                self._catching = False

    def _write_result(self, result: EpisodeResult) -> None:
        history = result.learner.get("history") if isinstance(result.learner, dict) else None
        if isinstance(history, list) and history:
            channel = Channel(
                "/learner/iterations",
                schema=LEARNER_SCHEMA,
                message_encoding="json",
                context=self._context,
            )
            for k, entry in enumerate(history):
                row = jsonable(entry) if isinstance(entry, dict) else {"value": jsonable(entry)}
                row.setdefault("iteration", k)
                row.setdefault("time", 0.0)
                channel.log(row, log_time=0)
        summary = jsonable(result.to_dict())
        text = json.dumps(summary, indent=2)
        record = {"json": text}
        for key, value in summary.items():
            if isinstance(value, (bool, int, float, str)) and key != "json":
                record[key] = json.dumps(value)
        self._writer.write_metadata("mtepp.summary", record)
        now = nanoseconds(datetime.datetime.now(datetime.timezone.utc).timestamp())
        self._writer.attach(
            log_time=nanoseconds(result.duration),
            create_time=now,
            name="summary.json",
            media_type="application/json",
            data=text.encode(),
        )

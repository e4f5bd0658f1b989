"""MCAP logs of a run, for Foxglove and for :func:`read_log`.

:class:`McapLogger` is an observer of :func:`~harness.runner.run_episode`: it writes every
:class:`~harness.runner.PeriodSample` as it arrives, so a log is complete up to the moment a run
stops, and :meth:`McapLogger.close` finishes the file (call it in a ``finally``).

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
  wind arrows, trails of the last :data:`TRAIL_SECONDS`, goals;
* ``/tf`` (``foxglove.FrameTransforms``), one per sample: ``world`` to each robot's frame;
* ``/learner/iterations`` (JSON ``mtepp.LearnerIteration``), one per learner iteration when
  the controller reports a ``history`` (written at the end, ``log_time`` 0).

Metadata records: ``mtepp.problem`` (the team problem, enough to replot), ``mtepp.run`` (command,
scenario, status ``complete`` or ``interrupted``, sample count) and, for a finished run,
``mtepp.summary`` (the JSON of ``mtepp run --json`` under ``json``, plus its scalar fields).
Attachments: the scenario file and, for a finished run, ``summary.json``.
"""

from __future__ import annotations

import bisect
import datetime
import importlib.metadata
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from foxglove import Channel, Context, Schema, open_mcap
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
from foxglove.messages import (
    ArrowPrimitive,
    Color,
    CylinderPrimitive,
    FrameTransform,
    FrameTransforms,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    Vector3,
)
from mcap.reader import make_reader

from harness.plots import robot_color
from harness.runner import EpisodeResult, PeriodSample, Trajectory
from harness.scenario import Scenario
from mtepp.problem import TeamProblem

__all__ = ["LogError", "LoggedRun", "McapLogger", "read_log"]

WORLD_FRAME = "world"
TRAIL_SECONDS = 30.0
"""Length of the trails in the 3D scene (simulated seconds)."""
TRAIL_POINTS = 90
"""Most points per trail (older samples are decimated)."""
_CIRCLE_POINTS = 64
_PROBLEM_FIELDS = (
    "starts",
    "goals",
    "input_bound",
    "input_gain",
    "rho",
    "beta",
    "energy_weight",
    "safety_distance",
    "repulsor_kappa",
    "repulsor_delta",
    "robot_radius",
    "robot_names",
)


class LogError(ValueError):
    """A file is not a readable mtepp MCAP log."""


# --- JSON schemas ---------------------------------------------------------------------------


def _vector(description: str) -> dict:
    return {
        "type": "object",
        "description": description,
        "properties": {"x": {"type": "number"}, "y": {"type": "number"}},
    }


def _schema(name: str, description: str, properties: dict) -> Schema:
    document = {
        "title": name,
        "description": description,
        "type": "object",
        "properties": {
            "time": {"type": "number", "description": "simulated time (s)"},
            **properties,
        },
    }
    return Schema(name=name, encoding="jsonschema", data=json.dumps(document).encode())


_STATE_SCHEMA = _schema(
    "mtepp.RobotState",
    "One robot's state at the end of a control period",
    {
        "position": _vector("L, m"),
        "velocity": _vector("V, own velocity relative to the medium as sensed, m/s"),
        "ground_velocity": _vector("dL/dt, velocity over ground, m/s"),
        "wind": _vector("W at the robot (harness truth, hidden from the controller), m/s"),
        "speed": {"type": "number", "description": "|dL/dt|, m/s"},
        "distance_to_goal": {"type": "number", "description": "|L - L_f|, m"},
    },
)
_INPUT_SCHEMA = _schema(
    "mtepp.RobotInput",
    "Input held over [time, until)",
    {
        "until": {"type": "number", "description": "end of the period (s)"},
        "u": _vector("U, actuator units"),
        "norm": {"type": "number", "description": "|U|"},
        "bound": {"type": "number", "description": "U_M, the bound on each component"},
    },
)
_SEPARATION_SCHEMA = _schema(
    "mtepp.Separations",
    "Surface distances of every pair",
    {
        "pairs": {
            "type": "object",
            "description": "one number per pair 'a__b', m",
            "additionalProperties": {"type": "number"},
        },
        "min": {"type": ["number", "null"], "description": "smallest separation, m"},
        "margin": {"type": ["number", "null"], "description": "min - r_s, m"},
        "safety_distance": {"type": "number", "description": "r_s, m"},
        "violation": {"type": "boolean", "description": "some pair closer than r_s"},
    },
)
_COST_SCHEMA = _schema(
    "mtepp.CostTerms",
    "Cumulative integrals of eq. 4's terms (paper form)",
    {
        "time_term": {"type": "number"},
        "energy": {"type": "number"},
        "collision": {"type": "number"},
        "total": {"type": "number", "description": "V so far"},
    },
)
_LEARNER_SCHEMA = _schema(
    "mtepp.LearnerIteration",
    "One iteration of the learner",
    {
        "iteration": {"type": "integer"},
        "weight_change": {"type": ["number", "null"]},
        "accepted": {"type": ["boolean", "null"]},
        "cost": {"type": ["number", "null"]},
    },
)


# --- helpers --------------------------------------------------------------------------------


def _ns(seconds: float) -> int:
    return int(round(seconds * 1e9))


def _timestamp(seconds: float) -> Timestamp:
    total = _ns(seconds)
    return Timestamp(total // 1_000_000_000, total % 1_000_000_000)


def _xy(vector: np.ndarray) -> dict[str, float]:
    return {"x": float(vector[0]), "y": float(vector[1])}


def _jsonable(value: object) -> object:
    """numpy to Python, non-finite floats to ``None``, so ``json.dumps`` is standard JSON."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        return _jsonable(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return str(value)


def _color(rgb: tuple[float, float, float], alpha: float = 1.0) -> Color:
    return Color(r=rgb[0], g=rgb[1], b=rgb[2], a=alpha)


def _pose(x: float, y: float, z: float = 0.0) -> Pose:
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=Quaternion(w=1.0))


def pair_key(problem: TeamProblem, pair: Sequence[int]) -> str:
    """The name of a pair in ``/team/separations`` (``robot_1__robot_2``)."""
    names = problem.robot_names
    return f"{names[pair[0]]}__{names[pair[1]]}"


def problem_to_json(problem: TeamProblem) -> str:
    """The fields of a :class:`TeamProblem` as JSON (``mtepp.problem`` metadata)."""
    return json.dumps(_jsonable({name: getattr(problem, name) for name in _PROBLEM_FIELDS}))


def problem_from_json(text: str) -> TeamProblem:
    """Inverse of :func:`problem_to_json`."""
    fields = json.loads(text)
    fields["robot_names"] = tuple(fields["robot_names"])
    fields["repulsor_kappa"] = tuple(fields["repulsor_kappa"])
    return TeamProblem(**fields)


# --- writer ---------------------------------------------------------------------------------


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
    the run finished or not.
    """

    def __init__(self, path: str | Path, scenario: Scenario, *, command: list[str]) -> None:
        self.path = Path(path)
        self.scenario = scenario
        self.problem = problem = scenario.problem
        self.command = list(command)
        self.samples = 0
        self._closed = False
        self._last_time: float | None = None
        self._trail: list[list[Point3]] = [[] for _ in scenario.robots]
        self._trail_times: list[float] = []
        self._started = datetime.datetime.now(datetime.timezone.utc)
        model = scenario.model
        self._visual_radius = [
            float(
                max(
                    np.max(model.geom_rbound[model.geom_bodyid == robot.body], initial=0.0),
                    problem.robot_radius[k],
                    0.5,
                )
            )
            for k, robot in enumerate(scenario.robots)
        ]
        self._context = context = Context()
        self._writer = open_mcap(self.path, allow_overwrite=True, context=context)
        try:
            names = problem.robot_names
            self._state = [
                Channel(
                    f"/robots/{n}/state",
                    schema=_STATE_SCHEMA,
                    message_encoding="json",
                    context=context,
                )
                for n in names
            ]
            self._input = [
                Channel(
                    f"/robots/{n}/input",
                    schema=_INPUT_SCHEMA,
                    message_encoding="json",
                    context=context,
                )
                for n in names
            ]
            self._separations = Channel(
                "/team/separations",
                schema=_SEPARATION_SCHEMA,
                message_encoding="json",
                context=context,
            )
            self._cost = Channel(
                "/team/cost", schema=_COST_SCHEMA, message_encoding="json", context=context
            )
            self._scene = SceneUpdateChannel("/scene", context=context)
            self._tf = FrameTransformsChannel("/tf", context=context)
            self._pair_keys = [pair_key(problem, pair) for pair in problem.pairs]
            angles = np.linspace(0.0, 2 * np.pi, _CIRCLE_POINTS, endpoint=False)
            self._rings = [
                [Point3(x=r * math.cos(a), y=r * math.sin(a), z=0.0) for a in angles]
                for r in 0.5 * problem.safety_distance + problem.robot_radius
            ]
            self._writer.write_metadata("mtepp.problem", {"json": problem_to_json(problem)})
            self._attach_scenario()
        except BaseException:
            self._writer.close()
            raise

    def _attach_scenario(self) -> None:
        path = Path(self.scenario.path)
        try:
            data = path.read_bytes()
        except OSError:  # a scenario built in memory: nothing to attach
            return
        now = _ns(self._started.timestamp())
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
        log_time = _ns(time)
        for k in range(problem.n_robots):
            position = sample.positions[k]
            self._state[k].log(
                {
                    "time": time,
                    "position": _xy(position),
                    "velocity": _xy(sample.velocities[k]),
                    "ground_velocity": _xy(sample.ground_velocities[k]),
                    "wind": _xy(sample.wind[k]),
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
                        "u": _xy(u),
                        "norm": float(np.linalg.norm(u)),
                        "bound": float(np.max(problem.input_bound[k])),
                    },
                    log_time=_ns(self._last_time),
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
        for k, position in enumerate(sample.positions):
            self._trail[k].append(Point3(x=float(position[0]), y=float(position[1]), z=0.0))
        self._trail_times.append(time)
        self._scene.log(self._scene_update(sample, violation), log_time=log_time)
        stamp = _timestamp(time)
        self._tf.log(
            FrameTransforms(
                transforms=[
                    FrameTransform(
                        timestamp=stamp,
                        parent_frame_id=WORLD_FRAME,
                        child_frame_id=name,
                        translation=Vector3(x=float(p[0]), y=float(p[1]), z=0.0),
                        rotation=Quaternion(w=1.0),
                    )
                    for name, p in zip(problem.robot_names, sample.positions)
                ]
            ),
            log_time=log_time,
        )
        self._last_time = time
        self.samples += 1

    def _trail_indices(self) -> list[int]:
        """Samples of the last :data:`TRAIL_SECONDS`, at most about :data:`TRAIL_POINTS`, on a
        stride that does not move from one sample to the next (no flicker)."""
        times = self._trail_times
        last = len(times) - 1
        first = bisect.bisect_left(times, times[last] - TRAIL_SECONDS)
        stride = max(1, -(-(last - first + 1) // TRAIL_POINTS))
        indices = list(range(first + (-first) % stride, last, stride))
        return indices + [last]

    def _scene_update(self, sample: PeriodSample, violation: bool) -> SceneUpdate:
        problem = self.problem
        stamp = _timestamp(sample.time)
        trail = self._trail_indices()
        entities = []
        for k, name in enumerate(problem.robot_names):
            rgb = robot_color(k)
            x, y = (float(v) for v in sample.positions[k])
            gx, gy = (float(v) for v in problem.goals[k])
            diameter = 2 * self._visual_radius[k]
            wind = sample.wind[k]
            speed = float(np.linalg.norm(wind))
            arrows = []
            if speed > 1e-9:
                heading = math.atan2(float(wind[1]), float(wind[0]))
                arrows.append(
                    ArrowPrimitive(
                        pose=Pose(
                            position=Vector3(x=x, y=y, z=0.5),
                            orientation=Quaternion(
                                z=math.sin(heading / 2), w=math.cos(heading / 2)
                            ),
                        ),
                        shaft_length=3.0 * speed,
                        shaft_diameter=0.6,
                        head_length=2.0,
                        head_diameter=1.5,
                        color=Color(r=0.3, g=0.3, b=0.3, a=0.8),
                    )
                )
            entities.append(
                SceneEntity(
                    timestamp=stamp,
                    frame_id=WORLD_FRAME,
                    id=name,
                    spheres=[
                        SpherePrimitive(
                            pose=_pose(x, y),
                            size=Vector3(x=diameter, y=diameter, z=diameter),
                            color=_color(rgb),
                        )
                    ],
                    lines=[
                        LinePrimitive(
                            type=LinePrimitiveLineType.LineLoop,
                            pose=_pose(x, y),
                            thickness=2.0,
                            scale_invariant=True,
                            points=self._rings[k],
                            color=Color(r=0.9, g=0.1, b=0.1, a=1.0)
                            if violation
                            else _color(rgb, 0.6),
                        )
                    ],
                    arrows=arrows,
                    texts=[
                        TextPrimitive(
                            pose=_pose(x, y, diameter),
                            billboard=True,
                            font_size=14.0,
                            scale_invariant=True,
                            color=_color(rgb),
                            text=name,
                        )
                    ],
                )
            )
            entities.append(
                SceneEntity(
                    timestamp=stamp,
                    frame_id=WORLD_FRAME,
                    id=f"{name}/trail",
                    lines=[
                        LinePrimitive(
                            type=LinePrimitiveLineType.LineStrip,
                            pose=_pose(0, 0),
                            thickness=2.0,
                            scale_invariant=True,
                            points=[self._trail[k][i] for i in trail],
                            color=_color(rgb, 0.5),
                        )
                    ],
                )
            )
            entities.append(
                SceneEntity(
                    timestamp=stamp,
                    frame_id=WORLD_FRAME,
                    id=f"{name}/goal",
                    cylinders=[
                        CylinderPrimitive(
                            pose=_pose(gx, gy, -0.1),
                            size=Vector3(x=4.0, y=4.0, z=0.2),
                            bottom_scale=1.0,
                            top_scale=1.0,
                            color=_color(rgb, 0.5),
                        )
                    ],
                    texts=[
                        TextPrimitive(
                            pose=_pose(gx, gy, 2.0),
                            billboard=True,
                            font_size=12.0,
                            scale_invariant=True,
                            color=_color(rgb),
                            text=f"goal of {name}",
                        )
                    ],
                )
            )
        return SceneUpdate(entities=entities)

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

    def _write_result(self, result: EpisodeResult) -> None:
        history = result.learner.get("history") if isinstance(result.learner, dict) else None
        if isinstance(history, list) and history:
            channel = Channel(
                "/learner/iterations",
                schema=_LEARNER_SCHEMA,
                message_encoding="json",
                context=self._context,
            )
            for k, entry in enumerate(history):
                row = _jsonable(entry) if isinstance(entry, dict) else {"value": _jsonable(entry)}
                row.setdefault("iteration", k)
                row.setdefault("time", 0.0)
                channel.log(row, log_time=0)
        summary = _jsonable(result.to_dict())
        text = json.dumps(summary, indent=2)
        record = {"json": text}
        for key, value in summary.items():
            if isinstance(value, (bool, int, float, str)) and key != "json":
                record[key] = json.dumps(value)
        self._writer.write_metadata("mtepp.summary", record)
        now = _ns(datetime.datetime.now(datetime.timezone.utc).timestamp())
        self._writer.attach(
            log_time=_ns(result.duration),
            create_time=now,
            name="summary.json",
            media_type="application/json",
            data=text.encode(),
        )


# --- reader ---------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class LoggedRun:
    """A run read back from an MCAP log by :func:`read_log`.

    Attributes
    ----------
    problem : TeamProblem
    trajectory : Trajectory
        The same arrays as :attr:`EpisodeResult.trajectory` (``K + 1`` samples; ``inputs`` has
        one row per logged control period).
    summary : dict or None
        The JSON of ``mtepp run --json``; ``None`` for an interrupted run.
    learner_history : list of dict
        One dict per learner iteration (empty when none was logged).
    status : {"complete", "interrupted"}
    command : list of str
    scenario_name : str
    scenario_text : str or None
        The scenario file as attached.
    topics : dict of str to int
        Message count per topic.
    """

    problem: TeamProblem
    trajectory: Trajectory
    summary: dict | None
    learner_history: list[dict]
    status: str
    command: list[str]
    scenario_name: str
    scenario_text: str | None
    topics: dict[str, int] = field(default_factory=dict)


def read_log(path: str | Path) -> LoggedRun:
    """Read an MCAP log written by :class:`McapLogger` back into arrays.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    LoggedRun

    Raises
    ------
    LogError
        If the file is missing, is not MCAP, or was not written by :class:`McapLogger`.
    """
    path = Path(path)
    if not path.is_file():
        raise LogError(f"log {path}: no such file")
    json_topics: dict[str, list[dict]] = {}
    counts: dict[str, int] = {}
    try:
        with path.open("rb") as stream:
            reader = make_reader(stream)
            metadata = {record.name: dict(record.metadata) for record in reader.iter_metadata()}
            attachments = {a.name: a.data for a in reader.iter_attachments()}
            for _schema_record, channel, message in reader.iter_messages(log_time_order=True):
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
                if channel.message_encoding == "json":
                    json_topics.setdefault(channel.topic, []).append(json.loads(message.data))
    except LogError:
        raise
    except Exception as exc:  # the mcap reader raises several types for a bad file
        raise LogError(f"log {path}: not a readable MCAP file ({exc})") from exc
    if "mtepp.problem" not in metadata:
        raise LogError(
            f"log {path}: no 'mtepp.problem' metadata; not written by mtepp "
            "(write one with `mtepp run FILE --mcap OUT.mcap`)"
        )
    problem = problem_from_json(metadata["mtepp.problem"]["json"])
    run = metadata.get("mtepp.run", {})
    summary_record = metadata.get("mtepp.summary")
    summary = json.loads(summary_record["json"]) if summary_record else None
    scenario_path = Path(run.get("scenario_path", ""))
    scenario_bytes = attachments.get(scenario_path.name)
    return LoggedRun(
        problem=problem,
        trajectory=_trajectory(problem, json_topics, path),
        summary=summary,
        learner_history=json_topics.get("/learner/iterations", []),
        status=run.get("status", "interrupted"),
        command=json.loads(run["command"]) if "command" in run else [],
        scenario_name=run.get("scenario", scenario_path.stem),
        scenario_text=scenario_bytes.decode() if scenario_bytes is not None else None,
        topics=counts,
    )


def _trajectory(problem: TeamProblem, topics: dict[str, list[dict]], path: Path) -> Trajectory:
    names = problem.robot_names
    states = [topics.get(f"/robots/{name}/state", []) for name in names]
    samples = min(len(s) for s in states)
    if samples == 0:
        raise LogError(f"log {path}: no robot states logged")
    periods = min(len(topics.get(f"/robots/{name}/input", [])) for name in names)
    periods = min(periods, samples - 1)

    def stack(key: str) -> np.ndarray:
        return (
            np.array(
                [[[row[key]["x"], row[key]["y"]] for row in robot[:samples]] for robot in states]
            )
            .transpose(1, 0, 2)
            .reshape(samples, len(names), 2)
        )

    inputs = (
        np.array(
            [
                [
                    [row["u"]["x"], row["u"]["y"]]
                    for row in topics[f"/robots/{name}/input"][:periods]
                ]
                for name in names
            ]
        )
        .transpose(1, 0, 2)
        .reshape(periods, len(names), 2)
    )
    keys = [pair_key(problem, pair) for pair in problem.pairs]
    separation_rows = topics.get("/team/separations", [])[:samples]
    cost_rows = topics.get("/team/cost", [])[:samples]
    return Trajectory(
        times=np.array([row["time"] for row in states[0][:samples]]),
        positions=stack("position"),
        velocities=stack("velocity"),
        ground_velocities=stack("ground_velocity"),
        wind=stack("wind"),
        inputs=inputs,
        separations=np.array(
            [[row["pairs"][key] for key in keys] for row in separation_rows], dtype=float
        ).reshape(len(separation_rows), len(keys)),
        cost_terms=np.array(
            [[row["time_term"], row["energy"], row["collision"]] for row in cost_rows], dtype=float
        ).reshape(len(cost_rows), 3),
    )

"""Reading an mtepp MCAP log back into arrays: :func:`read_log` (what ``mtepp replay`` calls).

The topics and records it reads are those :class:`~harness.log.McapLogger` writes (listed in
:mod:`harness.log`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.reader import make_reader

from harness.log_format import pair_key, problem_from_json
from harness.runner import Trajectory
from mtepp.problem import TeamProblem

__all__ = ["LogError", "LoggedRun", "read_log"]


class LogError(ValueError):
    """A file is not a readable mtepp MCAP log."""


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
    """Read an MCAP log written by :class:`~harness.log.McapLogger` back into arrays.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    LoggedRun

    Raises
    ------
    LogError
        If the file is missing, is not MCAP, or was not written by :class:`~harness.log.McapLogger`.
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

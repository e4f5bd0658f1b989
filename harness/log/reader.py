"""Reading an mtepp MCAP log back into arrays: :func:`read_log` (what ``mtepp replay`` calls).

The topics and records it reads are those :class:`~harness.log.writer.McapLogger` writes (listed in
:mod:`harness.log.writer`).

The file is read linearly, record by record (``mcap.stream_reader.StreamReader``), not through
the summary at its end, so a log cut short (the run killed by ``kill -9``, a full disk) reads up
to its last complete chunk: the :class:`LoggedRun` then says ``status="truncated"`` and
``truncated_at``, the time of its last complete sample.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.exceptions import EndOfFile, RecordLengthLimitExceeded
from mcap.records import Attachment, Channel, Footer, Message, Metadata
from mcap.stream_reader import StreamReader

from harness.log.format import pair_key, problem_from_json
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
        The JSON of ``mtepp run --json``; ``None`` for an interrupted or truncated run.
    learner_history : list of dict
        One dict per learner iteration (empty when none was logged).
    status : {"complete", "interrupted", "truncated"}
        ``truncated``: the file ends without MCAP's footer (the writer was killed); only the
        samples up to its last complete chunk are there.
    command : list of str
        Empty for a truncated log (the run record is written at the end).
    scenario_name : str
    scenario_text : str or None
        The scenario file as attached.
    topics : dict of str to int
        Message count per topic.
    truncated_at : float or None
        For a truncated log, the time (s) of the last sample read; else ``None``.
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
    truncated_at: float | None = None


def read_log(path: str | Path) -> LoggedRun:
    """Read an MCAP log written by :class:`~harness.log.writer.McapLogger` back into arrays.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    LoggedRun

    Raises
    ------
    LogError
        If the file is missing, is not MCAP, or was not written by
        :class:`~harness.log.writer.McapLogger`.
    """
    path = Path(path)
    if not path.is_file():
        raise LogError(f"log {path}: no such file")
    json_topics: dict[str, list[tuple[int, dict]]] = {}
    counts: dict[str, int] = {}
    metadata: dict[str, dict[str, str]] = {}
    attachments: dict[str, bytes] = {}
    channels: dict[int, Channel] = {}
    complete = False
    try:
        with path.open("rb") as stream:
            # no record is longer than the file: a longer one is the chunk being written when the
            # writer stopped (its length is filled in when the chunk ends)
            size = max(path.stat().st_size, 1)
            records = StreamReader(stream, record_size_limit=size).records
            try:
                for record in records:
                    if isinstance(record, Channel):
                        channels[record.id] = record
                    elif isinstance(record, Message):
                        channel = channels[record.channel_id]
                        counts[channel.topic] = counts.get(channel.topic, 0) + 1
                        if channel.message_encoding == "json":
                            row = json.loads(record.data)
                            json_topics.setdefault(channel.topic, []).append((record.log_time, row))
                    elif isinstance(record, Metadata):
                        metadata[record.name] = dict(record.metadata)
                    elif isinstance(record, Attachment):
                        attachments[record.name] = record.data
                    elif isinstance(record, Footer):
                        complete = True
            except (EndOfFile, RecordLengthLimitExceeded, struct.error):  # cut short
                pass
    except Exception as exc:  # the mcap reader raises several types for a bad file
        raise LogError(f"log {path}: not a readable MCAP file ({exc})") from exc
    if not complete and "mtepp.problem" not in metadata:
        raise LogError(
            f"log {path}: not a readable MCAP file (it ends after {path.stat().st_size} bytes, "
            "before the problem record: cut short as the run started, or not an mtepp log)"
        )
    if not complete and not any(topic.endswith("/state") for topic in counts):
        raise LogError(
            f"log {path}: cut short before its first sample was flushed (the run was stopped "
            "within its first simulated second); nothing to replay"
        )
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
    scenario_bytes = attachments.get(scenario_path.name) if run else None
    if scenario_bytes is None:  # a truncated log has no run record: the one XML attached
        xml = [data for name, data in attachments.items() if name.endswith(".xml")]
        scenario_bytes = xml[0] if len(xml) == 1 else None
    # per topic in log-time order (stable: equal times keep the order they were written in)
    topics = {
        topic: [row for _, row in sorted(rows, key=lambda item: item[0])]
        for topic, rows in json_topics.items()
    }
    trajectory = _trajectory(problem, topics, path)
    status = run.get("status", "interrupted") if complete else "truncated"
    return LoggedRun(
        problem=problem,
        trajectory=trajectory,
        summary=summary,
        learner_history=topics.get("/learner/iterations", []),
        status=status,
        command=json.loads(run["command"]) if "command" in run else [],
        scenario_name=run.get("scenario", scenario_path.stem or _scenario_name(attachments)),
        scenario_text=scenario_bytes.decode() if scenario_bytes is not None else None,
        topics=counts,
        truncated_at=None if complete else float(trajectory.times[-1]),
    )


def _scenario_name(attachments: dict[str, bytes]) -> str:
    """The scenario's name from its attached file (``paper_three_robots.xml``), or ``run``."""
    names = [Path(name).stem for name in attachments if name.endswith(".xml")]
    return names[0] if len(names) == 1 else "run"


def _trajectory(problem: TeamProblem, topics: dict[str, list[dict]], path: Path) -> Trajectory:
    names = problem.robot_names
    states = [topics.get(f"/robots/{name}/state", []) for name in names]
    samples = min(len(s) for s in states)
    if samples == 0:
        raise LogError(f"log {path}: no robot states logged")
    # a log cut inside a sample: keep only the samples every topic has
    samples = min(
        samples,
        len(topics.get("/team/separations", [])) or samples,
        len(topics.get("/team/cost", [])) or samples,
    )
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

"""MCAP logs: written as the run goes, read back with the `mcap` reader, valid when interrupted."""

import json

import numpy as np
import pytest
from mcap.reader import make_reader

from harness.controllers import ControllerOptions, make_controller
from harness.log import McapLogger
from harness.log_reader import LogError, read_log
from harness.runner import RunSettings, run_episode
from harness.scenario import load_scenario

SCENARIO = "models/paper_three_robots.xml"


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    path = tmp_path_factory.mktemp("log") / "run.mcap"
    scenario = load_scenario(SCENARIO)
    logger = McapLogger(path, scenario, command=["mtepp", "run", SCENARIO])
    result = None
    try:
        result = run_episode(
            scenario,
            make_controller("pd", ControllerOptions()),
            settings=RunSettings(duration=5.0),
            rng=0,
            observers=[logger],
        )
    finally:
        logger.close(result)
    return path, scenario, result


def test_topics_counts_and_schemas(logged):
    path, scenario, result = logged
    samples = len(result.trajectory.times)  # control periods + 1
    with path.open("rb") as stream:
        summary = make_reader(stream).get_summary()
    channels = {c.topic: c for c in summary.channels.values()}
    counts = {
        channels_id.topic: summary.statistics.channel_message_counts[channels_id.id]
        for channels_id in summary.channels.values()
    }
    names = scenario.problem.robot_names
    for name in names:
        assert counts[f"/robots/{name}/state"] == samples
        assert counts[f"/robots/{name}/input"] == samples - 1
    for topic in ("/team/separations", "/team/cost", "/scene", "/tf"):
        assert counts[topic] == samples
    assert summary.schemas[channels["/scene"].schema_id].name == "foxglove.SceneUpdate"
    assert summary.schemas[channels["/tf"].schema_id].name == "foxglove.FrameTransforms"
    state = summary.schemas[channels[f"/robots/{names[0]}/state"].schema_id]
    assert state.encoding == "jsonschema" and state.name == "mtepp.RobotState"
    assert "/learner/iterations" not in channels  # the PD controller has no history


def test_messages_carry_the_result(logged):
    path, _, result = logged
    run = read_log(path)
    trajectory = result.trajectory
    for key in (
        "times",
        "positions",
        "velocities",
        "ground_velocities",
        "wind",
        "inputs",
        "separations",
        "cost_terms",
    ):
        np.testing.assert_array_equal(
            getattr(run.trajectory, key), getattr(trajectory, key), err_msg=key
        )
    assert run.status == "complete"
    assert run.summary["J_team"] == pytest.approx(result.j_team)
    assert run.command == ["mtepp", "run", SCENARIO]
    assert run.scenario_text.startswith("<!--") and "robot_1" in run.scenario_text
    np.testing.assert_array_equal(run.problem.goals, load_scenario(SCENARIO).problem.goals)


def test_metadata_and_attachments(logged):
    path, _, result = logged
    with path.open("rb") as stream:
        reader = make_reader(stream)
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        attachments = {a.name: a for a in reader.iter_attachments()}
    assert metadata["mtepp.run"]["status"] == "complete"
    assert json.loads(metadata["mtepp.summary"]["json"])["controller"] == "pd"
    assert json.loads(attachments["summary.json"].data)["violations"] == 0
    assert attachments["paper_three_robots.xml"].media_type == "application/xml"


def test_interrupted_run_leaves_a_readable_file(tmp_path):
    path = tmp_path / "cut.mcap"
    scenario = load_scenario(SCENARIO)
    logger = McapLogger(path, scenario, command=["test"])

    def stop(sample):
        if sample.index == 12:
            raise KeyboardInterrupt

    result = None
    with pytest.raises(KeyboardInterrupt):
        try:
            result = run_episode(
                scenario,
                make_controller("pd", ControllerOptions()),
                settings=RunSettings(duration=5.0),
                observers=[logger, stop],
            )
        finally:
            logger.close(result)
    run = read_log(path)
    assert run.status == "interrupted" and run.summary is None
    assert len(run.trajectory.times) == 13 and len(run.trajectory.inputs) == 12


def test_learner_history_becomes_a_channel(tmp_path, logged):
    _, scenario, result = logged
    history = [
        {
            "iteration": k,
            "weight_change": 10.0**-k,
            "accepted": k != 1,
            "cost": 100.0 - k,
            "weights": np.arange(3.0),
        }
        for k in range(4)
    ]
    faked = type(result)(**{**result.__dict__, "learner": {"mode": "irl", "history": history}})
    path = tmp_path / "learned.mcap"
    logger = McapLogger(path, scenario, command=["test"])
    logger.close(faked)
    with path.open("rb") as stream:
        rows = [
            json.loads(m.data)
            for _, _, m in make_reader(stream).iter_messages(topics=["/learner/iterations"])
        ]
    assert [r["iteration"] for r in rows] == [0, 1, 2, 3]
    assert rows[1]["accepted"] is False and rows[2]["weights"] == [0.0, 1.0, 2.0]
    # no samples were logged, so there is nothing to read back as a trajectory
    with pytest.raises(LogError, match="no robot states"):
        read_log(path)


def test_not_a_log_is_a_clear_error(tmp_path):
    bogus = tmp_path / "bogus.mcap"
    bogus.write_bytes(b"not mcap at all")
    with pytest.raises(LogError, match="not a readable MCAP"):
        read_log(bogus)
    with pytest.raises(LogError, match="no such file"):
        read_log(tmp_path / "missing.mcap")

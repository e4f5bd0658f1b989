"""MCAP logs: written as the run goes, read back with the `mcap` reader, valid when interrupted."""

import json

import numpy as np
import pytest
from mcap.reader import make_reader

from harness.controllers import ControllerOptions, make_controller
from harness.log.reader import LogError, read_log
from harness.log.writer import McapLogger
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
    path, _, _result = logged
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
    with pytest.raises(KeyboardInterrupt):  # noqa: PT012 - the finally that closes the log is under test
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


# --- a log cut at any moment replays up to its last flushed second ---------------------------
def test_a_log_cut_at_any_byte_reads_up_to_its_cut_or_says_why_not(tmp_path, logged):
    path, _, result = logged
    data = path.read_bytes()
    full = len(result.trajectory.times)
    cut_file = tmp_path / "cut.mcap"
    read = 0
    for cut in range(0, len(data), max(1, len(data) // 97)):
        cut_file.write_bytes(data[:cut])
        try:
            run = read_log(cut_file)
        except LogError as exc:
            message = str(exc)
            assert "\n" not in message
            assert "before the problem record" in message or "before its first sample" in message
            continue
        read += 1
        trajectory = run.trajectory
        samples = len(trajectory.times)
        assert run.status == "truncated"
        assert run.summary is None or samples == full  # cut while closing: the summary is in
        assert run.truncated_at == trajectory.times[-1]
        assert len(trajectory.separations) == len(trajectory.cost_terms) == samples <= full
        assert len(trajectory.inputs) == samples - 1
        assert np.array_equal(trajectory.positions, result.trajectory.positions[:samples])
    assert read > 50  # most cuts hold some flushed seconds


def test_the_logger_flushes_every_simulated_second(tmp_path):
    from harness.log.writer import FLUSH_INTERVAL

    path = tmp_path / "open.mcap"
    scenario = load_scenario(SCENARIO)
    logger = McapLogger(path, scenario, command=["test"])
    try:
        run_episode(
            scenario,
            make_controller("pd", ControllerOptions()),
            settings=RunSettings(duration=3.5),
            observers=[logger],
        )
        run = read_log(path)  # before close: what a kill -9 now would leave
    finally:
        logger.close(None)
    assert FLUSH_INTERVAL == 1.0
    assert run.status == "truncated"
    assert run.truncated_at == pytest.approx(3.0)
    assert read_log(path).status == "interrupted"  # and closed: complete and valid


def test_sigterm_stops_the_run_and_the_log_closes_cleanly(tmp_path):
    import os
    import signal

    from harness.log.writer import Terminated

    before = signal.getsignal(signal.SIGTERM)
    path = tmp_path / "term.mcap"
    scenario = load_scenario(SCENARIO)
    logger = McapLogger(path, scenario, command=["test"])

    def terminate(sample):
        if sample.index == 30:
            os.kill(os.getpid(), signal.SIGTERM)

    result = None
    with pytest.raises(Terminated):  # noqa: PT012 - the finally that closes the log is under test
        try:
            result = run_episode(
                scenario,
                make_controller("pd", ControllerOptions()),
                settings=RunSettings(duration=5.0),
                observers=[logger, terminate],
            )
        finally:
            logger.close(result)
    assert signal.getsignal(signal.SIGTERM) == before  # restored on close
    assert issubclass(Terminated, KeyboardInterrupt)
    with path.open("rb") as stream:
        assert make_reader(stream).get_summary().statistics.message_count > 0
    run = read_log(path)
    assert run.status == "interrupted" and run.truncated_at is None
    assert 31 <= len(run.trajectory.times) < 101


def _start_logged_run(path):
    import os
    import subprocess
    import sys
    import time

    command = [sys.executable, "-m", "harness.cli", "run", SCENARIO, "--duration", "2000"]
    process = subprocess.Popen(
        [*command, "--mcap", str(path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": os.getcwd()},
    )
    deadline = time.monotonic() + 120  # a guard against a hang, not a timing
    while time.monotonic() < deadline and process.poll() is None:
        try:
            if read_log(path).trajectory.times[-1] >= 3.0:
                return process
        except LogError:
            pass
        time.sleep(0.2)
    process.kill()
    raise AssertionError(f"the run never logged 3 s: {process.communicate()}")


def _replay(path, plots):
    import subprocess
    import sys

    return subprocess.run(
        [sys.executable, "-m", "harness.cli", "replay", str(path), "--plots", str(plots)],
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.mark.slow
def test_a_run_killed_with_sigkill_replays_up_to_its_last_flushed_second(tmp_path):
    import signal

    from mcap.exceptions import EndOfFile, RecordLengthLimitExceeded
    from mcap.stream_reader import StreamReader

    path = tmp_path / "killed.mcap"
    process = _start_logged_run(path)
    process.send_signal(signal.SIGKILL)
    process.communicate(timeout=60)
    assert process.returncode == -signal.SIGKILL
    run = read_log(path)
    assert run.status == "truncated" and run.truncated_at >= 3.0
    done = _replay(path, tmp_path / "plots")
    assert done.returncode == 0, done.stderr
    assert f"truncated at t = {run.truncated_at:.2f} s" in done.stdout
    assert "Traceback" not in done.stdout + done.stderr
    assert (tmp_path / "plots" / "trajectories.png").stat().st_size > 0
    # mcap's own linear reader reads every record up to the cut: the chunk that was being
    # written (its length a placeholder) or, if the kill fell between two chunks, the file's end
    with path.open("rb") as stream:
        records = StreamReader(stream, record_size_limit=path.stat().st_size).records
        with pytest.raises((RecordLengthLimitExceeded, EndOfFile)):
            for _ in records:
                pass


@pytest.mark.slow
def test_a_run_stopped_with_sigterm_leaves_a_complete_valid_file(tmp_path):
    import signal

    path = tmp_path / "terminated.mcap"
    process = _start_logged_run(path)
    process.send_signal(signal.SIGTERM)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 143  # 128 + SIGTERM, like a shell
    assert err.strip().endswith("mtepp: terminated") and "Traceback" not in out + err
    with path.open("rb") as stream:
        reader = make_reader(stream)  # the summary at the end: a complete MCAP file
        assert reader.get_summary().statistics.message_count > 0
        assert sum(1 for _ in reader.iter_messages()) > 0
    run = read_log(path)
    assert run.status == "interrupted" and run.truncated_at is None
    assert run.trajectory.times[-1] >= 3.0
    done = _replay(path, tmp_path / "plots")
    assert done.returncode == 0 and "truncated" not in done.stdout
    assert "Traceback" not in done.stdout + done.stderr

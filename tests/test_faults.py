"""Faults (harness.faults): each changes exactly what it says, is drawn from the run's seed,
is recorded, and bad specs are refused with one line and exit status 2."""

from __future__ import annotations

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness.cli import main
from harness.controllers import ControllerOptions, make_controller
from harness.faults import FaultError, parse_fault, parse_faults
from harness.runner import RunSettings, run_episode
from harness.scenario import load_scenario
from harness.suite import SuiteConfig, read_results, run_suite
from harness.suite.runs import drawn_faults
from mtepp.pd import PDController

ROOT = Path(__file__).resolve().parents[1]
PAPER = "models/paper_three_robots.xml"
SHORT = RunSettings(duration=10.0)


@pytest.fixture(scope="module")
def paper():
    return load_scenario(ROOT / PAPER)


class _Recording(PDController):
    """The PD baseline that keeps every observation it gets (and, given ``constant``, returns
    that input instead of its own)."""

    def __init__(self, constant: np.ndarray | None = None) -> None:
        super().__init__()
        self.seen = []
        self.commanded = []
        self.constant = constant

    def act(self, observation):
        self.seen.append(observation)
        u = super().act(observation) if self.constant is None else self.constant.copy()
        self.commanded.append(np.array(u))
        return u


def _run(scenario, faults=(), controller=None, seed=3, settings=SHORT):
    controller = controller or _Recording()
    result = run_episode(scenario, controller, faults=faults, rng=seed, settings=settings)
    return result, controller


# --- parsing --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "text",
    [
        "noise:position=0.5,velocity=0.1",
        "noise:0.5",
        "bias:position=1,velocity=0.05",
        "latency:2",
        "drop:probability=0.1",
        "degrade:0.7",
        "degrade:strength=0.7,robot=2",
        "stop:start=10,end=40,mode=hold",
        "stop:10,40,robot=1",
        "stop",
    ],
)
def test_every_example_parses_and_its_canonical_form_parses_back(text):
    spec = parse_fault(text)
    assert parse_fault(spec.canonical) == spec


def test_defaults_are_filled_in():
    assert parse_fault("noise:0.5").params == {"position": 0.5, "velocity": 0.0}
    assert parse_fault("stop:start=5").params == {
        "start": 5.0,
        "end": 5.0,
        "robot": None,
        "mode": "drift",
    }
    assert parse_fault("latency:2").params == {"periods": 2}
    assert parse_fault("degrade:0.7,robot=random").params["robot"] is None


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("wobble:1", "unknown fault 'wobble' in 'wobble:1' (known: noise, bias, latency"),
        ("noise:sigma=1", "fault 'noise:sigma=1': unknown argument 'sigma' (noise takes"),
        ("noise:position=abc", "position must be a number; got 'abc'"),
        ("noise:inf", "position must be finite; got 'inf'"),
        ("noise:-0.5", "position = -0.5 is out of range: [0, 1000]"),
        ("latency:1.5", "periods must be a whole number in [0, 1000]; got 1.5"),
        ("latency", "missing periods (latency takes periods; e.g. 'latency:2')"),
        ("drop:1.5", "probability = 1.5 is out of range: [0, 1]"),
        ("degrade:strength=1.2", "strength = 1.2 is out of range: [0, 1]"),
        ("degrade:0.7,robot=0", "robot must be a whole number in [1, 1000000]; got 0"),
        ("degrade:0.7,strength=0.5", "argument 'strength' given twice"),
        ("stop:start=20,end=10", "end 10 s is before start 20 s"),
        ("stop:mode=sleep", "mode must be drift or hold; got 'sleep'"),
        ("stop:robot=1,5", "positional argument '5' after a key=value one"),
        ("latency:1,2", "too many arguments: 2 given, at most 1"),
    ],
)
def test_a_bad_spec_is_refused_naming_the_fix(text, message):
    with pytest.raises(FaultError) as caught:
        parse_fault(text)
    assert message in str(caught.value)
    assert "e.g. '" in str(caught.value)  # every message shows a spec that works


def test_a_robot_the_scenario_does_not_have_is_refused_before_the_run(paper):
    with pytest.raises(FaultError, match=r"robot 4 is out of range: scenario 'paper_three_robots'"):
        run_episode(paper, _Recording(), faults=["degrade:0.7,robot=4"], settings=SHORT)


# --- no fault, or a fault that changes nothing, changes nothing -----------------------------
def test_zero_noise_no_latency_and_full_strength_give_the_run_without_faults(paper):
    plain, seen_plain = _run(paper)
    null = ["noise:0,0", "bias:0,0", "latency:0", "drop:0", "degrade:1,robot=2"]
    faulty, seen_faulty = _run(paper, null)
    for name in plain.trajectory.__dataclass_fields__:
        assert np.array_equal(getattr(plain.trajectory, name), getattr(faulty.trajectory, name))
    assert plain.j_team == faulty.j_team and plain.safety == faulty.safety
    assert [o.time for o in seen_plain.seen] == [o.time for o in seen_faulty.seen]
    record, faulty_record = plain.to_dict(), faulty.to_dict()
    assert "faults" not in record  # a run without faults keeps the record it always had
    assert [f["spec"] for f in faulty_record.pop("faults")] == null
    for key in ("wall_time_s",):
        record.pop(key), faulty_record.pop(key)
    assert record == faulty_record


def test_the_fault_stream_leaves_the_wind_and_the_controllers_streams_alone(paper):
    plain, _ = _run(paper, settings=RunSettings(duration=2.0))
    with_stop, _ = _run(paper, ["stop:start=70,end=75"], settings=RunSettings(duration=2.0))
    assert np.array_equal(plain.trajectory.positions, with_stop.trajectory.positions)


# --- each fault changes exactly what it says ------------------------------------------------
def test_noise_adds_gaussian_errors_of_the_given_sigma_to_what_the_controller_sees(paper):
    result, controller = _run(paper, ["noise:position=0.5,velocity=0.1"])
    truth = result.trajectory
    periods = len(controller.seen)
    seen_positions = np.array([o.positions for o in controller.seen])
    seen_velocities = np.array([o.velocities for o in controller.seen])
    position_errors = seen_positions - truth.positions[:periods]
    velocity_errors = seen_velocities - truth.velocities[:periods]
    assert position_errors.size == periods * 6 > 1000
    assert abs(position_errors.std() - 0.5) < 0.05 and abs(position_errors.mean()) < 0.05
    assert abs(velocity_errors.std() - 0.1) < 0.01 and abs(velocity_errors.mean()) < 0.01
    # per robot and axis, independent between them
    correlation = np.corrcoef(position_errors.reshape(periods, 6).T)
    assert np.all(np.abs(correlation[~np.eye(6, dtype=bool)]) < 0.15)
    # the time and the cost integral are not touched; the record keeps the truth
    assert [o.time for o in controller.seen] == truth.times[:periods].tolist()
    assert not np.array_equal(seen_positions, truth.positions[:periods])


def test_bias_is_a_constant_offset_per_robot_recorded_in_the_record(paper):
    result, controller = _run(paper, ["bias:position=2,velocity=0.2"])
    truth = result.trajectory
    periods = len(controller.seen)
    offsets = np.array([o.positions for o in controller.seen]) - truth.positions[:periods]
    drawn = np.array(result.faults[0]["position_bias"])
    assert np.allclose(offsets, drawn[None], atol=1e-9)
    velocity_offsets = (
        np.array([o.velocities for o in controller.seen]) - truth.velocities[:periods]
    )
    assert np.allclose(velocity_offsets, np.array(result.faults[0]["velocity_bias"]), atol=1e-12)
    assert np.all(np.abs(drawn) > 0) and drawn.shape == (3, 2)


def test_latency_hands_the_controller_the_observation_of_k_periods_ago(paper):
    result, controller = _run(paper, ["latency:2"])
    truth = result.trajectory
    for k, observation in enumerate(controller.seen):
        source = max(k - 2, 0)
        assert observation.time == truth.times[source]
        assert np.array_equal(observation.positions, truth.positions[source])
        assert np.array_equal(observation.velocities, truth.velocities[source])


def test_dropped_observations_are_replaced_by_the_last_one_that_arrived(paper):
    result, controller = _run(paper, ["drop:0.3"])
    truth = result.trajectory
    times = [o.time for o in controller.seen]
    fresh = [t == truth.times[k] for k, t in enumerate(times)]
    for k in range(1, len(times)):
        assert fresh[k] or controller.seen[k] is controller.seen[k - 1]
    dropped = len(fresh) - sum(fresh)
    assert result.faults[0]["dropped"] == dropped
    assert abs(dropped / len(fresh) - 0.3) < 0.06


def test_degrade_scales_one_robots_inputs_after_the_bound_check(paper):
    constant = np.array([[1.0, 0.0], [0.0, -1.0], [-1.0, 1.0]])  # at the bound U_M = 1
    settings = RunSettings(duration=2.0)
    plain, _ = _run(paper, controller=_Recording(constant), settings=settings)
    weak, _ = _run(paper, ["degrade:0.7,robot=2"], _Recording(constant), settings=settings)
    assert np.array_equal(weak.trajectory.inputs[:, [0, 2]], plain.trajectory.inputs[:, [0, 2]])
    assert np.allclose(weak.trajectory.inputs[:, 1], 0.7 * constant[1])
    # the robot's own acceleration is 0.7 of the commanded one (B = 1 / mass)
    gained = weak.trajectory.velocities[-1] - weak.trajectory.velocities[0]
    expected = plain.trajectory.velocities[-1] - plain.trajectory.velocities[0]
    assert np.allclose(gained[1], 0.7 * expected[1], atol=1e-9)
    assert np.allclose(gained[[0, 2]], expected[[0, 2]], atol=1e-12)
    assert weak.faults[0]["robot"] == 2 and weak.faults[0]["robot_drawn"] is False


def test_a_stopped_robot_drifts_with_zero_input_from_the_period_it_stops_in(paper):
    result, _ = _run(paper, ["stop:start=3,end=6,robot=1"])
    fault = result.faults[0]
    assert 3 <= fault["time"] <= 6
    period = 0.05
    assert fault["time"] <= fault["stopped_at"] < fault["time"] + period + 1e-9
    trajectory = result.trajectory
    stopped = int(round(fault["stopped_at"] / period))
    assert np.all(trajectory.inputs[stopped:, 0] == 0)
    assert np.any(trajectory.inputs[:stopped, 0] != 0)
    # no input: its own velocity stays what it was, and the wind carries it
    own = trajectory.velocities[stopped:, 0]
    assert np.allclose(own, own[0], atol=1e-9)
    assert np.allclose(trajectory.ground_velocities[stopped:, 0], own[0] + [2.0, 2.0], atol=1e-9)


def test_a_stopped_robot_with_mode_hold_stays_where_it_stopped(paper):
    result, _ = _run(paper, ["stop:start=3,end=6,robot=3,mode=hold"])
    fault = result.faults[0]
    trajectory = result.trajectory
    stopped = int(round(fault["stopped_at"] / 0.05))
    where = trajectory.positions[stopped:, 2]
    assert np.allclose(where, where[0], atol=1e-9)
    assert np.all(trajectory.inputs[stopped:, 2] == 0)
    assert np.linalg.norm(trajectory.positions[stopped, 2] - trajectory.positions[0, 2]) > 0.1


def test_the_stopped_robot_and_its_time_are_drawn_from_the_seed(paper):
    specs = parse_faults(["stop:start=10,end=40", "degrade:0.7"])
    names = paper.problem.robot_names
    draws = {seed: drawn_faults(tuple(s.text for s in specs), seed, names) for seed in range(12)}
    assert drawn_faults(("stop:start=10,end=40",), 5, names)[0] == draws[5][0]  # reproducible
    robots = {d[0]["robot"] for d in draws.values()} | {d[1]["robot"] for d in draws.values()}
    assert robots == {1, 2, 3}
    assert all(10 <= d[0]["time"] <= 40 for d in draws.values())
    result, _ = _run(paper, [s.text for s in specs], seed=5, settings=RunSettings(duration=1.0))
    assert result.faults[0]["robot"] == draws[5][0]["robot"]
    assert result.faults[0]["time"] == draws[5][0]["time"]
    assert result.faults[1]["robot"] == draws[5][1]["robot"]


# --- the command line -----------------------------------------------------------------------
def _mtepp(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "harness.cli", *argv],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
    )


@pytest.mark.parametrize(
    "command",
    [
        ["run", PAPER],
        ["montecarlo", PAPER, "--runs", "1", "--disturbance", "none"],
    ],
)
@pytest.mark.parametrize(
    ("fault", "message"),
    [
        ("wobble:1", "unknown fault 'wobble'"),
        ("latency:two", "periods must be a number; got 'two'"),
        ("noise:position=-1", "position = -1 is out of range"),
    ],
)
def test_the_commands_refuse_a_bad_fault_in_one_line(command, fault, message, tmp_path):
    out = ["--out", str(tmp_path / "s")] if command[0] == "montecarlo" else []
    done = _mtepp(*command, "--fault", fault, *out)
    assert done.returncode == 2
    last = done.stderr.strip().splitlines()[-1]  # argparse: the usage, then one error line
    assert last.startswith(f"mtepp {command[0]}: error: argument --fault: ")
    assert message in last and "e.g. '" in last
    assert "Traceback" not in done.stdout + done.stderr
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize(
    "command",
    [["run", PAPER], ["montecarlo", PAPER, "--runs", "1", "--disturbance", "none"]],
)
def test_the_commands_refuse_a_robot_out_of_range_before_running(command, tmp_path):
    out = ["--out", str(tmp_path / "s")] if command[0] == "montecarlo" else []
    done = _mtepp(*command, "--fault", "stop:robot=7", *out)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "mtepp: error: fault 'stop:robot=7': robot 7 is out of range: scenario "
        "'paper_three_robots' has robots 1..3 (robot_1, robot_2, robot_3); use robot=1..3 or "
        "leave it out to draw one per run"
    ]
    assert "Traceback" not in done.stdout
    assert not (tmp_path / "s").exists()


def test_run_prints_and_records_what_was_drawn(tmp_path, capsys):
    out = tmp_path / "run.json"
    argv = ["run", PAPER, "--controller", "pd", "--duration", "5", "--json", str(out)]
    assert main([*argv, "--fault", "degrade:0.7", "--fault", "stop:start=1,end=2,robot=3"]) == 0
    printed = capsys.readouterr().out
    record = json.loads(out.read_text())
    degrade, stop = record["faults"]
    assert f"fault degrade:0.7 ({degrade['robot_name']}, drawn)" in printed
    assert stop["robot_name"] == "robot_3" and 1 <= stop["time"] <= 2
    assert f"stops at {stop['time']:.2f} s, stopped at {stop['stopped_at']:.2f} s" in printed


# --- suites ---------------------------------------------------------------------------------
def test_a_suite_draws_faults_per_run_records_them_and_replays_them(tmp_path):
    config = SuiteConfig(
        scenario=PAPER,
        runs=3,
        disturbance="random-constant:max_speed=2",
        controller="pd",
        duration=5.0,
        faults=("degrade:0.7", "stop:start=1,end=4,mode=hold"),
    )
    summary = run_suite(config, out=tmp_path, workers=1)
    assert summary["suite"]["faults"] == [
        "degrade:strength=0.7,robot=random",
        "stop:start=1.0,end=4.0,robot=random,mode=hold",
    ]
    records = read_results(tmp_path / "results.jsonl")
    assert [len(r["faults"]) for r in records] == [3 * [2]][0]
    assert len({(r["faults"][1]["robot"], r["faults"][1]["time"]) for r in records}) == 3
    assert "--fault degrade:0.7 --fault stop:start=1,end=4,mode=hold" in records[0]["reproduce"]
    # the reproduce command gives the run again, faults included
    again = tmp_path / "again.json"
    argv = records[1]["reproduce"].split()[1:]
    assert main([*argv, "--json", str(again)]) == 0
    replayed = json.loads(again.read_text())
    assert replayed["faults"] == records[1]["faults"]
    assert replayed["J_team"] == records[1]["J_team"]


def test_a_suite_without_faults_keeps_its_identity():
    plain = SuiteConfig(scenario=PAPER, runs=1, disturbance="none")
    assert "faults" not in plain.identity("0" * 64)
    faulty = SuiteConfig(scenario=PAPER, runs=1, disturbance="none", faults=["latency:2"])
    assert faulty.identity("0" * 64)["faults"] == ["latency:periods=2"]
    with pytest.raises(FaultError, match="unknown fault 'x'"):
        SuiteConfig(scenario=PAPER, runs=1, disturbance="none", faults=("x",))


def test_the_controller_under_faults_keeps_the_contract(paper):
    # |u| <= U_M is checked on the controller's output; a degraded motor is not the controller's
    result = run_episode(
        paper,
        make_controller("pd", ControllerOptions()),
        faults=["degrade:0.5,robot=1"],
        rng=0,
        settings=SHORT,
    )
    assert np.max(np.abs(result.trajectory.inputs[:, 0])) <= 0.5 + 1e-12


class _Exploding(PDController):
    name = "exploding"

    def act(self, observation):
        if observation.time >= 1.0:
            raise ZeroDivisionError("the controller divided by zero")
        return super().act(observation)


def test_an_error_record_carries_the_faults_the_run_drew(tmp_path, monkeypatch, paper):
    from harness.controllers import CONTROLLERS

    monkeypatch.setitem(CONTROLLERS, "exploding", lambda options: _Exploding())
    faults = ("stop:start=1,end=30", "degrade:0.5")
    config = SuiteConfig(
        scenario=PAPER, runs=2, disturbance="none", controller="exploding", faults=faults
    )
    run_suite(config, out=tmp_path, workers=1)
    for record in read_results(tmp_path / "results.jsonl"):
        assert record["status"] == "error"
        drawn = drawn_faults(faults, record["seed"], paper.problem.robot_names)
        assert record["faults"] == drawn
        assert "--fault stop:start=1,end=30 --fault degrade:0.5" in record["reproduce"]


def test_the_pytest_fixture_takes_faults(tmp_path):
    test_file = tmp_path / "test_user_faults.py"
    test_file.write_text(
        "def test_suite(mtepp_suite):\n"
        "    suite = mtepp_suite('models/paper_three_robots.xml', runs=1, duration=3.0,\n"
        "                        disturbance='none', controller='pd', workers=1,\n"
        "                        fault=['latency:2', 'degrade:0.7,robot=1'])\n"
        "    (record,) = suite.records\n"
        "    assert [f['kind'] for f in record['faults']] == ['latency', 'degrade']\n"
        "    assert suite.summary['suite']['faults'][0] == 'latency:periods=2'\n"
        "    one = mtepp_suite('models/paper_three_robots.xml', runs=1, duration=1.0,\n"
        "                      disturbance='none', controller='pd', workers=1, fault='drop:0.5')\n"
        "    assert one.records[0]['faults'][0]['kind'] == 'drop'\n"
    )
    from importlib.metadata import entry_points

    registered = any(ep.value == "harness.pytest_plugin" for ep in entry_points(group="pytest11"))
    plugin = [] if registered else ["-p", "harness.pytest_plugin"]
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *plugin]
        + [str(test_file), "--rootdir", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0 and "1 passed" in done.stdout, done.stdout + done.stderr


# --- the user page --------------------------------------------------------------------------
DOC = ROOT / "docs" / "faults.md"


def test_the_pages_syntax_table_is_the_parsers():
    from harness.faults.spec import _KINDS

    rows = re.findall(r"^\| `([a-z]+)` \| (.*?) \|", DOC.read_text(), re.M)
    assert [kind for kind, _ in rows] == list(_KINDS)
    for kind, arguments in rows:
        shown = arguments.strip("`") if arguments.startswith("`") else arguments
        assert shown == _KINDS[kind].signature, kind


def test_the_pages_error_examples_are_what_the_command_prints():
    examples = re.findall(r"^\$ mtepp (.*)\n(.*)$", DOC.read_text(), re.M)
    assert len(examples) == 2
    for command, expected in examples:
        done = _mtepp(*shlex.split(command))
        assert done.returncode == 2
        assert done.stderr.strip().splitlines()[-1] == expected
        assert "Traceback" not in done.stderr

"""The stop barrier (``--stop-barrier``): room to brake should a neighbour stop dead."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from harness.cli import main
from harness.controllers import ControllerOptions, make_controller
from harness.runner import RunSettings, run_episode
from harness.scenario import load_scenario
from harness.suite import SuiteConfig, read_results, run_suite
from harness.suite.runs import run_seed
from mtepp.irl.obstacle_term import stopping_speed
from mtepp.irl.pair_term import PairTermError
from mtepp.irl.stop_barrier import StopBarrier, apply_stop_barrier, stop_excess
from mtepp.irl.team import TeamConfig, TeamIRLController

PAIRS = np.array([[0, 1]])
EDGE = np.array([33.0])
ACCEL = np.array([1.0, 1.0])


def _excess(position_1, velocity_0, barrier=None):
    barrier = StopBarrier() if barrier is None else barrier
    positions = np.array([[0.0, 0.0], position_1])
    velocities = np.array([velocity_0, [0.0, 0.0]])
    rows, excess, normal = stop_excess(positions, velocities, PAIRS, EDGE, ACCEL, barrier)
    assert rows.tolist() == [0, 1]
    return excess, normal


def test_dead_ahead_the_excess_is_the_speed_above_the_stopping_profile() -> None:
    # 50 m ahead at 8 m/s: swerving 33 m in 50/8 s needs 1.7 a_max (the gate is open), and
    # the robot can stop from c_max(50 - 33) only
    excess, normal = _excess([50.0, 0.0], [8.0, 0.0])
    limit, _ = stopping_speed(np.array(17.0), 1.0, StopBarrier().reaction_time)
    assert excess[0] == pytest.approx(8.0 - float(limit), rel=1e-12)
    assert 2.5 < excess[0] < 2.8
    assert excess[1] == 0.0  # the neighbour does not move
    assert normal[0].tolist() == [-1.0, 0.0]  # from the neighbour to the robot


def test_a_robot_that_passes_wide_slow_or_away_is_not_braked() -> None:
    assert _excess([50.0, 40.0], [8.0, 0.0])[0][0] == 0.0  # the ray misses by 40 m > D
    assert _excess([50.0, 0.0], [-8.0, 0.0])[0][0] == 0.0  # moving away
    assert _excess([50.0, 0.0], [4.0, 0.0])[0][0] == 0.0  # slow enough to stop in time
    # far ahead: a swerve of 33 m in 200/8 s needs 0.1 a_max, below the gate
    assert _excess([200.0, 0.0], [8.0, 0.0])[0][0] == 0.0


def test_the_barrier_removes_the_push_towards_the_neighbour_and_brakes() -> None:
    arguments = np.array([[1.0, 0.3], [0.2, 0.2]])
    barrier = StopBarrier()

    def applied(parked: list[bool]) -> np.ndarray:
        return apply_stop_barrier(
            arguments,
            np.array([[0.0, 0.0], [50.0, 0.0]]),
            np.array([[8.0, 0.0], [0.0, 0.0]]),
            PAIRS,
            EDGE,
            ACCEL,
            barrier,
            parked=np.array(parked),
            input_gain=np.ones((2, 2)),
            input_weight=np.full((2, 2), 0.5),
        )

    out = applied([False, False])
    excess = _excess([50.0, 0.0], [8.0, 0.0])[0][0]
    # the part towards the neighbour (+x) removed in full (excess above hold_speed), the part
    # across it in proportion to (s - hold_speed) / (brake_only_above - hold_speed), then the
    # push K s / (2 R) backwards
    across = (excess - barrier.hold_speed) / (barrier.brake_only_above - barrier.hold_speed)
    assert 0.8 < across < 0.9
    assert out[0] == pytest.approx([-0.5 * barrier.price * excess / 0.5, 0.3 * (1 - across)])
    assert out[1].tolist() == [0.2, 0.2]  # the still neighbour is left alone
    assert np.array_equal(applied([True, False]), arguments)  # a parked robot holds its goal


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("braking", 0.0, "StopBarrier.braking must be in (0, 1]; got 0.0"),
        ("margin", -1.0, "StopBarrier.margin must be a number >= 0; got -1.0"),
        ("reaction_time", 0.0, "StopBarrier.reaction_time must be a positive number; got 0.0"),
        (
            "brake_only_above",
            0.2,
            "StopBarrier.brake_only_above must be above hold_speed (0.5 m/s; inf: never); got 0.2",
        ),
    ],
)
def test_bad_settings_are_refused_by_name(field: str, value: float, message: str) -> None:
    with pytest.raises(PairTermError) as caught:
        StopBarrier(**{field: value})
    assert str(caught.value) == message


@pytest.mark.slow
def test_a_robot_that_stops_dead_in_the_crossing_is_not_approached_inside_r_s() -> None:
    # run 21 of the 40-run stop-hold suite on the crossing (bench/faults.py, seed 0): robot 2
    # stops dead in the middle at 18.35 s while robot 4 closes on it at 7.5 m/s from 50 m
    scenario = load_scenario("models/four_robot_crossing.xml")
    fault = ["stop:start=10,end=40,mode=hold"]
    settings = RunSettings(duration=30.0)
    results = {}
    for on in (False, True):
        controller = make_controller("irl", ControllerOptions(stop_barrier=on))
        results[on] = run_episode(
            scenario,
            controller,
            disturbance="random-constant:max_speed=2",
            faults=fault,
            settings=settings,
            rng=run_seed(0, 21),
        )
    assert results[True].faults[0]["robot_name"] == "robot_2"
    assert 18 < results[True].faults[0]["stopped_at"] < 19
    assert results[True].safety.min_separation >= 30.0
    assert results[False].safety.min_separation < 30.0  # why the barrier is there


@pytest.mark.slow
def test_a_robot_that_stops_and_drifts_is_not_approached_inside_r_s() -> None:
    # run 15 of the 40-run stop-drift suite on the crossing (bench/faults.py, seed 0): robot 3
    # stops responding at 14.2 s and drifts with the wind; robot 4, parked at its goal, leaves
    # the swerving to it by the yield rule and is drifted into at 53 s without the barrier
    scenario = load_scenario("models/four_robot_crossing.xml")
    results = {}
    for on in (False, True):
        results[on] = run_episode(
            scenario,
            make_controller("irl", ControllerOptions(stop_barrier=on)),
            disturbance="random-constant:max_speed=2",
            faults=["stop:start=10,end=40"],
            settings=RunSettings(duration=60.0),
            rng=run_seed(0, 15),
        )
    assert results[True].faults[0]["robot_name"] == "robot_3"
    assert results[True].safety.min_separation >= 30.0
    assert results[False].safety.min_separation < 30.0
    assert results[False].safety.worst_pair == ("robot_3", "robot_4")


@pytest.mark.slow
def test_a_parked_robot_steps_aside_from_a_neighbour_that_coasts_into_it() -> None:
    # run 196 of a 200-run stop-drift suite on the crossing (seed 2) with the barrier: robot 1
    # stops responding at 23.4 s and coasts at 6.3 m/s past robot 2's goal, where robot 2
    # parks at 37 s; without `evade` the yield rule leaves the swerving to robot 1
    scenario = load_scenario("models/four_robot_crossing.xml")
    results = {}
    for evade in (False, True):
        controller = TeamIRLController(team=TeamConfig(stop_barrier=StopBarrier(evade=evade)))
        results[evade] = run_episode(
            scenario,
            controller,
            disturbance="random-constant:max_speed=2",
            faults=["stop:start=10,end=40"],
            settings=RunSettings(duration=48.0),
            rng=run_seed(2, 196),
        )
    assert results[False].safety.min_separation < 25.0
    assert results[False].safety.worst_pair == ("robot_1", "robot_2")
    assert results[True].safety.min_separation >= 30.0


def test_the_flag_reaches_the_learner_and_its_record(tmp_path) -> None:
    out = tmp_path / "run.json"
    argv = ["run", "models/paper_three_robots.xml", "--duration", "3", "--json", str(out)]
    assert main([*argv, "--stop-barrier"]) == 0
    learner = json.loads(out.read_text())["learner"]
    assert learner["stop_barrier"] == {
        **vars(StopBarrier()),
        "reference_safety_distance": None,
    }
    assert main(argv) == 0
    assert "stop_barrier" not in json.loads(out.read_text())["learner"]


def test_the_flag_is_refused_for_controllers_that_do_not_learn(capsys) -> None:
    argv = ["run", "models/paper_three_robots.xml", "--controller", "pd", "--stop-barrier"]
    assert main([*argv, "--duration", "1"]) == 2
    assert "--stop-barrier applies to the learning controller only, not to 'pd'" in (
        capsys.readouterr().err
    )


def test_a_suite_records_the_flag_and_replays_it(tmp_path) -> None:
    config = SuiteConfig(
        scenario="models/paper_three_robots.xml",
        runs=1,
        disturbance="none",
        duration=2.0,
        stop_barrier=True,
    )
    run_suite(config, out=tmp_path / "on", workers=1)
    suite = json.loads((tmp_path / "on" / "suite.json").read_text())
    assert suite["stop_barrier"] is True
    (record,) = read_results(tmp_path / "on" / "results.jsonl")
    assert record["reproduce"].endswith("--stop-barrier")
    assert "stop_barrier" in record["learner"]
    # a suite without it keeps the identity it always had
    run_suite(replace(config, stop_barrier=False), out=tmp_path / "off", workers=1)
    assert "stop_barrier" not in json.loads((tmp_path / "off" / "suite.json").read_text())


def test_the_pair_term_and_the_barrier_find_the_neighbours_once_per_period() -> None:
    from mtepp.problem import TeamProblem

    problem = TeamProblem(
        starts=[[0.0, 0.0], [60.0, 5.0], [30.0, 80.0]],
        goals=[[120.0, 0.0], [-60.0, 5.0], [30.0, -80.0]],
    )
    controller = TeamIRLController(team=TeamConfig(stop_barrier=StopBarrier()))
    controller.reset(problem, rng=0)
    law = controller.law
    calls = []
    find = law.neighbours.within_range
    law.neighbours.within_range = lambda positions: calls.append(1) or find(positions)
    z = np.array([[-120.0, 0.0, 6.0, 0.0], [120.0, 0.0, -6.0, 0.0], [0.0, 160.0, 0.0, -5.0]])
    once = law(z, 1.0, probing=False)
    assert len(calls) == 1
    z2 = z + [[6.0, 0.0, 0.0, 0.0], [-6.0, 0.0, 0.0, 0.0], [0.0, -5.0, 0.0, 0.0]]
    moved = law(z2, 2.0, probing=False)
    assert len(calls) == 2  # new positions: found again
    law._range_cache = None
    assert np.array_equal(law(z2, 2.0, probing=False), moved)
    assert not np.array_equal(once, moved)

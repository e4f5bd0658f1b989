"""The FCL safety monitor against brute-force numpy distances and a scripted trajectory."""

from __future__ import annotations

import itertools
import json
import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from harness.world.safety import SafetyError, SafetyMonitor
from harness.world.safety_report import SafetyReport, Violation


def brute_force(positions: np.ndarray, radii: np.ndarray) -> dict[tuple[int, int], float]:
    """Every pair's surface separation, by a plain loop."""
    return {
        (i, j): math.dist(positions[i], positions[j]) - radii[i] - radii[j]
        for i, j in itertools.combinations(range(len(positions)), 2)
    }


def names(n: int) -> list[str]:
    return [f"robot_{k + 1}" for k in range(n)]


def check_one_sample(positions: np.ndarray, radii: np.ndarray, safety_distance: float) -> None:
    n = len(positions)
    monitor = SafetyMonitor(names(n), radii, safety_distance)
    got = monitor.update(0.0, positions)
    truth = brute_force(positions, radii)
    want = min(truth.values())
    assert got == pytest.approx(want, abs=1e-9)
    report = monitor.report(1.0)
    assert report.min_separation == pytest.approx(want, abs=1e-9)
    worst = tuple(int(name.split("_")[1]) - 1 for name in report.worst_pair)
    assert truth[worst] == pytest.approx(want, abs=1e-9)
    assert report.worst_time == 0.0
    violating = {pair for pair, separation in truth.items() if separation < safety_distance}
    reported = {
        tuple(int(name.split("_")[1]) - 1 for name in violation.pair)
        for violation in report.violations
    }
    assert reported == violating
    for violation in report.violations:
        pair = tuple(int(name.split("_")[1]) - 1 for name in violation.pair)
        assert violation.min_separation == pytest.approx(truth[pair], abs=1e-9)
        assert (violation.start, violation.end) == (0.0, 1.0)


@pytest.mark.parametrize("n_robots", [2, 3, 5, 10])
@pytest.mark.parametrize("with_radii", [False, True])
def test_matches_brute_force_on_random_configurations(n_robots: int, with_radii: bool) -> None:
    rng = np.random.default_rng(n_robots * 10 + with_radii)
    for _ in range(150):
        scale = rng.choice([1.0, 30.0, 200.0])
        positions = rng.uniform(-scale, scale, (n_robots, 2))
        if rng.random() < 0.3:  # coincident robots: overlap
            positions[-1] = positions[0]
        radii = rng.uniform(0.0, 5.0, n_robots) if with_radii else np.zeros(n_robots)
        check_one_sample(positions, radii, safety_distance=float(rng.uniform(0.5, 40.0)))


@settings(max_examples=200, deadline=None)
@given(
    data=st.data(),
    n_robots=st.integers(2, 10),
    safety_distance=st.sampled_from([1.0, 2.5, 30.0]),
)
def test_matches_brute_force_on_a_grid(data, n_robots: int, safety_distance: float) -> None:
    # integer grid points make coincident robots and separations of exactly r_s common
    coordinates = st.integers(-6, 6).map(float)
    positions = np.array(
        data.draw(
            st.lists(st.tuples(coordinates, coordinates), min_size=n_robots, max_size=n_robots)
        )
    )
    radii = np.array(
        data.draw(st.lists(st.sampled_from([0.0, 0.5, 1.0]), min_size=n_robots, max_size=n_robots))
    )
    check_one_sample(positions, radii, safety_distance)


def test_many_steps_track_the_running_minimum() -> None:
    rng = np.random.default_rng(7)
    n = 8
    monitor = SafetyMonitor(names(n), np.full(n, 0.5), 30.0)
    positions = rng.uniform(0.0, 200.0, (n, 2))
    best = math.inf
    for step in range(400):
        positions = positions + rng.normal(0.0, 2.0, (n, 2))
        got = monitor.update(step * 0.01, positions)
        want = min(brute_force(positions, np.full(n, 0.5)).values())
        assert got == pytest.approx(want, abs=1e-9)
        best = min(best, want)
    assert monitor.report(4.0).min_separation == pytest.approx(best, abs=1e-9)


def test_surface_distance_with_radii() -> None:
    monitor = SafetyMonitor(["a", "b"], np.array([1.0, 2.0]), 30.0)
    assert monitor.update(0.0, np.array([[0.0, 0.0], [6.0, 8.0]])) == pytest.approx(7.0)
    assert monitor.update(0.1, np.array([[0.0, 0.0], [1.0, 0.0]])) == pytest.approx(-2.0)


def test_violation_intervals_on_a_scripted_trajectory() -> None:
    # a stays at the origin, b moves along x, c stays far away; r_s = 10
    separations = [20, 15, 8, 5, 9, 12, 7, 7, 11, 20, 3]
    monitor = SafetyMonitor(["a", "b", "c"], np.zeros(3), 10.0)
    for step, separation in enumerate(separations):
        positions = np.array([[0.0, 0.0], [float(separation), 0.0], [500.0, 500.0]])
        assert monitor.update(float(step), positions) == pytest.approx(separation)
    report = monitor.report(10.5)
    assert report.violations == (
        Violation(("a", "b"), start=2.0, end=5.0, min_separation=5.0),
        Violation(("a", "b"), start=6.0, end=8.0, min_separation=7.0),
        Violation(("a", "b"), start=10.0, end=10.5, min_separation=3.0),
    )
    assert report.violations[0].duration == 3.0
    assert report.min_separation == 3.0
    assert report.worst_pair == ("a", "b")
    assert report.worst_time == 10.0
    assert report.worst_margin == -7.0
    assert report.safety_distance == 10.0


def test_simultaneous_violations_are_ordered_by_start_then_pair() -> None:
    monitor = SafetyMonitor(["a", "b", "c"], np.zeros(3), 10.0)
    monitor.update(0.0, np.array([[0.0, 0.0], [100.0, 0.0], [105.0, 0.0]]))  # b-c close
    monitor.update(1.0, np.array([[0.0, 0.0], [5.0, 0.0], [7.0, 0.0]]))  # all three close
    monitor.update(2.0, np.array([[0.0, 0.0], [50.0, 0.0], [100.0, 0.0]]))  # none
    report = monitor.report(3.0)
    assert [(v.pair, v.start, v.end) for v in report.violations] == [
        (("b", "c"), 0.0, 2.0),
        (("a", "b"), 1.0, 2.0),
        (("a", "c"), 1.0, 2.0),
    ]
    assert report.violations[0].min_separation == 2.0
    assert report.worst_pair == ("b", "c") and report.worst_time == 1.0


def test_exactly_at_the_safety_distance_is_not_a_violation() -> None:
    monitor = SafetyMonitor(["a", "b"], np.zeros(2), 10.0)
    monitor.update(0.0, np.array([[0.0, 0.0], [10.0, 0.0]]))
    report = monitor.report(1.0)
    assert report.violations == ()
    assert report.worst_margin == 0.0


def test_report_is_json_ready() -> None:
    monitor = SafetyMonitor(["a", "b"], np.zeros(2), 10.0)
    monitor.update(0.0, np.array([[0.0, 0.0], [4.0, 3.0]]))
    data = monitor.report(2.0).to_dict()
    assert json.loads(json.dumps(data)) == {
        "min_separation": 5.0,
        "worst_pair": ["a", "b"],
        "worst_time": 0.0,
        "safety_distance": 10.0,
        "worst_margin": -5.0,
        "violations": [{"pair": ["a", "b"], "start": 0.0, "end": 2.0, "min_separation": 5.0}],
    }


def test_one_robot_has_no_pairs() -> None:
    monitor = SafetyMonitor(["solo"], np.zeros(1), 30.0)
    assert monitor.update(0.0, np.array([[1.0, 2.0]])) == math.inf
    report = monitor.report(1.0)
    assert report == SafetyReport(math.inf, None, None, 30.0, ())
    assert report.worst_margin == math.inf
    data = report.to_dict()
    assert data["min_separation"] is None and data["worst_margin"] is None
    json.dumps(data, allow_nan=False)


def test_report_before_any_sample() -> None:
    report = SafetyMonitor(["a", "b"], np.zeros(2), 30.0).report(0.0)
    assert report.min_separation == math.inf and report.violations == ()


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"radii": np.zeros(3)}, "radii must have shape (2,)"),
        ({"radii": np.array([0.0, -1.0])}, "radii must be finite and >= 0"),
        ({"radii": np.array([0.0, np.nan])}, "radii must be finite and >= 0"),
        ({"safety_distance": 0.0}, "safety_distance must be a positive finite number"),
        ({"safety_distance": -3.0}, "safety_distance must be a positive finite number"),
        ({"safety_distance": math.inf}, "safety_distance must be a positive finite number"),
        ({"names": ["a", "a"]}, "names must be unique"),
        ({"names": ["a", 2]}, "names must be strings"),
    ],
)
def test_bad_construction_raises_a_clear_error(kwargs: dict, fragment: str) -> None:
    arguments = {"names": ["a", "b"], "radii": np.zeros(2), "safety_distance": 30.0, **kwargs}
    with pytest.raises(SafetyError, match="got") as error:
        SafetyMonitor(**arguments)
    assert fragment in str(error.value)
    assert isinstance(error.value, ValueError)


@pytest.mark.parametrize(
    ("positions", "fragment"),
    [
        (np.zeros((3, 2)), "positions must have shape (2, 2)"),
        (np.zeros((2, 3)), "positions must have shape (2, 2)"),
        (np.zeros(4), "positions must have shape (2, 2)"),
        (np.array([[0.0, 0.0], [np.inf, 0.0]]), "positions must be finite"),
    ],
)
def test_bad_positions_raise_a_clear_error(positions: np.ndarray, fragment: str) -> None:
    monitor = SafetyMonitor(["a", "b"], np.zeros(2), 30.0)
    with pytest.raises(SafetyError, match="got") as error:
        monitor.update(0.0, positions)
    assert fragment in str(error.value)


def test_time_must_not_go_backwards() -> None:
    monitor = SafetyMonitor(["a", "b"], np.zeros(2), 30.0)
    monitor.update(1.0, np.zeros((2, 2)))
    monitor.update(1.0, np.zeros((2, 2)))  # repeated time is fine
    with pytest.raises(SafetyError, match=re.escape("time must not decrease; got 0.5 after 1.0")):
        monitor.update(0.5, np.zeros((2, 2)))
    with pytest.raises(SafetyError, match="end_time must be finite and not before"):
        monitor.report(0.5)
    with pytest.raises(SafetyError, match="time must be finite"):
        monitor.update(math.nan, np.zeros((2, 2)))

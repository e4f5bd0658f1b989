"""The pair term's horizon (``PairTerm.horizon``): conflicts further ahead than it are not
priced, nearer ones fully, and in between the barrier and its gradient are weighted, the weight
held fixed in the gradient."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mtepp.irl.pair_term import PairTerm, PairTermError, pair_values

GOALS = np.array([[400.0, 0.0], [-400.0, 0.0]])
PAIRS = np.array([[0, 1]])


def _head_on(gap, term):
    """Two robots ``gap`` m apart closing head-on at 10 m/s (``t* = gap / 10`` s), 5 m off axis;
    the constant-velocity pair term (the stop prediction: ``test_pair_stopping.py``)."""
    term = replace(term, stop_at_goals=False)
    positions = np.array([[0.0, 0.0], [gap, 5.0]])
    velocities = np.array([[5.0, 0.0], [-5.0, 0.0]])
    return pair_values(
        positions,
        velocities,
        GOALS,
        PAIRS,
        np.array([30.0 + term.margin]),
        term,
        acceleration=np.array([2.0]),
    )


def _smoothstep(x):
    c = min(max(x, 0.0), 1.0)
    return c * c * (3 - 2 * c)


@pytest.mark.parametrize("gap", [80.0, 150.0, 180.0, 230.0])
def test_the_horizon_weights_the_barrier_and_its_gradient(gap):
    plain = PairTerm(urgency_price=0.0, range=1000.0, horizon=float("inf"))
    near = PairTerm(urgency_price=0.0, range=1000.0, horizon=20.0, horizon_fade=10.0)
    value, dv = _head_on(gap, plain)
    assert value[0] > 0 and np.any(dv != 0)
    n2 = 10.0**2 + plain.speed_floor**2
    weight = _smoothstep((20.0 - gap * 10.0 / n2) / 10.0)  # t* = p.q / |q|^2
    got, dv_near = _head_on(gap, near)
    assert got[0] == pytest.approx(weight * value[0], rel=1e-12, abs=1e-15)
    np.testing.assert_allclose(dv_near, weight * dv, rtol=1e-12, atol=1e-15)
    if gap <= 100:  # 8 s ahead: fully priced
        assert weight == 1
    if gap >= 200:  # 23 s ahead: beyond the horizon
        assert got[0] == 0 and np.all(dv_near == 0)


def test_the_horizon_leaves_the_urgency_term():
    urgent = PairTerm(price=0.0, urgency_price=1.0, range=1000.0)
    with_horizon = PairTerm(price=0.0, urgency_price=1.0, range=1000.0, horizon=1.0)
    a, b = _head_on(60.0, urgent), _head_on(60.0, with_horizon)
    assert a[0][0] > 0
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


@pytest.mark.parametrize("bad", [0.0, -5.0, float("nan")])
def test_a_horizon_that_is_not_a_positive_time_is_refused(bad):
    with pytest.raises(PairTermError, match=r"PairTerm\.horizon must be a positive number"):
        PairTerm(horizon=bad)


def test_an_infinite_horizon_is_the_barrier_without_one():
    term = PairTerm(horizon=float("inf"))
    assert term.horizon == float("inf")
    a = _head_on(230.0, term)
    b = _head_on(230.0, PairTerm(horizon=1e9))
    assert a[0][0] > 0 and a[0][0] == pytest.approx(b[0][0], rel=1e-12)


@pytest.mark.slow
def test_with_the_horizon_the_robot_passes_before_its_neighbour_parks(tmp_path):
    # generated_n5_s110 (bench/random_scenarios.py): priced 30 s ahead, robot 5 slowed for the
    # still-moving robot 4, which then parked near robot 5's path, and robot 5 went round the
    # parked robots the long way; within the horizon it keeps its speed and passes first
    from harness.runner import RunSettings, run_episode
    from harness.scenario import load_scenario
    from harness.scenario.generate import generate_scenario
    from mtepp.irl.team import TeamIRLController

    path = tmp_path / "generated_n5_s110.xml"
    path.write_text(generate_scenario(n_robots=5, seed=110))
    scenario = load_scenario(path)
    result = run_episode(scenario, TeamIRLController(), settings=RunSettings(duration=150.0), rng=0)
    assert all(result.arrived) and not result.safety.violations
    assert result.arrival_times[4] < 60.0  # 101 s round the parked robots without the horizon
    assert result.learner["pair_term"]["plan_periods"] == 0  # no way round needed
    trip = np.linalg.norm(scenario.problem.starts[4] - scenario.problem.goals[4])
    path_length = np.sum(np.linalg.norm(np.diff(result.trajectory.positions[:, 4], axis=0), axis=1))
    assert path_length < 1.05 * trip

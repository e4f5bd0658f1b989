"""The team learner: pair-term geometry and gradients, shares, the safety filter,
a head-on pass with the wind unknown, and the paper's scenario in the MuJoCo harness."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from mtepp.irl.controller import run_exact_episode
from mtepp.irl.pair_term import (
    SCALED_LENGTHS,
    SCALED_PRICES,
    conflict_geometry,
    crossing_shares,
    pair_values,
    responsibility,
)
from mtepp.irl.team import PairTerm, PairTermError, SafetyFilter, TeamConfig, TeamIRLController
from mtepp.problem import TeamProblem

ROOT = Path(__file__).resolve().parents[1]


def _random_pairs(seed: int, n: int = 5):
    rng = np.random.default_rng(seed)
    positions = rng.uniform(-40, 40, (n, 2))
    velocities = rng.normal(0, 4, (n, 2))
    goals = rng.uniform(-100, 100, (n, 2))
    pairs = np.array(np.triu_indices(n, 1)).T
    return positions, velocities, goals, pairs


def test_closest_approach_matches_brute_force():
    p = np.array([[100.0, 5.0], [-30.0, 40.0], [10.0, 0.0]])
    q = np.array([[-10.0, 0.0], [3.0, -4.0], [2.0, 1.0]])  # closing, closing, opening
    t_star, d2, q_perp, *_ = conflict_geometry(p, q, speed_floor=1e-9)
    t = np.linspace(0, 100, 200001)
    for k in range(3):
        dist = np.linalg.norm(p[k][None] + q[k][None] * t[:, None], axis=1)
        assert np.sqrt(d2[k]) == pytest.approx(dist.min(), abs=1e-3)
    assert t_star[0] == pytest.approx(10.0)
    assert t_star[2] < 0 and np.sqrt(d2[2]) == pytest.approx(np.hypot(10, 0))
    # q_perp > 0: robot i keeps j on its left (both keep right)
    assert q_perp[0] > 0


ACCELERATION = 2.0  # m/s^2, two robots with |u| <= 1 and unit gain


def _values(positions, velocities, goals, pairs, outer, term):
    """The constant-velocity pair term (a function of ``q`` alone, one gradient): these tests
    are of that form; the stop prediction is tested in ``test_pair_stopping.py``."""
    term = replace(term, stop_at_goals=False)
    return pair_values(
        positions,
        velocities,
        goals,
        pairs,
        outer,
        term,
        acceleration=np.full(len(pairs), ACCELERATION),
    )


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize(("near_price", "urgency_price"), [(0.0, 0.0), (5.0, 0.0), (0.0, 150.0)])
def test_pair_gradient_matches_finite_differences(seed, near_price, urgency_price):
    positions, velocities, goals, pairs = _random_pairs(seed)
    term = PairTerm(  # no horizon: its weight is held fixed in the gradient (test_pair_horizon)
        range=120.0,
        range_fade=40.0,
        near_price=near_price,
        urgency_price=urgency_price,
        horizon=float("inf"),
        margin=24.0,  # the outer edge the test's R = 48 m was drawn for
    )
    outer = np.full(len(pairs), 48.0)
    values, dv = _values(positions, velocities, goals, pairs, outer, term)
    assert np.any(values > 0)
    h = 1e-6
    for robot, sign in ((0, 1.0), (1, -1.0)):  # dV/dg_j = -dV/dg_i: the term reads q = g_i - g_j
        for axis in range(2):
            numeric = np.zeros(len(pairs))
            for k in range(len(pairs)):
                one = pairs[k : k + 1]
                up, down = velocities.copy(), velocities.copy()
                up[one[0, robot], axis] += h
                down[one[0, robot], axis] -= h
                numeric[k] = (
                    _values(positions, up, goals, one, outer[k : k + 1], term)[0][0]
                    - _values(positions, down, goals, one, outer[k : k + 1], term)[0][0]
                ) / (2 * h)
            np.testing.assert_allclose(sign * dv[:, axis], numeric, rtol=1e-5, atol=1e-7)


def test_keep_right_breaks_head_on_symmetry():
    positions = np.array([[-100.0, 0.0], [100.0, 0.0]])
    velocities = np.array([[8.0, 0.0], [-8.0, 0.0]])
    goals = np.array([[150.0, 0.0], [-150.0, 0.0]])
    pairs = np.array([[0, 1]])
    _, dv = _values(positions, velocities, goals, pairs, np.array([48.0]), PairTerm())
    # eq. 15 descends V: robot 1 (moving +x) is pushed to -y (its right), robot 2 to +y
    assert -dv[0, 1] < 0 and dv[0, 1] > 0
    _, flat = _values(positions, velocities, goals, pairs, np.array([48.0]), PairTerm(bias=0.0))
    assert abs(flat[0, 1]) < 1e-9  # symmetric barrier: no side preferred exactly head-on


def test_pair_term_vanishes_at_goals_and_out_of_range():
    goals = np.array([[0.0, 0.0], [40.0, 0.0]])
    pairs = np.array([[0, 1]])
    still = np.zeros((2, 2))
    values, dv = _values(goals, still, goals, pairs, np.array([48.0]), PairTerm())
    assert values[0] == 0 and np.all(dv == 0)
    far = np.array([[0.0, 0.0], [400.0, 0.0]])
    values, _ = _values(
        far, np.array([[5.0, 0], [-5.0, 0]]), goals + 500, pairs, np.array([48.0]), PairTerm()
    )
    assert values[0] == 0


URGENT = PairTerm(price=0.0, urgency_price=1.0, margin=24.0)  # the urgency term alone
# r_s 30 m + radii 4 m + urgency margin 4 m: the urgency disc has radius 38 m; soft barrier 58 m
OUTER = np.array([58.0])


def _urgency(offset, relative_velocity):
    """Urgency value and robot i's push (-dV/dg_i) for a pair with robot j at rest at 0."""
    goals = np.array([[500.0, 0.0], [-500.0, 0.0]])
    positions = np.array([offset, [0.0, 0.0]], dtype=float)
    velocities = np.array([relative_velocity, [0.0, 0.0]], dtype=float)
    values, dv = _values(positions, velocities, goals, np.array([[0, 1]]), OUTER, URGENT)
    return values[0], -dv[0]


def test_urgency_is_the_acceleration_needed_over_the_acceleration_available():
    # robot i 100 m away closing at 5 m/s on a line that misses by 20 m: deficit 18 m; it would
    # enter the 38 m disc after (sqrt(100^2 - 20^2) - sqrt(38^2 - 20^2)) / 5 s (speed floor aside)
    offset, velocity = [np.sqrt(100**2 - 20**2), 20.0], [-5.0, 0.0]
    value, push = _urgency(offset, velocity)
    n2 = 25.0 + URGENT.speed_floor**2
    t_star = offset[0] * 5.0 / n2
    miss = np.sqrt(100**2 - n2 * t_star**2)
    t_in = t_star - np.sqrt(38**2 - miss**2) / np.sqrt(n2)
    ratio = 2 * (38 - miss) / (ACCELERATION * (t_in + URGENT.reaction_time) ** 2)
    assert value == pytest.approx(ratio**2, rel=1e-9)
    assert push[1] > 0 and push[0] > 0  # swerves away (+y) and brakes (+x against -x motion)
    later, _ = _urgency([np.sqrt(50**2 - 20**2), 20.0], velocity)
    assert later > value  # the same miss caught later is more urgent
    clear, _ = _urgency([np.sqrt(100**2 - 40**2), 40.0], velocity)
    assert clear == 0  # a miss wider than the disc costs nothing


def test_urgency_does_not_pull_a_side_by_side_pair_together():
    # Regression: timed by t*, two robots 24 m apart side by side and barely closing were pulled
    # together (t* grows with the closing speed when the relative speed is below the speed floor)
    for closing in (0.005, 0.02, 0.1, 0.5):
        value, push = _urgency([0.0, 24.0], [0.0, -closing])
        assert value > 0
        assert push[1] >= 0, closing  # robot i (above j) is pushed up or not at all


def test_responsibility_shares():
    errors = np.array([[0.0, 0.0], [200.0, 0.0], [150.0, 10.0]])
    pairs = np.array([[0, 1], [1, 2]])
    si, sj = responsibility(errors, pairs, 20.0)
    assert si[0] == pytest.approx(0.0, abs=1e-5) and sj[0] == pytest.approx(2.0, abs=1e-5)
    assert si[1] == pytest.approx(1.0) and sj[1] == pytest.approx(1.0)
    ones = responsibility(errors, pairs, 0.0)
    assert np.all(ones[0] == 1) and np.all(ones[1] == 1)


def test_the_stand_on_robot_of_a_crossing_is_relieved():
    # robot 0 heading east at the origin, robot 1 south-east of it heading north: robot 1 has
    # robot 0 on its left, robot 0 has robot 1 on its right, so robot 0 gives way
    positions = np.array([[0.0, 0.0], [40.0, -40.0], [0.0, 100.0], [100.0, 100.0]])
    velocities = np.array([[5.0, 0.0], [0.0, 5.0], [5.0, 0.0], [-5.0, 0.0]])
    pairs = np.array([[0, 1], [2, 3]])  # a crossing and a head-on pair
    ones = np.ones(2)
    si, sj = crossing_shares(positions, velocities, pairs, ones, ones, 0.8)
    # robot 1 stands on: b_1 = sin 135 deg = 0.707 (robot 0 on its left), b_0 = -0.707
    stand = 0.5
    assert sj[0] == pytest.approx(2 * (1 - 0.8 * stand) / (2 - 0.8 * stand))
    assert si[0] + sj[0] == pytest.approx(2.0) and si[0] > 1 > sj[0]
    assert (si[1], sj[1]) == (1.0, 1.0)  # head-on: no crossing, the shares as they were
    slow = velocities.copy()
    slow[1] = [0.0, 0.2]  # a robot below 1 m/s stands on only in proportion
    _, sj_slow = crossing_shares(positions, slow, pairs, ones, ones, 0.8)
    assert sj[0] < sj_slow[0] < 1.0
    assert crossing_shares(positions, velocities, pairs, ones, ones, 0.0) == (
        pytest.approx(ones),
        pytest.approx(ones),
    )
    with pytest.raises(PairTermError, match="give_way"):
        PairTerm(give_way=1.0)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("price", -1.0),
        ("bias", 1.0),
        ("range", 0.0),
        ("margin", np.nan),
        ("reference_safety_distance", 0.0),
        ("stop_within", 0.0),
        ("stop_within", np.nan),
        ("standing_side", -1.0),
        ("standing_side", np.inf),
    ],
)
def test_pair_term_validation(field, value):
    with pytest.raises(PairTermError, match=field):
        PairTerm(**{field: value})


def test_on_off_settings_refuse_anything_but_true_or_false():
    # a string "false" from a JSON or TOML file is truthy: it would switch the setting on
    from mtepp.irl.config import IRLConfig, IRLConfigError
    from mtepp.irl.policy_iteration import LearnerError, PolicyIterationConfig
    from mtepp.irl.stop_barrier import StopBarrier

    with pytest.raises(PairTermError, match=r"PairTerm.standing_side_urgency must be true or"):
        PairTerm(standing_side_urgency="false")
    with pytest.raises(IRLConfigError, match=r"IRLConfig.learn must be true or false; got 'no'"):
        IRLConfig(learn="no")
    with pytest.raises(PairTermError, match=r"TeamConfig.per_robot_acceptance.*got 1 \(int\)"):
        TeamConfig(per_robot_acceptance=1)
    with pytest.raises(LearnerError, match="adaptive_damping"):
        PolicyIterationConfig(adaptive_damping=None)
    with pytest.raises(PairTermError, match=r"StopBarrier\.evade"):
        StopBarrier(evade="yes")
    assert PairTerm(stop_at_goals=np.bool_(False)).stop_at_goals == False  # noqa: E712


def test_the_pair_term_lengths_are_unchanged_at_the_reference_safety_distance():
    term = PairTerm()
    at30 = term.at_safety_distance(30.0)
    for name in SCALED_LENGTHS + SCALED_PRICES:
        assert getattr(at30, name) == getattr(term, name)  # exactly: the factor is 1.0
    assert at30.reference_safety_distance is None
    assert at30.at_safety_distance(5.0) is at30  # absolute lengths stay as written
    absolute = PairTerm(reference_safety_distance=None)
    assert absolute.at_safety_distance(5.0) is absolute


def test_the_pair_term_lengths_scale_with_the_safety_distance():
    term = PairTerm()
    at5 = term.at_safety_distance(5.0)
    assert at5.margin == pytest.approx(4.0) and at5.urgency_margin == pytest.approx(4.0 / 6)
    assert at5.goal_gate == pytest.approx(5.0 / 6) and at5.yield_gate == pytest.approx(40.0 / 6)
    assert at5.near_margin == pytest.approx(1.0)
    assert (at5.range, at5.range_fade) == (250.0, 50.0)  # look-ahead distances, not scaled
    assert (at5.horizon, at5.horizon_fade) == (20.0, 10.0)  # times, not scaled
    assert at5.standing_side == pytest.approx(10.0 / 6) and at5.stop_within == 6.0
    at60 = term.at_safety_distance(60.0)
    assert at60.margin == 48.0 and at60.price == 36.0 and at60.range == 250.0
    assert at5.price == pytest.approx(3.0) and at5.near_price == 0.0  # weights scale too
    assert (at5.urgency_price, at5.reaction_time, at5.side_speed) == (150.0, 0.5, 1.5)
    with pytest.raises(PairTermError, match="safety_distance"):
        term.at_safety_distance(0.0)


def test_the_team_law_uses_the_lengths_for_the_problems_safety_distance():
    problem = TeamProblem(starts=[[0, 0], [40, 0]], goals=[[80, 0], [-40, 0]], safety_distance=5)
    controller = TeamIRLController()
    controller.reset(problem, rng=0)
    assert controller.law.pair == PairTerm().at_safety_distance(5.0)
    assert controller.law.neighbours._margin == pytest.approx(4.0)
    pair_term = controller.summary().details["pair_term"]
    assert pair_term["margin"] == pytest.approx(4.0) and pair_term["price"] == pytest.approx(3.0)
    assert "reference_safety_distance" not in pair_term  # the report gives metres as used


def test_team_config_validation():
    with pytest.raises(PairTermError, match="time_accounting"):
        TeamConfig(time_accounting="sum")  # type: ignore[arg-type]
    with pytest.raises(PairTermError, match="gain"):
        SafetyFilter(gain=0.0)


def test_safety_filter_stays_in_bounds_and_opens_the_gap():
    problem = TeamProblem(starts=[[0, 0], [31, 0]], goals=[[100, 0], [-100, 0]])
    u = np.array([[1.0, 0.0], [-1.0, 0.0]])
    ground = np.array([[3.0, 0.0], [-3.0, 0.0]])
    out, changed = SafetyFilter().apply(u, problem.starts, ground, problem, 0.05)
    assert changed
    assert np.all(np.abs(out) <= problem.input_bound)
    assert out[0, 0] < u[0, 0] and out[1, 0] > u[1, 0]  # both brake along the line of centres


HEAD_ON = TeamProblem(starts=[[-150, 0], [150, 0]], goals=[[150, 0], [-150, 0]])


def test_head_on_pass_keeps_safety_distance_with_wind_unknown():
    controller = TeamIRLController()
    out = run_exact_episode(HEAD_ON, controller, (0.0, 1.5), rng=0, duration=80.0)
    pos = out["rollout"].positions
    separation = np.linalg.norm(pos[:, 0] - pos[:, 1], axis=1)
    assert separation.min() >= HEAD_ON.safety_distance
    assert np.all(np.isfinite(out["arrival_times"]))
    assert out["max_abs_u"] <= 1.0
    summary = out["learner"]
    assert summary["time_cost"] == "per-robot"
    assert summary["pair_term"]["active_periods"] > 0
    assert summary["safety_filter"] is None


def test_without_pair_term_the_head_on_pair_collides():
    """The ablation floor: identical per-robot policies meet head-on."""
    controller = TeamIRLController(team=TeamConfig(pair=PairTerm(price=0.0)))
    out = run_exact_episode(HEAD_ON, controller, (0.0, 1.5), rng=0, duration=60.0)
    pos = out["rollout"].positions
    assert np.linalg.norm(pos[:, 0] - pos[:, 1], axis=1).min() < HEAD_ON.safety_distance


@pytest.mark.slow
def test_paper_scenario_arrives_without_violation_in_the_harness():
    from harness.runner import RunSettings, run_episode
    from harness.scenario import load_scenario

    scenario = load_scenario(ROOT / "models" / "paper_three_robots.xml")
    result = run_episode(
        scenario,
        TeamIRLController(),
        disturbance="constant:2,2",
        settings=RunSettings(duration=80.0),
        rng=0,
    )
    d = result.to_dict()
    assert d["all_arrived"], d["arrival_times"]
    assert d["violations"] == 0 and d["min_separation"] >= 30.0
    assert d["max_abs_u"] <= 1.0
    assert d["J_per_robot"] < 190.5 and d["J_team"] < 190.5
    assert d["learner"]["time_cost"] == "per-robot"


def test_one_robot_is_the_single_robot_learner():
    from mtepp.irl.controller import IRLController

    lone = TeamProblem(starts=[[185, 160]], goals=[[0, 0]])
    a = run_exact_episode(lone, IRLController(), (2.0, 2.0), rng=3, duration=20.0)
    b = run_exact_episode(lone, TeamIRLController(), (2.0, 2.0), rng=3, duration=20.0)
    np.testing.assert_allclose(a["rollout"].inputs, b["rollout"].inputs, atol=1e-9)


def test_team_accounting_is_reported_with_its_shares():
    problem = TeamProblem(
        starts=[[185, 160], [0, 160], [90, 150]], goals=[[0, 0], [185, 0], [0, 60]]
    )
    controller = TeamIRLController(team=TeamConfig(time_accounting="team"))
    out = run_exact_episode(problem, controller, (2.0, 2.0), rng=0, duration=3.0)
    summary = out["learner"]
    assert summary["time_cost"] == "team"
    assert controller.running_cost.time_cost == "team"
    assert sum(summary["time_shares"]) == pytest.approx(1.0)
    assert summary["team_time_s"] > 0


@pytest.mark.parametrize("wind", ["constant:0.1,0", "constant:-0.5,0.05", "constant:0,0"])
def test_a_nearly_symmetric_head_on_pass_keeps_the_safety_distance(wind):
    # Regression: with the side preference saturating at 1 m/s of sideways relative speed, a
    # head-on pair in a weak wind along its line swerved ~5 m and passed 0.3 m apart.
    from harness.runner import run_episode
    from harness.scenario import load_scenario

    scenario = load_scenario("models/two_robot_head_on.xml")
    result = run_episode(scenario, TeamIRLController(), rng=0, disturbance=wind)
    assert all(result.arrived)
    assert result.safety.min_separation >= scenario.problem.safety_distance


def test_a_robot_detouring_around_a_parked_neighbour_keeps_its_speed():
    # Regression: on the paper layout in a strong random wind robot 1 went around the parked
    # robot 3 (home at (0, 60) from t = 30 s) at 1.5-2 m/s with |u| ~ 0.1: the barrier of the
    # miss distance only turns the velocity, and the own value, pulling towards the goal
    # direction, braked it to |g_des| cos(theta); it arrived at ~101 s (PairTerm.detour_speed).
    from harness.runner import RunSettings, run_episode
    from harness.scenario import load_scenario

    scenario = load_scenario(ROOT / "models" / "paper_three_robots.xml")
    result = run_episode(
        scenario,
        TeamIRLController(),
        disturbance="constant:-2.378,1.669",
        rng=882857810608604287,
        settings=RunSettings(duration=80.0),
    )
    d = result.to_dict()
    assert d["all_arrived"], d["arrival_times"]
    assert max(d["arrival_times"]) < 70.0
    assert d["violations"] == 0 and d["min_separation"] >= scenario.problem.safety_distance

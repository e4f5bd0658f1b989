"""The pair term's closest approach for robots that stop at their goals
(``PairTerm.stop_at_goals``): against brute force, its gradients against finite differences,
and what it changes for a robot that stops short of, or on, a neighbour's path."""

from __future__ import annotations

import numpy as np
import pytest

from mtepp.irl.pair_term import (
    PairTerm,
    PairTermError,
    far_side_reach,
    pair_values,
    standing_side_weights,
    stop_times,
    stopping_approach,
    trusted_stop_times,
)


def _brute(p, gi, gj, ti, tj, horizon=120.0):
    t = np.linspace(0, horizon, 120001)
    r = (
        p[:, None, :]
        + gi[:, None, :] * np.minimum(t, ti[:, None])[..., None]
        - gj[:, None, :] * np.minimum(t, tj[:, None])[..., None]
    )
    return np.min(np.sum(r * r, axis=2), axis=1)


def _draw(seed, n=60):
    rng = np.random.default_rng(seed)
    return (
        rng.normal(0, 50, (n, 2)),
        rng.normal(0, 4, (n, 2)),
        rng.normal(0, 4, (n, 2)),
        rng.uniform(0, 30, n),
        rng.uniform(0, 30, n),
    )


@pytest.mark.parametrize("seed", range(3))
def test_the_stopping_approach_is_the_minimum_over_the_piecewise_path(seed):
    p, gi, gj, ti, tj = _draw(seed)
    d2, _, _, t_m, *_ = stopping_approach(p, gi, gj, ti, tj, 1e-9, 2.0)
    np.testing.assert_allclose(d2, _brute(p, gi, gj, ti, tj), rtol=1e-4, atol=1e-3)
    assert np.all(t_m >= 0) and np.all(t_m <= np.maximum(ti, tj) + 1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_the_stopping_gradients_match_finite_differences_while_both_move(seed):
    p, gi, gj, ti, tj = _draw(seed)
    _, dgi, dgj, t_m, *_ = stopping_approach(p, gi, gj, ti, tj, 1e-9, 2.0)
    h = 1e-6
    for axis in range(2):
        step = np.zeros(2)
        step[axis] = h
        for which, analytic, tau in ((0, dgi, ti), (1, dgj, tj)):
            up = stopping_approach(
                p, gi + step * (which == 0), gj + step * (which == 1), ti, tj, 1e-9, 2.0
            )
            down = stopping_approach(
                p, gi - step * (which == 0), gj - step * (which == 1), ti, tj, 1e-9, 2.0
            )
            numeric = (up[0] - down[0]) / (2 * h)
            moving = t_m <= tau  # the exact gradient while the robot still moves
            assert np.any(moving) and np.any(~moving)
            np.testing.assert_allclose(
                analytic[moving, axis], numeric[moving], rtol=1e-5, atol=1e-5
            )
            gone = t_m >= tau + 2.0  # stopped before the approach for longer than the fade
            assert np.all(analytic[gone, axis] == 0)


def test_stop_times_are_the_distance_to_go_over_the_progress():
    errors = np.array([[-100.0, 0.0], [0.0, -100.0], [-100.0, 0.0], [0.0, 0.0]])
    velocities = np.array([[5.0, 0.0], [-5.0, 0.0], [-5.0, 0.0], [3.0, 0.0]])
    tau = stop_times(errors, velocities, 0.2)
    assert tau[0] == pytest.approx(20.0)  # 100 m at 5 m/s straight at the goal
    # drifting across or away from its goal: it is not about to stop (100 m at the 0.2 m/s floor)
    assert tau[1] == pytest.approx(500.0) and tau[2] == pytest.approx(500.0)
    assert tau[3] == 0  # at its goal: standing


def _crossing(goal_x):
    """Robot 0 going +x along y = 0 to its goal at ``goal_x``; robot 1 going -y along x = 100,
    both at (100, 0) after 20 s at constant velocity."""
    positions = np.array([[0.0, 0.0], [100.0, 160.0]])
    velocities = np.array([[5.0, 0.0], [0.0, -8.0]])
    goals = np.array([[goal_x, 0.0], [100.0, -200.0]])
    return positions, velocities, goals, np.array([[0, 1]])


def _pair(term, positions, velocities, goals, pairs, *, split=True):
    return pair_values(
        positions,
        velocities,
        goals,
        pairs,
        np.array([30.0 + term.margin]),
        term,
        acceleration=np.array([2.0]),
        split=split,
    )


def test_a_robot_stopping_short_of_the_path_is_no_conflict_and_one_stopping_on_it_is():
    plain = PairTerm(urgency_price=0.0, stop_at_goals=False)
    # every stop trusted (robot 0's is 16 s ahead) and no standing-side weight: the prediction alone
    stopping = PairTerm(
        urgency_price=0.0, stop_at_goals=True, stop_within=np.inf, standing_side=0.0
    )
    # constant velocity: a crossing at zero miss distance for the plain barrier (R = 54 m)
    short = _crossing(goal_x=30.0)  # robot 0 stops at x = 30, 70 m short of x = 100
    assert _pair(plain, *short)[0][0] > 0
    assert _pair(stopping, *short)[0][0] == 0
    # robot 0 stops at x = 80, 20 m from robot 1's path: a conflict either way
    on = _crossing(goal_x=80.0)
    value, dv_i, dv_j = _pair(stopping, *on)
    assert value[0] > 0
    # robot 0 stands at its goal (16 s) before robot 1 passes (20 s): robot 1 swerves for both
    assert np.linalg.norm(dv_j[0]) > 0 and np.all(dv_i[0] == 0)


def test_the_split_gradients_are_opposite_without_stopping():
    positions, velocities, goals, pairs = _crossing(goal_x=300.0)
    term = PairTerm(stop_at_goals=False)
    values, dv = _pair(term, positions, velocities, goals, pairs, split=False)
    split = _pair(term, positions, velocities, goals, pairs)
    assert np.array_equal(split[0], values)
    assert np.array_equal(split[1], dv) and np.array_equal(split[2], -dv)


def test_stopping_needs_the_split_gradients():
    positions, velocities, goals, pairs = _crossing(goal_x=40.0)
    with pytest.raises(PairTermError, match="split=True"):
        pair_values(
            positions,
            velocities,
            goals,
            pairs,
            np.array([54.0]),
            PairTerm(stop_at_goals=True),
            acceleration=np.array([2.0]),
        )


def _head_on(goal_y):
    """Robot 0 going -y along x = 0 to its goal at ``(0, goal_y)``; robot 1 going +y along
    x = 10 to (10, 400): a near head-on pair (closest approach at t* = 16 s) with a side."""
    positions = np.array([[0.0, 100.0], [10.0, -100.0]])
    velocities = np.array([[0.0, -5.0], [0.0, 7.5]])
    goals = np.array([[0.0, goal_y], [10.0, 400.0]])
    return positions, velocities, goals, np.array([[0, 1]])


def test_the_side_preference_is_dropped_for_a_robot_that_will_stand_at_its_goal():
    movers = PairTerm(side_for_movers=True)  # the default
    everyone = PairTerm(side_for_movers=False)
    no_side = PairTerm(bias=0.0, side_for_movers=False)
    # robot 0 stops at y = 60 after 8 s, long before the closest approach at 16 s: no side to
    # agree on, the barrier of bias 0
    stands = _head_on(goal_y=60.0)
    got, want = _pair(movers, *stands), _pair(no_side, *stands)
    assert got[0][0] > 0
    for a, b in zip(got, want, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)
    assert not np.allclose(_pair(everyone, *stands)[1], want[1])  # a side for every pair
    # both still moving at the closest approach: the side preference, exactly
    moving = _head_on(goal_y=-300.0)
    got, want = _pair(movers, *moving), _pair(everyone, *moving)
    for a, b in zip(got, want, strict=True):
        np.testing.assert_array_equal(a, b)


def _passing(lateral: float, goal_above: bool):
    """Robot 0 at (0, 0) and robot 1 at (100, 0) closing at 10 m/s, the relative velocity's y
    component ``lateral``; robot 0's goal above robot 1's (or below)."""
    positions = np.array([[0.0, 0.0], [100.0, 0.0]])
    velocities = np.array([[5.0, 0.5 * lateral], [-5.0, -0.5 * lateral]])
    sign = 1.0 if goal_above else -1.0
    goals = np.array([[50.0, 100.0 * sign], [50.0, -100.0 * sign]])
    return positions, velocities, goals, np.array([[0, 1]])


def test_the_side_preference_follows_the_goals_where_they_say_which_side():
    goals_side = PairTerm(side_from_goals=0.6)
    keep_right = PairTerm(side_from_goals=0.0)
    # robot 0's goal straight above robot 1's (c = -1): the line of centres turns the short way
    # to the goals' offset if robot 0 passes above (relative velocity +y, q_perp < 0), against
    # keep right
    up, down = _passing(1.5, goal_above=True), _passing(-1.5, goal_above=True)
    assert _pair(keep_right, *down)[0][0] < _pair(keep_right, *up)[0][0]
    assert _pair(goals_side, *up)[0][0] < _pair(goals_side, *down)[0][0]
    # the goals' side is keep right: exactly the keep-right barrier
    for lateral in (1.5, -1.5):
        same = _passing(lateral, goal_above=False)
        for a, b in zip(_pair(goals_side, *same), _pair(keep_right, *same), strict=True):
            np.testing.assert_array_equal(a, b)
    # below the threshold (c = -0.32 against 0.6): keep right, exactly
    positions, velocities, _, pairs = _passing(1.5, goal_above=True)
    weak = np.array([[200.0, 50.0], [-100.0, -50.0]])
    for a, b in zip(
        _pair(goals_side, positions, velocities, weak, pairs),
        _pair(keep_right, positions, velocities, weak, pairs),
        strict=True,
    ):
        np.testing.assert_array_equal(a, b)


def test_trusted_stop_times_keep_the_near_stops_and_stretch_the_far_ones_to_never():
    tau = np.linspace(0.0, 20.0, 2001)
    trusted = trusted_stop_times(tau, 6.0, 2.0)
    near = tau <= 6.0
    np.testing.assert_array_equal(trusted[near], tau[near])
    assert np.all(np.diff(trusted) >= 0)  # monotone
    assert np.all(trusted[tau >= 8.0] == 1e7)  # no stop within any horizon
    # continuous through the stretch (a jump would jerk the barrier's prediction)
    points = np.linspace(5.9, 7.6, 171)
    step = trusted_stop_times(points + 1e-7, 6.0, 2.0) - trusted_stop_times(points, 6.0, 2.0)
    assert np.max(step) < 1e-3
    assert trusted_stop_times(tau, np.inf, 2.0) is tau


def test_a_stop_beyond_stop_within_is_predicted_as_constant_velocity():
    # robot 0 stops at x = 80 after 16 s, 20 m from robot 1's path: a conflict with the stop
    # (bias 0: the side preference reads the raw stop times, side_for_movers)
    on = _crossing(goal_x=80.0)
    kw = {"urgency_price": 0.0, "bias": 0.0, "stop_at_goals": True, "standing_side": 0.0}
    trusted = _pair(PairTerm(**kw, stop_within=20.0), *on)
    distrusted = _pair(PairTerm(**kw, stop_within=10.0), *on)
    every = _pair(PairTerm(**kw, stop_within=np.inf), *on)
    for a, b in zip(trusted, every, strict=True):
        np.testing.assert_array_equal(a, b)
    # no stop within any horizon: what robot 0 would do going on to x = 3000 (600 s)
    going_on = _pair(PairTerm(**kw, stop_within=np.inf), *_crossing(goal_x=3000.0))
    for a, b in zip(distrusted, going_on, strict=True):
        np.testing.assert_array_equal(a, b)
    assert every[0][0] > 0 and not np.allclose(every[0], going_on[0])


def test_standing_side_weights_drop_the_push_to_the_side_the_goal_line_does_not_pass():
    # the mover at the origin, its goal at (0, 200); the standing neighbour's goal at (15, 100)
    positions = np.array([[0.0, 0.0], [15.0, 100.0]])
    goals = np.array([[0.0, 200.0], [15.0, 100.0]])
    movers, standing = np.array([0]), np.array([1])

    def weight(velocity, width=10.0, goal_line=goals):
        v = np.array([velocity, [0.0, 0.0]])
        return standing_side_weights(positions, v, goal_line, movers, standing, width)[0]

    assert weight([0.0, 8.0]) == 1.0  # the ray passes on the goal line's side (west)
    assert weight([2.0, 8.0]) == 0.0  # the ray passes east, the goal line 15 m west
    assert 0 < weight([2.0, 8.0], width=30.0) < 1  # 15 m: faded in over 30 m
    behind = np.array([[0.0, -200.0], [15.0, 100.0]])  # the neighbour behind on the line
    assert weight([2.0, -8.0], goal_line=behind) == 1.0


def test_the_standing_side_removes_only_the_wrong_way_push_for_a_standing_neighbour():
    positions, velocities, goals, pairs = _crossing(goal_x=80.0)  # robot 0 stands at (80, 0)
    # robot 0's stop is 16 s ahead: every stop trusted, so that it stands by the approach
    plain = PairTerm(urgency_price=0.0, stop_within=np.inf, standing_side=0.0)
    sided = PairTerm(urgency_price=0.0, stop_within=np.inf, standing_side=10.0)
    # robot 1's ray passes west of (80, 0), its goal line (x = 100) east: the barrier pushed it
    # further west (-dV/dg_j has a -x part); with the standing side it does not
    west = velocities.copy()
    west[1] = [-1.5, -8.0]
    before, after = (
        _pair(plain, positions, west, goals, pairs),
        _pair(sided, positions, west, goals, pairs),
    )
    assert -before[2][0, 0] < 0
    np.testing.assert_array_equal(after[0], before[0])  # the value is the same
    np.testing.assert_allclose(after[2], 0.0, atol=1e-15)
    # its ray on the goal line's side (east): the push is kept, exactly
    east = velocities.copy()
    east[1] = [0.3, -8.0]
    for a, b in zip(
        _pair(sided, positions, east, goals, pairs),
        _pair(plain, positions, east, goals, pairs),
        strict=True,
    ):
        np.testing.assert_array_equal(a, b)
    assert np.linalg.norm(_pair(plain, positions, east, goals, pairs)[2]) > 0


def _towards_standing(mover, velocity, goal):
    """Robot 0 standing at its goal (0, 0); robot 1 at ``mover`` with ``velocity``, going to
    ``goal``. Only the urgency term (``price = 0``), every stop trusted."""
    positions = np.array([[0.0, 0.0], mover])
    velocities = np.array([[0.0, 0.0], velocity])
    goals = np.array([[0.0, 0.0], goal])
    return positions, velocities, goals, np.array([[0, 1]])


def test_the_urgency_does_not_push_a_mover_round_the_side_its_goal_line_does_not_take():
    # robot 1's ray passes 12 m west of the standing robot 0, its goal line 47 m east: the
    # urgency term pushed it west, round the wrong side, against its own value
    plain = PairTerm(price=0.0, stop_within=np.inf, standing_side_urgency=False)
    sided = PairTerm(price=0.0, stop_within=np.inf)
    case = _towards_standing([0.0, 150.0], [-0.5, -6.0], [100.0, -150.0])
    before, after = _pair(plain, *case), _pair(sided, *case)
    assert -before[2][0, 0] < -0.01  # -dV/dg_1: west
    np.testing.assert_array_equal(after[0], before[0])  # the value is the same
    np.testing.assert_allclose(after[2], 0.0, atol=1e-15)
    # the ray on the goal line's side (east): the push is kept, exactly
    east = _towards_standing([0.0, 150.0], [0.5, -6.0], [100.0, -150.0])
    np.testing.assert_array_equal(_pair(sided, *east)[2], _pair(plain, *east)[2])
    assert -_pair(plain, *east)[2][0, 0] > 0.01


def test_the_urgency_keeps_its_push_where_the_goal_line_or_the_time_leave_no_other_side():
    plain = PairTerm(price=0.0, stop_within=np.inf, standing_side_urgency=False)
    sided = PairTerm(price=0.0, stop_within=np.inf)
    # the goal line passes 9.5 m from robot 0, inside its urgency disc (34 m): a detour either
    # way, and the side robot 1 is on is kept
    inside = _towards_standing([0.0, 150.0], [-0.5, -6.0], [20.0, -150.0])
    np.testing.assert_array_equal(_pair(sided, *inside)[2], _pair(plain, *inside)[2])
    # 40 m away at 6 m/s: the far side is out of reach, the push is kept
    late = _towards_standing([0.0, 40.0], [-0.5, -6.0], [100.0, -150.0])
    np.testing.assert_array_equal(_pair(sided, *late)[2], _pair(plain, *late)[2])
    assert -_pair(plain, *late)[2][0, 0] < -0.1


def _slow_crossing(crossing_x, goal_x):
    """Robot 0 going +x along y = 0 at ``crossing_x / 20`` m/s to its goal at ``goal_x``;
    robot 1 going -y along x = ``crossing_x`` at 8 m/s: at constant velocity both reach
    ``(crossing_x, 0)`` at t = 20 s."""
    positions = np.array([[0.0, 0.0], [crossing_x, 160.0]])
    velocities = np.array([[crossing_x / 20, 0.0], [0.0, -8.0]])
    goals = np.array([[goal_x, 0.0], [crossing_x, -200.0]])
    return positions, velocities, goals, np.array([[0, 1]])


def test_the_urgency_drops_a_crossing_that_a_stop_at_a_goal_removes():
    plain = PairTerm(price=0.0, urgency_stop_clear=0.0)  # the urgency term alone, the rule off
    cleared = PairTerm(price=0.0)  # the default, 5 m
    # robot 0 stops at x = 10 in 2.5 s, 70 m short of robot 1's path: at constant velocity a
    # collision course that the urgency term prices, with the stop none
    short = _slow_crossing(80.0, 10.0)
    before = _pair(plain, *short)
    assert before[0][0] > 1 and np.linalg.norm(before[1][0]) > 0.1
    after = _pair(cleared, *short)
    assert after[0][0] == 0
    np.testing.assert_array_equal(after[1], 0.0)
    np.testing.assert_array_equal(after[2], 0.0)
    # robot 0 stands 30 m from robot 1's path, inside the urgency disc (34 m): kept, exactly
    near = _slow_crossing(40.0, 10.0)
    for kept, got in zip(_pair(plain, *near), _pair(cleared, *near)):
        np.testing.assert_array_equal(got, kept)
    assert _pair(plain, *near)[0][0] > 1
    # a stop 19.5 s ahead is not trusted (stop_within 6 s): kept, exactly
    far = _slow_crossing(40.0, 39.0)
    for kept, got in zip(_pair(plain, *far), _pair(cleared, *far)):
        np.testing.assert_array_equal(got, kept)


def test_urgency_stop_clear_is_a_length_that_scales_with_the_safety_distance():
    assert PairTerm(urgency_stop_clear=5.0).at_safety_distance(15.0).urgency_stop_clear == 2.5
    with pytest.raises(PairTermError, match="urgency_stop_clear"):
        PairTerm(urgency_stop_clear=-1.0)


def test_far_side_reach_is_one_with_time_to_spare_and_zero_without():
    inner, miss, acceleration = np.full(5, 34.0), np.full(5, 12.0), np.full(5, 2.0)
    entry = np.array([1.0, 8.0, 10.0, 12.0, 30.0])
    reach = far_side_reach(inner, miss, acceleration, entry)
    # the far side needs 2 (34 + 12) / (1 * t^2): all of it at t = 9.6 s, half at 13.6 s
    assert reach[0] == 0.0 and reach[1] == 0.0 and reach[4] == 1.0
    assert 0 < reach[2] < reach[3] < 1


def _generated_run(tmp_path, n_robots, seed, pair=None):
    from harness.controllers import make_controller
    from harness.runner import RunSettings, run_episode
    from harness.scenario import load_scenario
    from harness.scenario.generate import generate_scenario
    from mtepp.irl.team import TeamConfig, TeamIRLController

    path = tmp_path / f"generated_n{n_robots}_s{seed}.xml"
    path.write_text(generate_scenario(n_robots=n_robots, seed=seed))
    scenario = load_scenario(path)
    controller = (
        make_controller("irl")
        if pair is None
        else TeamIRLController(team=TeamConfig(pair=PairTerm(**pair)))
    )
    result = run_episode(scenario, controller, settings=RunSettings(duration=150.0), rng=0)
    assert all(result.arrived), result.arrival_times
    assert not result.safety.violations
    return scenario, result


@pytest.mark.slow
def test_a_goal_on_a_neighbours_path_is_passed_on_the_short_side(tmp_path):
    # generated_n2_s107 (bench/random_scenarios.py): robot 1 parks 20 m from robot 2's straight
    # path. Predicted to move on, it was passed behind, on the east, the long side (J 1.29 J*);
    # predicted to stop there, robot 2 passes it on the west (1.07 J*)
    scenario, shipped = _generated_run(tmp_path, 2, 107)
    _, moving_on = _generated_run(tmp_path, 2, 107, pair={"stop_at_goals": False})
    assert shipped.j_per_robot < 0.9 * moving_on.j_per_robot
    goal = scenario.problem.goals[0]
    trajectory = shipped.trajectory
    level = np.argmin(np.abs(trajectory.positions[:, 1, 1] - goal[1]))  # robot 2 at goal 1's y
    assert trajectory.positions[level, 1, 0] < goal[0] - 30  # west of it, by more than r_s


@pytest.mark.slow
def test_a_crossing_robot_is_not_pushed_past_its_goal_round_a_standing_neighbour(tmp_path):
    # generated_n7_s112: robot 5's ray passes close to the goal where robot 7 is about to stand
    # (on the side its goal line does not take); the urgency term braked it there, its
    # northward speed gone, and the barrier with robot 1 then drove it east ahead of robot 1,
    # 33 m past its goal's x (home at 55 s). Without that push it turns north to its goal
    # (home at 29-33 s). Either rule removes it: the standing side for the urgency term, and
    # the urgency dropped where robot 7's stop clears the disc (urgency_stop_clear)
    _, shipped = _generated_run(tmp_path, 7, 112)
    neither = {"standing_side_urgency": False, "urgency_stop_clear": 0.0}
    _, plain = _generated_run(tmp_path, 7, 112, pair=neither)
    _, sided = _generated_run(tmp_path, 7, 112, pair={"urgency_stop_clear": 0.0})
    _, cleared = _generated_run(tmp_path, 7, 112, pair={"standing_side_urgency": False})
    assert max(r.arrival_times[4] for r in (shipped, sided, cleared)) < 40
    assert plain.arrival_times[4] > 50
    assert shipped.j_per_robot < 0.92 * plain.j_per_robot


# Generated layouts where one rule of the pair term brings a robot home much sooner: the
# layout, the setting that turns the rule off, the robot (from 0), the time it is home before
# with the rule and after without it, and the bound on the ratio of the two J_per_robot.
_ONE_RULE = [
    # generated_n6_s118: robot 1, swerving west behind robot 5, had its ray pushed further west
    # by robot 4 about to park, into the gap between robots 4 and 6 that robot 6 then closed
    # (home at 93 s); with the standing side it passes robot 4 on the east (home at 51 s)
    pytest.param(6, 118, {"standing_side": 0.0}, 0, 60, 80, 0.92, id="standing-side-n6-s118"),
    # generated_n7_s305: robot 3, 14 m short of its goal, took 0.62 of its pair's swerve with
    # robot 5 at yield_gate 20 m, was pushed onto robot 5's way and the two braked each other
    # (robot 3 home at 65 s, robot 5 at 76 s). With the gate at 40 m it takes 0.22, keeps its
    # line and is home at 42 s
    pytest.param(7, 305, {"yield_gate": 20.0}, 2, 50, 60, 0.92, id="yield-gate-n7-s305"),
    # generated_n2_s400: robot 2's goal is 53 m beside robot 1's straight line; at constant
    # velocity it crosses that line, and the urgency term braked robot 1 in its head wind
    # until robot 2 had parked; robot 1, drifting south, then went round robot 2's goal (home
    # at 65 s). Where robot 2's stop clears the urgency disc the term is dropped (home at 49 s)
    pytest.param(2, 400, {"urgency_stop_clear": 0.0}, 0, 55, 60, 0.85, id="stop-clear-n2-s400"),
]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("n_robots", "seed", "rule_off", "robot", "before", "after", "ratio"), _ONE_RULE
)
def test_a_rule_of_the_pair_term_brings_a_robot_home_sooner(
    tmp_path, n_robots, seed, rule_off, robot, before, after, ratio
):
    _, shipped = _generated_run(tmp_path, n_robots, seed)
    _, without = _generated_run(tmp_path, n_robots, seed, pair=rule_off)
    assert shipped.arrival_times[robot] < before < after < without.arrival_times[robot]
    assert shipped.j_per_robot < ratio * without.j_per_robot

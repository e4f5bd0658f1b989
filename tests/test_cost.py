"""The cost terms of eqs. 3-11 against the paper's printed constants and closed forms."""

import numpy as np
import pytest
from scipy import integrate

from mtepp.cost import RunningCost, arrival_cost
from mtepp.problem import ProblemError, TeamProblem
from mtepp.shapes import (
    fit_input_weight,
    input_cost,
    input_cost_shape,
    repulsor,
    repulsor_parameters,
    saturation,
)

PAPER = TeamProblem(starts=[[185, 160], [0, 160], [90, 150]], goals=[[0, 0], [185, 0], [0, 60]])


def test_repulsor_constants_match_section_v():
    c, sigma = repulsor_parameters(safety_distance=30, delta=1, kappa=(0.95, 0.2))
    assert c == pytest.approx(52.5, abs=0.05)
    assert sigma == pytest.approx(30.66, abs=0.005)
    # and they satisfy eq. 9 exactly
    assert repulsor(30, c, sigma) == pytest.approx(0.95, rel=1e-12)
    assert repulsor(31, c, sigma) == pytest.approx(0.2, rel=1e-12)


def test_printed_eq10_is_kept_as_an_option_and_misses_eq9():
    c, sigma = repulsor_parameters(safety_distance=30, delta=1, kappa=(0.95, 0.2), form="paper")
    assert c == pytest.approx(0.9616, abs=1e-4)
    assert repulsor(31, c, sigma) > 0.9  # the printed form is not steep at all


def test_input_weight_matches_section_v():
    assert fit_input_weight(1.0) == pytest.approx(0.829, abs=5e-4)
    assert fit_input_weight(1.0, form="paper") == pytest.approx(0.829 / 2, abs=5e-4)
    assert PAPER.input_weight == pytest.approx(np.full((3, 2), 0.8291), abs=1e-4)


def test_input_weight_constants_are_the_integrals_they_stand_for():
    # eq. 8's two integrals are stored as numbers (no quadrature at import or per problem)
    from mtepp import shapes

    numerator = integrate.quad(lambda s: s**2 * input_cost_shape(s), -1, 1, epsabs=1e-14)[0]
    denominator = integrate.quad(lambda s: input_cost_shape(s) ** 2, -1, 1, epsabs=1e-14)[0]
    assert shapes._SQUARE_FIT == pytest.approx(numerator, rel=1e-12)
    assert shapes._SHAPE_NORM == pytest.approx(denominator, rel=1e-12)


def test_input_cost_shape_matches_xlogy():
    from scipy.special import xlogy

    s = np.linspace(-1, 1, 2001)
    expected = xlogy(1 + s, 1 + s) + xlogy(1 - s, 1 - s)
    np.testing.assert_allclose(input_cost_shape(s), expected, rtol=1e-14, atol=1e-15)


def test_input_weight_is_the_least_squares_optimum():
    r = fit_input_weight(1.0)

    def error(weight):
        return integrate.quad(lambda u: (weight * input_cost_shape(u) - u**2) ** 2, -1, 1)[0]

    assert error(r) < error(r * 1.01) and error(r) < error(r * 0.99)


@pytest.mark.parametrize("bound", [0.5, 1.0, 3.0])
def test_input_cost_equals_its_defining_integral(bound):
    # eq. 5: l(u) = 2 int_0^u phi^{-1}(xi) dxi with phi^{-1}(xi) = U_M atanh(xi / U_M)
    for u in np.linspace(-0.99, 0.99, 9) * bound:
        integral = 2 * integrate.quad(lambda x: bound * np.arctanh(x / bound), 0, u)[0]
        assert input_cost_shape(u / bound) * bound**2 == pytest.approx(
            integral, rel=1e-9, abs=1e-12
        )


def test_input_cost_limits():
    assert input_cost_shape(0.0) == 0.0
    assert input_cost_shape(1.0) == pytest.approx(2 * np.log(2))
    assert np.isinf(input_cost_shape(1.5))
    phi = input_cost(np.array([[0.5, -0.5]]), np.ones((1, 2)), np.full((1, 2), 0.829))
    assert phi.shape == (1,) and phi[0] == pytest.approx(2 * 0.829 * input_cost_shape(0.5))


def test_saturation_is_bounded_and_odd():
    xi = np.linspace(-50, 50, 101)
    out = saturation(xi, 2.0)
    assert np.all(np.abs(out) <= 2.0) and np.allclose(out, -saturation(-xi, 2.0))


def test_running_cost_terms_at_known_points():
    cost = RunningCost.from_problem(PAPER)
    at_goal = cost.terms(PAPER.goals, np.zeros((3, 2)))
    assert at_goal.time == 0 and at_goal.energy == 0 and at_goal.collision == 0
    far = cost.terms(PAPER.starts, np.zeros((3, 2)))
    assert far.time == pytest.approx(1.0) and far.collision == pytest.approx(0.0, abs=1e-12)
    # two robots 30 m apart far from their goals: beta * kappa_1
    positions = np.array([[100.0, 100.0], [130.0, 100.0], [0.0, 300.0]])
    assert cost.terms(positions, np.zeros((3, 2))).collision == pytest.approx(0.95)
    per_robot = RunningCost.from_problem(PAPER, time_cost="per-robot")
    assert per_robot.terms(PAPER.starts, np.zeros((3, 2))).time == pytest.approx(3.0)
    # one robot home, two away: the team term is still rho, the per-robot term 2 rho
    positions = PAPER.starts.copy()
    positions[0] = PAPER.goals[0]
    assert cost.terms(positions, np.zeros((3, 2))).time == pytest.approx(1.0)
    assert per_robot.terms(positions, np.zeros((3, 2))).time == pytest.approx(2.0)


def test_running_cost_is_vectorised_like_a_loop():
    cost = RunningCost.from_problem(PAPER, goal_width=3.0)
    rng = np.random.default_rng(1)
    positions = rng.uniform(-50, 200, size=(7, 3, 2))
    inputs = rng.uniform(-1, 1, size=(7, 3, 2))
    batch = cost(positions, inputs)
    assert batch.shape == (7,)
    assert np.allclose(batch, [cost(p, u) for p, u in zip(positions, inputs)])


def test_running_cost_rejects_bad_options():
    with pytest.raises(ProblemError, match="time_cost"):
        RunningCost.from_problem(PAPER, time_cost="team-stacked")
    with pytest.raises(ProblemError, match="goal_width"):
        RunningCost.from_problem(PAPER, goal_width=0)


def test_arrival_cost_two_accountings():
    times = np.linspace(0, 10, 11)
    inputs = np.zeros((10, 2, 2))
    inputs[:, 0, 0] = 0.5  # robot 1 uses 0.25 per second
    j_team, j_per_robot = arrival_cost(
        times, inputs, np.array([4.0, 6.5]), rho=1.0, energy_weight=np.ones((2, 2))
    )
    assert j_team == pytest.approx(6.5 + 0.25 * 6.5)
    assert j_per_robot == pytest.approx((4.0 + 0.25 * 4.0) + 6.5)
    j_team, j_per_robot = arrival_cost(
        times, inputs, np.array([4.0, np.nan]), rho=1.0, energy_weight=np.ones((2, 2))
    )
    assert j_per_robot is None and j_team == pytest.approx(10 + 2.5)


def test_repulsor_is_one_and_finite_where_surfaces_touch_or_overlap():
    c, sigma = PAPER.repulsor_shape
    overlap = np.array([-40.0, -5.0, -1e-9, 0.0])
    assert np.array_equal(repulsor(overlap, c, sigma), np.ones(4))
    # a non-integer power 2c of a negative ratio was NaN; an odd one blew up
    for steepness in (52.5, 52.3, 0.75):
        assert np.array_equal(repulsor(overlap, steepness, sigma), np.ones(4))
    # the closed form for d > 0, and 0 (not NaN, no overflow error) far away
    d = np.array([1.0, 10.0, 29.0, 30.0, 31.0, 45.0, 1e6])
    with np.errstate(over="ignore"):
        expected = [np.exp(-0.5 * (x * x / sigma**2) ** c) for x in d]
    assert np.allclose(repulsor(d, c, sigma), expected, rtol=1e-12, atol=0)
    assert repulsor(1e6, c, sigma) == 0.0


def test_repulsor_gradient_is_finite_and_continuous_through_contact():
    c, sigma = PAPER.repulsor_shape
    d = np.linspace(-3.0, 3.0, 601)
    h = 1e-6
    slope = (repulsor(d + h, c, sigma) - repulsor(d - h, c, sigma)) / (2 * h)
    assert np.all(np.isfinite(slope))
    assert np.all(slope[d <= 0] == 0.0)
    # closed form of the derivative for d > 0: -c (d/sigma)^(2c) f_R(d) / d, tending to 0
    positive = d[d > 0.1]
    closed = -c * (positive / sigma) ** (2 * c) * repulsor(positive, c, sigma) / positive
    assert np.allclose(slope[d > 0.1], closed, atol=1e-12)
    assert np.max(np.abs(slope)) < 1e-12  # f_R is flat (to 1e-12) within 3 m of contact


def test_collision_cost_of_overlapping_robots_with_radius_is_beta_times_weight():
    problem = TeamProblem(
        starts=[[0, 0], [100, 0]], goals=[[100, 50], [0, 50]], robot_radius=5.0, beta=2.0
    )
    cost = RunningCost.from_problem(problem)
    positions = np.array([[10.0, 0.0], [14.0, 0.0]])  # centres 4 m apart, surfaces overlap 6 m
    terms = cost.terms(positions, np.zeros((2, 2)))
    error_sq = np.sum((positions - problem.goals) ** 2, axis=1)
    expected = 2.0 * np.tanh(error_sq.sum()) * 1.0
    assert np.isfinite(terms.total)
    assert terms.collision == pytest.approx(expected, rel=1e-12)


def test_learners_cost_integral_stays_finite_when_robots_overlap():
    from mtepp.exact_world import ExactSimulator
    from mtepp.irl.controller import IRLController

    # two robots of radius 5 whose surfaces overlap from the start (centres 4 m apart)
    problem = TeamProblem(
        starts=[[0, 0], [4, 0]], goals=[[60, 0], [-56, 0]], robot_radius=5.0, safety_distance=10
    )
    controller = IRLController()
    controller.reset(problem, rng=0)
    simulator = ExactSimulator(problem, [0.0, 0.0], substeps=2)
    rollout = simulator.rollout(
        controller.act,
        duration=2.0,
        control_period=controller.control_period,
        running_cost=controller.running_cost,
    )
    distances = np.linalg.norm(rollout.positions[:, 0] - rollout.positions[:, 1], axis=1) - 10
    assert distances[0] < 0
    assert np.all(np.isfinite(rollout.cost_integrals))
    assert rollout.cost_integrals[-1] > 0

"""The vectorised learner against plain per-robot, per-pair references (as MuJoCo's rollout is
tested against a Python loop): the input law, the neighbour search, the basis and its time to
go, the replay buffer and the recorded costs."""

from __future__ import annotations

import numpy as np
import pytest

from mtepp.irl.basis import TimeToGoBasis, _bracket, _quartic_root, _quartic_roots
from mtepp.irl.config import IRLConfig, TeamConfig
from mtepp.irl.controller import run_exact_episode
from mtepp.irl.intervals import ReplayBuffer
from mtepp.irl.learning import TeamLearner
from mtepp.irl.neighbours import Neighbours
from mtepp.irl.pair_term import PairTerm, pair_values, responsibility
from mtepp.irl.policy_iteration import _build_rows
from mtepp.irl.team import TeamIRLController
from mtepp.problem import TeamProblem
from mtepp.shapes import saturation


def _team(n: int, seed: int, spread: float, **problem: object) -> tuple[TeamProblem, np.ndarray]:
    """A team of ``n`` robots in a square of side ``spread`` and ground-frame states ``z``
    (``problem``: more fields of the ``TeamProblem``)."""
    rng = np.random.default_rng(seed)
    starts = rng.uniform(0, spread, (n, 2))
    goals = rng.uniform(0, spread, (n, 2))
    problem = TeamProblem(starts=starts, goals=goals, **problem)
    z = np.concatenate([starts - goals, rng.normal(0, 2, (n, 2))], axis=1)
    z[0, :2] = [0.3, -0.2]  # one robot near its goal (parked below)
    return problem, z


def _reference_inputs(controller: TeamIRLController, z: np.ndarray, t: float) -> np.ndarray:
    """The team's input law robot by robot and pair by pair, in plain loops."""
    problem, law, cfg = controller.problem, controller.law, controller.config
    term = controller.team.pair.at_safety_distance(problem.safety_distance)
    n = problem.n_robots
    goals = problem.goals
    positions = z[:, :2] + goals
    kp, kd = cfg.initial_gains

    def own(zz: np.ndarray, i: int) -> np.ndarray:
        robot = controller.robots[i]
        if robot.weights is None:
            return -(kp * zz[:2] + kd * zz[2:])
        return robot.argument(zz[None], robot.weights)[0]

    # the plan around parked robots (mtepp.irl.plan_around): the robots the law engaged read
    # their own values at the virtual error along the planned heading
    read = z.copy()
    if law.planner is not None and np.any(law.planning):
        directions, _ = law.planner.headings(positions, law.parked)
        for i in np.flatnonzero(law.planning):
            read[i, :2] = -np.linalg.norm(z[i, :2]) * directions[i]
    own_arg = np.array([own(read[i], i) for i in range(n)])
    pair = np.zeros((n, 2))
    reach = np.min(problem.input_bound * problem.input_gain, axis=1)
    for i in range(n):
        for j in range(i + 1, n):
            ij = np.array([[i, j]])
            # a pair with a parked robot keeps the static margin (PairTerm.static_margin)
            margin = term.static_margin if law.parked[i] or law.parked[j] else term.margin
            outer = problem.safety_distance + margin + problem.robot_radius[[i]]
            outer = outer + problem.robot_radius[[j]]
            _, dv_i, dv_j = pair_values(
                positions,
                z[:, 2:],
                goals,
                ij,
                outer,
                term,
                acceleration=reach[[i]] + reach[[j]],
                margins=np.array([margin]),
                split=True,
            )
            si, sj = responsibility(z[:, :2], ij, term.yield_gate)
            pair[i] += si[0] * dv_i[0]
            pair[j] += sj[0] * dv_j[0]
    pair = 0.5 * pair * problem.input_gain / problem.input_weight
    out = np.zeros((n, 2))
    noise = law.probe(t)
    for i in range(n):
        a = own_arg[i]
        e, g = read[i, :2], z[i, 2:]
        speed, dist = np.linalg.norm(g), np.linalg.norm(e)
        if term.detour_speed and np.any(pair) and speed > 1e-3 and dist > 1e-3:
            gh, eh = g / speed, e / dist
            nh = np.array([-gh[1], gh[0]])
            op, pp = a @ nh, -pair[i] @ nh
            w = np.clip(-2 * op * pp / max(op**2 + pp**2, 1e-12), 0.0, 1.0)
            h = term.detour_heading
            w *= np.clip((-(gh @ eh) + h) / (1 + h), 0.0, 1.0)
            if w > 0:
                a_goal = -(own(np.concatenate([e, -speed * eh]), i) @ eh)
                along = a @ gh
                a = a + (w * (max(along, a_goal) - along)) * gh
        if law.parked[i]:
            omega, zeta = cfg.park_gain, cfg.park_damping
            a = -(omega**2 * z[i, :2] + 2 * zeta * omega * g) / problem.input_gain[i]
        arg = a - pair[i] + (0.0 if law.parked[i] else noise[i])
        out[i] = saturation(arg, problem.input_bound[i])
    return out


@pytest.mark.parametrize(
    ("n", "spread", "safety_distance"),
    [(3, 200.0, 30.0), (12, 600.0, 30.0), (40, 1500.0, 30.0), (12, 100.0, 5.0), (40, 250.0, 5.0)],
)
def test_the_team_input_law_equals_the_per_robot_reference(
    n: int, spread: float, safety_distance: float
) -> None:
    problem, z = _team(n, seed=n, spread=spread, safety_distance=safety_distance)
    controller = TeamIRLController(probing_amplitude=0.1)
    controller.reset(problem, rng=0)
    rng = np.random.default_rng(1)
    for robot in controller.robots[1::2]:  # learned weights differ from robot to robot
        robot.weights = robot.weights * rng.uniform(0.7, 1.3, robot.weights.size)
    controller.robots[-1].weights = None  # one robot on the PD prior
    controller.law.parked[0] = True
    got = controller.law(z, 3.7, probing=True)
    np.testing.assert_allclose(got, _reference_inputs(controller, z, 3.7), rtol=1e-12, atol=1e-14)
    assert controller.law.pair_active_periods == 1  # the pair term acted on this team


@pytest.mark.parametrize("n", [6, 40])
def test_the_team_input_law_uses_each_robots_own_gains(n: int) -> None:
    # gains (1, 2) and (2, 1) give the same basis (its energy weight is the mean of R / b^2
    # over the axes), so the team shares one basis evaluation while B differs robot to robot
    gains = np.array([[1.0, 2.0] if i % 2 else [2.0, 1.0] for i in range(n)])
    problem, z = _team(n, seed=n + 1, spread=40.0 * n, input_gain=gains)
    controller = TeamIRLController(probing_amplitude=0.1)
    controller.reset(problem, rng=0)
    assert controller.law.shared and controller.law.input_matrix is None
    rng = np.random.default_rng(2)
    for robot in controller.robots[1::2]:
        robot.weights = robot.weights * rng.uniform(0.7, 1.3, robot.weights.size)
    controller.law.parked[0] = True
    got = controller.law(z, 2.1, probing=True)
    np.testing.assert_allclose(got, _reference_inputs(controller, z, 2.1), rtol=1e-12, atol=1e-14)
    robot_zero = TeamIRLController(probing_amplitude=0.1)
    robot_zero.reset(problem, rng=0)
    robot_zero.law.input_matrix = controller.robots[0].input_matrix  # every robot with B_0
    for a, b in zip(robot_zero.robots, controller.robots):
        a.weights = b.weights
    robot_zero.law.parked[0] = True
    assert np.max(np.abs(robot_zero.law(z, 2.1, probing=True) - got)) > 1e-3  # B_0 is wrong


def test_neighbours_by_tree_are_every_pair_within_range_in_order() -> None:
    problem, z = _team(80, seed=3, spread=2000.0)
    term = PairTerm(range=250.0)
    positions = z[:, :2] + problem.goals
    tree = Neighbours(problem, term, tree_above=1).pairs_within(positions)
    plain = Neighbours(problem, term, tree_above=10**6).pairs_within(positions)
    np.testing.assert_array_equal(tree, plain)
    d = np.linalg.norm(positions[:, None] - positions[None], axis=2)
    i, j = np.triu_indices(80, 1)
    brute = np.stack([i, j], axis=1)[d[i, j] < 250.0]
    np.testing.assert_array_equal(tree, brute)
    assert 0 < len(tree) < len(problem.pairs)  # the range prunes pairs here


def test_pairs_beyond_range_change_no_input() -> None:
    problem, z = _team(40, seed=5, spread=1500.0)
    a = TeamIRLController(team=TeamConfig(tree_above=1))
    b = TeamIRLController(team=TeamConfig(tree_above=10**6))
    for c in (a, b):
        c.reset(problem, rng=0)
    everything = b.law.neighbours
    everything.all_pairs = True  # every pair evaluated, far ones included
    np.testing.assert_array_equal(a.law(z, 1.0, probing=False), b.law(z, 1.0, probing=False))


def test_the_basis_reads_each_state_alone() -> None:
    rng = np.random.default_rng(0)
    states = rng.normal(size=(500, 4)) * np.array([300, 300, 3, 3])
    states[:5] = 0.0  # at the goal
    basis = TimeToGoBasis()
    psi, grad = basis.evaluate(states)
    for size in (1, 3, 9, 64):
        for k in range(0, 500, size):
            p, g = basis.evaluate(states[k : k + size])
            np.testing.assert_array_equal(p, psi[k : k + size])
            np.testing.assert_array_equal(g, grad[k : k + size])


def test_the_vectorised_quartic_equals_the_scalar_one() -> None:
    rng = np.random.default_rng(2)
    a2 = rng.uniform(0, 1, 3000) * 10 ** rng.uniform(-6, 4, 3000)
    a1 = rng.normal(size=3000) * 10 ** rng.uniform(-6, 4, 3000)
    a0 = rng.uniform(0, 1, 3000) * 10 ** rng.uniform(-6, 8, 3000)
    a0[:20], a1[:40] = 0.0, 0.0  # at the goal (e = 0: a0 = a1 = 0), and e across g
    roots = _quartic_roots(a2, a1, a0)
    hi = _bracket(a2, a1, a0)
    plain = [_quartic_root(*v) for v in zip(a2.tolist(), a1.tolist(), a0.tolist(), hi.tolist())]
    np.testing.assert_array_equal(roots, plain)
    t = roots
    np.testing.assert_allclose(t[:20], np.sqrt(a2[:20]), rtol=1e-10)  # t^2 (t^2 - a2) = 0
    scale = t**4 + a2 * t**2 + np.abs(a1) * t + a0
    assert np.all(t >= 0) and np.all(np.abs(t**4 - a2 * t**2 - a1 * t - a0) <= 1e-9 * scale)


def test_the_replay_buffer_keeps_each_robots_intervals_in_order() -> None:
    rng = np.random.default_rng(4)
    buffer = ReplayBuffer(3, 2, capacity=2)
    states = rng.normal(size=(5, 3, 3, 4))
    inputs = rng.normal(size=(5, 2, 3, 2))
    costs = rng.normal(size=(5, 3))
    states[1, 0, 1, 0] = np.nan  # robot 1 drops interval 1
    costs[3, 2] = np.inf  # robot 2 drops interval 3
    buffer.add(states[:2], inputs[:2], costs[:2])
    buffer.add(states[2:], inputs[2:], costs[2:])
    for robot, dropped in ((0, None), (1, 1), (2, 3)):
        keep = [k for k in range(5) if k != dropped]
        np.testing.assert_array_equal(buffer.states(robot), states[keep, :, robot])
        np.testing.assert_array_equal(buffer.inputs(robot), inputs[keep, :, robot])
        np.testing.assert_array_equal(buffer.costs(robot), costs[keep, robot])
    np.testing.assert_array_equal(buffer.count, [5, 4, 4])


def _recorded_robot():
    """Robot 2 of a two-robot crossing after 6 s of recording (no fit yet)."""
    controller = TeamIRLController(warmup=1e9)
    problem = TeamProblem(starts=[[185, 160], [0, 160]], goals=[[0, 0], [185, 0]])
    run_exact_episode(problem, controller, (2.0, 2.0), rng=0, duration=6.0)
    return controller.robots[1]


def test_the_kept_features_are_the_full_evaluation() -> None:
    robot = _recorded_robot()
    data = robot.data()
    half = type(data)(data.states[:20], data.inputs[:20], data.state_cost[:20], data.step)
    robot._features(half)  # kept from an earlier fit on fewer intervals
    kept = robot._features(data)
    robot._prepared = None
    full = robot._features(data)
    for name in ("dpsi", "b_grad", "psi_start"):
        np.testing.assert_array_equal(getattr(kept, name), getattr(full, name))


def test_the_rows_of_eq_19_equal_the_trapezoid_loop_to_the_bit() -> None:
    robot = _recorded_robot()
    data = robot.data()
    prep = robot._features(data)
    weights = robot.basis.nominal_weights() * 1.1
    a, b = _build_rows(prep, data, robot.policy_map, weights, None)
    # the plain reference: each sub-step's trapezoid added in turn, start then end
    n, m1, _, n_u = prep.b_grad.shape
    mu = robot.policy_map.inputs(np.einsum("nsku,k->nsu", prep.b_grad, weights).reshape(-1, n_u))
    mu = mu.reshape(n, m1, n_u)
    cost_mu = robot.policy_map.cost(mu.reshape(-1, n_u)).reshape(n, m1)
    h = data.step
    ref_a, ref_b = prep.dpsi.copy(), data.state_cost.copy()
    for s in range(m1 - 1):
        for end in (s, s + 1):
            delta = data.inputs[:, s] - mu[:, end]
            ref_a += 0.5 * h * np.einsum("nku,nu->nk", prep.b_grad[:, end], delta)
            ref_b += 0.5 * h * cost_mu[:, end]
    assert n > 5 and m1 > 2
    np.testing.assert_array_equal(a, ref_a)
    np.testing.assert_array_equal(b, ref_b)
    assert np.array_equal(prep.dpsi, robot._features(data).dpsi)  # the kept data untouched


def test_the_recorded_costs_equal_the_per_robot_formula() -> None:
    problem, _ = _team(4, seed=7, spread=200.0)
    learner = TeamLearner(problem, IRLConfig(), per_robot=True)
    learner.time_shares = np.array([0.1, 0.2, 0.3, 0.4])
    rng = np.random.default_rng(8)
    states = rng.normal(0, 2, (6, 4, 4, 4))
    applied = rng.uniform(-1, 1, (6, 3, 4, 2))
    got = learner.state_costs(np.zeros(6), np.ones(6), states, applied, running_cost_width=1.0)
    h = IRLConfig().control_period
    for k in range(6):
        for i in range(4):
            q = problem.rho * np.tanh(np.sum(states[k, :, i, :2] ** 2, axis=1))
            want = h * (q[:-1] + q[1:]).sum() / 2 * learner.time_shares[i]
            assert got[k, i] == want


def test_all_or_nothing_acceptance_is_a_setting() -> None:
    problem = TeamProblem(starts=[[185, 160], [0, 160]], goals=[[0, 0], [185, 0]])
    controller = TeamIRLController(team=TeamConfig(per_robot_acceptance=False))
    out = run_exact_episode(problem, controller, (2.0, 2.0), rng=0, duration=8.0)
    assert not controller.learner.per_robot
    assert out["learner"]["fits"] > 0 and out["learner"]["fits"] % 2 == 0  # both robots or none
    assert "robots accepted" not in out["learner"]["reason"]  # the per-robot rule's wording

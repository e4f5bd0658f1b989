"""Policy iteration by IRL: the LQ truth, the off-policy equation, the bounded policy, and the
controller on the single robot (online and episodic)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm, solve_continuous_are, solve_continuous_lyapunov

from mtepp.irl.basis import QuadraticBasis
from mtepp.irl.controller import IRLConfigError, IRLController, run_exact_episode
from mtepp.irl.policy_iteration import (
    IntervalData,
    LearnerError,
    LinearPolicyMap,
    PolicyIterationConfig,
    SaturatedPolicyMap,
    evaluate_policy,
    policy_iteration,
)
from mtepp.problem import TeamProblem

# An open-loop unstable LQ plant; the learner never sees A.
A = np.array([[0.0, 1.0], [0.5, -0.2]])
B = np.array([[0.0], [1.0]])
Q = np.eye(2)
R = np.array([[1.0]])
K0 = np.array([[3.0, 3.0]])  # stabilising: eig(A - B K0) in the left half plane
J_STAR_ROBOT_1 = 57.12  # DESIGN.md: offline optimum, wind (2, 2) known


def _lq_data(
    step: float,
    *,
    m: int = 10,
    n_traj: int = 12,
    length: int = 25,
    gain: np.ndarray = K0,
    noise: float = 0.5,
    seed: int = 0,
) -> IntervalData:
    """Exact ZOH data of dx/dt = A x + B u with behaviour u = -gain x + noise.

    The state cost over each sub-step is exact (Van Loan): with xi = (x, u) and
    dxi/dt = F xi, int x^T Q x ds = xi^T M xi.
    """
    rng = np.random.default_rng(seed)
    n, k = B.shape
    f = np.zeros((n + k, n + k))
    f[:n, :n], f[:n, n:] = A, B
    q_aug = np.zeros((n + k, n + k))
    q_aug[:n, :n] = Q
    van_loan = expm(np.block([[-f.T, q_aug], [np.zeros_like(f), f]]) * step)
    phi = van_loan[n + k :, n + k :]  # e^{F step}
    cost_matrix = phi.T @ van_loan[: n + k, n + k :]
    states, inputs, costs = [], [], []
    for _ in range(n_traj):
        x = rng.normal(size=n) * 2
        for _ in range(length):
            xs, us, c = [x], [], 0.0
            for _ in range(m):
                u = -gain @ x + noise * rng.normal(size=k)
                xi = np.concatenate([x, u])
                c += xi @ cost_matrix @ xi
                x = (phi @ xi)[:n]
                xs.append(x)
                us.append(u)
            states.append(xs)
            inputs.append(us)
            costs.append(c)
    return IntervalData(np.array(states), np.array(inputs), np.array(costs), step=step)


def test_lq_policy_iteration_converges_to_the_riccati_solution() -> None:
    data = _lq_data(0.005)
    basis = QuadraticBasis(2)
    result = policy_iteration(
        basis,
        B,
        LinearPolicyMap(R),
        data,
        initial_policy=lambda x: -x @ K0.T,
        config=PolicyIterationConfig(ridge=0.0, tolerance=1e-9),
    )
    assert result.converged, result.reason
    p_learned = basis.to_matrix(result.weights)
    p_care = solve_continuous_are(A, B, Q, R)
    assert np.linalg.norm(p_learned - p_care) / np.linalg.norm(p_care) < 1e-3


def test_off_policy_equation_holds_to_quadrature_accuracy() -> None:
    """Data from a known value (the Lyapunov solution for -K0 x): eq. 19 holds to O(h^2)."""
    closed = A - B @ K0
    p_true = solve_continuous_lyapunov(closed.T, -(Q + K0.T @ R @ K0))
    basis = QuadraticBasis(2)
    w_true = np.array([p_true[0, 0], 2 * p_true[0, 1], p_true[1, 1]])
    errors = []
    for step in (0.02, 0.01):
        data = _lq_data(step, m=int(round(0.1 / step)))
        w, residual = evaluate_policy(
            basis, B, LinearPolicyMap(R), data, initial_policy=lambda x: -x @ K0.T, ridge=0.0
        )
        errors.append(np.linalg.norm(w - w_true) / np.linalg.norm(w_true))
        assert residual < 1e-3
    assert errors[1] < 1e-4
    assert errors[1] < errors[0] / 3  # second order in the sub-step


def test_saturated_policy_is_eq_15_and_bounded() -> None:
    bound, weight = np.array([1.0, 0.5]), np.array([0.829, 0.829])
    policy = SaturatedPolicyMap(bound, weight)
    b_grad = np.array([[0.3, -0.2], [1e6, -1e6], [-40.0, 3.0]])
    expected = -bound * np.tanh(0.5 * b_grad / weight / bound)
    np.testing.assert_allclose(policy.inputs(b_grad), expected)
    assert np.all(np.abs(policy.inputs(b_grad)) <= bound)


def test_non_convergence_is_a_result() -> None:
    data = _lq_data(0.01, n_traj=2, length=5)
    result = policy_iteration(
        QuadraticBasis(2),
        B,
        LinearPolicyMap(R),
        data,
        initial_policy=lambda x: -x @ K0.T,
        config=PolicyIterationConfig(max_iterations=1),
    )
    assert not result.converged
    assert "no convergence" in result.reason
    assert np.all(np.isfinite(result.weights))


def test_bad_data_is_refused_with_a_message() -> None:
    with pytest.raises(LearnerError, match="one more state than inputs"):
        IntervalData(np.zeros((3, 4, 2)), np.zeros((3, 4, 1)), np.zeros(3), step=0.1)
    with pytest.raises(LearnerError, match="finite"):
        IntervalData(np.full((1, 2, 2), np.nan), np.zeros((1, 1, 1)), np.zeros(1), step=0.1)


# ------------------------------------------------------------------------------ controller
ROBOT_1 = TeamProblem(starts=[[185.0, 160.0]], goals=[[0.0, 0.0]])


def test_online_single_robot_arrives_near_optimal_within_bounds() -> None:
    out = run_exact_episode(ROBOT_1, IRLController(), (2.0, 2.0), rng=0)
    assert np.isfinite(out["arrival_times"][0])
    assert out["J"][0] <= 1.10 * J_STAR_ROBOT_1
    assert out["max_abs_u"] <= 1.0
    summary = out["learner"]
    assert summary["mode"] == "online" and summary["accepted"] > 0
    assert "parked" in summary["reason"]  # learning ran until the robot was home
    assert summary["basis_size"] == 4


def test_same_seed_same_run() -> None:
    a = run_exact_episode(ROBOT_1, IRLController(), (2.0, 2.0), rng=7, duration=20.0)
    b = run_exact_episode(ROBOT_1, IRLController(), (2.0, 2.0), rng=7, duration=20.0)
    np.testing.assert_array_equal(a["rollout"].inputs, b["rollout"].inputs)
    assert a["learner"]["weights"] == b["learner"]["weights"]


def test_episodic_single_robot_arrives() -> None:
    out = run_exact_episode(
        ROBOT_1, IRLController(mode="episodic"), (2.0, 2.0), rng=0, episodic=True
    )
    assert np.isfinite(out["arrival_times"][0])
    assert out["J"][0] <= 1.10 * J_STAR_ROBOT_1
    assert out["learner"]["mode"] == "episodic"
    assert out["learner"]["accepted"] >= 1


def test_rejected_fits_are_reported_not_raised() -> None:
    out = run_exact_episode(
        ROBOT_1, IRLController(max_residual=1e-12), (2.0, 2.0), rng=0, duration=10.0
    )
    summary = out["learner"]
    assert not summary["converged"]
    assert summary["rejected"] > 0 and "rejected" in summary["reason"]


def test_settings_are_validated() -> None:
    with pytest.raises(IRLConfigError, match="unknown IRLController settings"):
        IRLController(tau_flor=2.0)
    with pytest.raises(IRLConfigError, match="tau_floor"):
        IRLController(tau_floor=-1.0)
    with pytest.raises(IRLConfigError, match="needs the harness's simulator"):
        IRLController(mode="episodic").reset(ROBOT_1, rng=0, simulator=None)


@pytest.mark.slow
def test_single_robot_arrives_in_the_mujoco_harness() -> None:
    pytest.importorskip("mujoco")
    from pathlib import Path

    from harness.runner import run_episode
    from harness.scenario import load_scenario

    scenario = load_scenario(Path(__file__).resolve().parents[1] / "models" / "single_robot.xml")
    result = run_episode(scenario, IRLController(), rng=0)
    assert result.arrival_times[0] is not None
    assert result.j_per_robot <= 1.10 * J_STAR_ROBOT_1
    assert result.max_abs_u <= 1.0
    assert result.learner["mode"] == "online"


def test_cli_episodes_option_selects_the_mode() -> None:
    assert IRLController(episodes=None).config.mode == "online"
    episodic = IRLController(episodes=3).config
    assert episodic.mode == "episodic" and episodic.episodes == 3


def test_local_stability_check_of_the_goal() -> None:
    controller = IRLController()
    controller.reset(ROBOT_1, rng=0)
    robot = controller.robots[0]
    nominal = robot.basis.nominal_weights()
    assert robot.locally_stable(nominal)
    flipped = nominal.copy()
    flipped[2] = -flipped[2]  # negative position gain about the goal
    assert not robot.locally_stable(flipped)


def test_short_trip_with_a_tail_wind_arrives() -> None:
    """Regression: 1 s of data once gave a policy that drove the robot away."""
    problem = TeamProblem(starts=[[10.0, 5.0]], goals=[[0.0, 0.0]])
    out = run_exact_episode(problem, IRLController(), (-3.0, 0.0), rng=0, duration=40.0)
    assert np.isfinite(out["arrival_times"][0])


def test_policy_iteration_damps_a_two_cycle() -> None:
    """Adaptive damping turns an oscillating approximate PI into a converging one."""
    data = _lq_data(0.01, n_traj=4, length=10)
    basis = QuadraticBasis(2)
    damped = policy_iteration(
        basis, B, LinearPolicyMap(R), data, initial_policy=lambda x: -x @ K0.T
    )
    assert damped.converged, damped.reason


def test_a_learned_policy_is_exported_and_reused_without_learning() -> None:
    import json

    learned = IRLController(mode="episodic")
    first = run_exact_episode(ROBOT_1, learned, (2.0, 2.0), rng=0, episodic=True)
    state = json.loads(json.dumps(learned.export_state()))  # JSON-ready
    reused = IRLController(mode="episodic")
    reused.load_state(state)
    second = run_exact_episode(ROBOT_1, reused, (2.0, 2.0), rng=0, episodic=True)
    assert second["learner"]["weights"] == first["learner"]["weights"]
    assert second["J"][0] == pytest.approx(first["J"][0], rel=1e-9)
    assert second["learner"]["reason"].startswith("policy loaded")
    assert second["learner"]["learning_wall_time_s"] == 0.0


def test_a_state_that_does_not_fit_is_refused() -> None:
    with pytest.raises(IRLConfigError, match="export_state\\(\\) before reset"):
        IRLController().export_state()
    with pytest.raises(IRLConfigError, match="'weights' list"):
        IRLController().load_state({"w": 1})
    controller = IRLController(mode="episodic")
    controller.load_state({"weights": [[1.0, 2.0]]})
    with pytest.raises(IRLConfigError, match="the basis has 4"):
        run_exact_episode(ROBOT_1, controller, (2.0, 2.0), rng=0, episodic=True)


def test_the_summary_reports_a_history_of_fits() -> None:
    out = run_exact_episode(ROBOT_1, IRLController(), (2.0, 2.0), rng=0)
    learner = out["learner"]
    history = learner["history"]
    assert len(history) == learner["accepted"] + learner["rejected"] > 5
    assert [h["iteration"] for h in history] == list(range(1, len(history) + 1))
    times = [h["time_s"] for h in history]
    assert times == sorted(times) and times[0] >= 1.0  # the first refit after the warm-up
    assert sum(h["accepted"] for h in history) == learner["accepted"]

"""Safe online improvement: the prior as a setting, the ridge toward the prior, acceptance by
the predicted cost, the trust region, and parking (a robot that is home stays home)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mtepp.irl.controller import IRLConfig, IRLConfigError, IRLController, run_exact_episode
from mtepp.irl.policy_iteration import PolicyIterationResult, _solve
from mtepp.irl.robot import _RobotLearner
from mtepp.problem import TeamProblem

ROBOT_1 = TeamProblem(starts=[[185.0, 160.0]], goals=[[0.0, 0.0]])
SHORT = TeamProblem(starts=[[40.0, -30.0]], goals=[[0.0, 0.0]])


def _result(weights: np.ndarray) -> PolicyIterationResult:
    return PolicyIterationResult(np.asarray(weights, float), True, 1, 0.0, 0.0, "constructed")


def _learner_with_data(seed: int = 0) -> tuple[_RobotLearner, np.ndarray]:
    """A robot learner holding 20 s of intervals recorded under the nominal prior (exact world,
    wind (2, 2)), and the state it is in at the end."""
    controller = IRLController(initial_policy="nominal", cost_acceptance=False, warmup=1e9)
    out = run_exact_episode(ROBOT_1, controller, (2.0, 2.0), rng=seed, duration=20.0)
    robot = controller.robots[0]
    assert len(robot.costs) > 100 and out["learner"]["accepted"] == 0  # recorded, never fitted
    robot.config = replace(robot.config, cost_acceptance=True)
    return robot, np.array(robot.states[-1][-1])


def test_the_prior_is_a_setting_and_is_validated() -> None:
    assert IRLConfig().initial_policy in ("pd", "nominal")
    with pytest.raises(IRLConfigError, match="initial_policy must be 'pd' or 'nominal'"):
        IRLConfig(initial_policy="lqr")
    with pytest.raises(IRLConfigError, match="prior_ridge must be >= 0"):
        IRLConfig(prior_ridge=-1.0)


def test_the_nominal_prior_frozen_never_fits_and_arrives() -> None:
    controller = IRLController(initial_policy="nominal", learn=False)
    out = run_exact_episode(ROBOT_1, controller, (2.0, 2.0), rng=0)
    summary = out["learner"]
    assert summary["fits"] == 0 and summary["initial_policy"] == "nominal"
    assert not summary["learn"]
    nominal = controller.robots[0].basis.nominal_weights()
    assert summary["weights"][0] == pytest.approx(nominal.tolist())
    assert np.isfinite(out["arrival_times"][0])


def test_the_ridge_pulls_toward_the_prior_not_toward_zero() -> None:
    rng = np.random.default_rng(0)
    a = rng.normal(size=(50, 4))
    b = a @ np.array([1.0, 2.0, 3.0, 4.0]) + 0.01 * rng.normal(size=50)
    prior = np.array([10.0, -5.0, 0.5, 7.0])
    free, _ = _solve(a, b, 1e-9)
    pulled, _ = _solve(a, b, 1e-9, prior=prior, prior_ridge=1e6)
    half, _ = _solve(a, b, 1e-9, prior=prior, prior_ridge=1.0)
    np.testing.assert_allclose(free, [1, 2, 3, 4], atol=0.02)
    np.testing.assert_allclose(pulled, prior, rtol=1e-4)
    # in between: strictly closer to the prior than the free fit, on every weight
    assert np.all(np.abs(half - prior) < np.abs(free - prior))


def test_acceptance_never_deploys_a_fit_predicted_to_cost_more() -> None:
    """Constructed candidates around the deployed nominal weights: whatever ``vet`` deploys
    is predicted (by the data) not to cost more than the deployed policy; one with a third of
    the cross weight (it brakes early: about four times the cost to go) is refused."""
    robot, now = _learner_with_data()
    deployed = robot.weights.copy()
    worse = deployed * np.array([1.0, 1.0, 0.3, 1.0])
    weights, why = robot.vet(_result(worse), now)
    assert weights is None and why.startswith("predicted cost")
    rng = np.random.default_rng(1)
    states = np.vstack([np.array([s[0] for s in robot.states[-34:]]), now[None]])
    deployed_some = refused_some = False
    for _ in range(12):
        candidate = deployed * np.exp(rng.normal(0.0, 0.2, size=deployed.shape))
        weights, why = robot.vet(_result(candidate), now)
        old, new = robot.predicted_costs(deployed, candidate, states)
        if weights is None:
            refused_some = True
            if why.startswith("predicted cost"):
                assert new > old
        else:
            deployed_some = True
            assert new <= old
    assert deployed_some and refused_some


def test_the_trust_region_shortens_a_large_step() -> None:
    robot, now = _learner_with_data()
    robot.config = IRLConfig(initial_policy="nominal", trust_region=0.05, cost_acceptance=False)
    deployed = robot.weights.copy()
    far = deployed * np.array([3.0, 0.5, 2.0, 1.5])
    weights, why = robot.vet(_result(far), now)
    assert why == "accepted"
    assert robot.policy_change(deployed, weights) == pytest.approx(0.05, rel=1e-9)
    # on the line between the deployed and the fitted weights
    step = (weights - deployed) / (far - deployed)
    np.testing.assert_allclose(step, step[0])


def test_a_parked_robot_stops_learning_and_probing() -> None:
    controller = IRLController()
    out = run_exact_episode(SHORT, controller, (1.0, -1.0), rng=0, duration=60.0)
    summary = out["learner"]
    parked = summary["parked_at_s"][0]
    assert parked is not None and "parked" in summary["reason"]
    fits = [h["time_s"] for h in summary["history"]]
    assert max(fits) <= parked + 1e-9  # no fit after parking
    roll = out["rollout"]
    after = roll.times[:-1] > parked + 1.0
    # no probing: the inputs after parking are smooth (the probe's 0.3-3 Hz at 0.1 would show)
    assert np.max(np.abs(np.diff(roll.inputs[after, 0], axis=0))) < 0.02


def _gust(seed: int, sigma: float, tau: float, mean: tuple[float, float]):
    """An Ornstein-Uhlenbeck gust per axis, held per 0.05 s (a function of t, drawn once)."""
    rng = np.random.default_rng(seed)
    h = 0.05
    steps = 6001
    a = np.exp(-h / tau)
    w = np.zeros((steps, 2))
    for k in range(1, steps):
        w[k] = a * w[k - 1] + sigma * np.sqrt(1 - a * a) * rng.normal(size=2)
    w += np.asarray(mean)

    def wind(t: float) -> np.ndarray:
        return w[min(int(round(t / h)), steps - 1)]

    return wind


@pytest.mark.parametrize("seed", [3, 11])
def test_a_parked_robot_stays_home_under_gusts(seed: int) -> None:
    """Regression: under gusts the learner never sensed "home" (speed rule), kept refitting
    and a refit after parking drove the robot away. Gusts from seeds, sigma 0.5 m/s, 300 s."""
    wind = _gust(seed, sigma=0.5, tau=5.0, mean=(1.0, 1.0))
    out = run_exact_episode(ROBOT_1, IRLController(), wind, rng=seed, duration=300.0)
    roll = out["rollout"]
    parked = out["learner"]["parked_at_s"][0]
    assert parked is not None and parked < 120.0
    distance = np.linalg.norm(roll.positions[:, 0] - ROBOT_1.goals[0], axis=1)
    assert np.max(distance[roll.times >= parked]) <= 2.0


@pytest.mark.slow
@pytest.mark.parametrize(("n_robots", "seed"), [(2, 100), (2, 121)])
def test_generated_layouts_learning_is_no_worse_than_its_prior_and_never_creeps(
    tmp_path, n_robots: int, seed: int
) -> None:
    """Regression for the creeping robot (home at 86 s after being 30 m off at 20 s, learned
    weights far from its teammates'): on generated layouts (`mtepp generate`) the learner is
    within 1% of its nominal prior frozen, and every robot covers its last 30 m in under 15 s
    (about 9 s measured; the creep took over 60 s)."""
    from harness.runner import RunSettings, run_episode
    from harness.scenario import load_scenario
    from harness.scenario.generate import generate_scenario
    from mtepp.irl.team import TeamIRLController

    path = tmp_path / "generated.xml"
    path.write_text(generate_scenario(n_robots=n_robots, seed=seed))
    scenario = load_scenario(str(path))
    settings = RunSettings(duration=100.0)
    learned = run_episode(scenario, TeamIRLController(), settings=settings, rng=0)
    prior = run_episode(scenario, TeamIRLController(learn=False), settings=settings, rng=0)
    assert learned.success and prior.success
    assert learned.j_per_robot <= 1.01 * prior.j_per_robot
    tr = learned.trajectory
    distance = np.linalg.norm(tr.positions - scenario.problem.goals, axis=2)
    for i, arrived in enumerate(learned.arrival_times):
        entered = tr.times[np.argmax(distance[:, i] < 30.0)]
        assert arrived - entered < 15.0


@pytest.mark.parametrize("damping", [1.0, 2.5])
def test_a_parked_robot_holds_with_the_pd_of_its_gain_and_damping_ratio(damping: float) -> None:
    """``B_s U = -(omega^2 e + 2 zeta omega g)`` for a parked robot, the learned law otherwise;
    ``park_damping = 1`` is the critically damped PD exactly."""
    controller = IRLController(park_gain=0.8, park_damping=damping)
    run_exact_episode(ROBOT_1, controller, (2.0, 2.0), duration=1.0)
    law = controller.law
    z = np.array([[0.3, -0.2, 0.5, 0.1]])
    arguments = np.array([[0.7, -0.7]])
    assert np.array_equal(law.hold(z, arguments), arguments)  # not parked: unchanged
    law.parked[:] = True
    expected = -(0.64 * z[:, :2] + 2 * damping * 0.8 * z[:, 2:]) / ROBOT_1.input_gain
    np.testing.assert_allclose(law.hold(z, arguments), expected, rtol=1e-15)
    with pytest.raises(IRLConfigError, match="park_damping must be a positive number"):
        IRLConfig(park_damping=0.0)

"""The Kalman filter's state estimate and the learner's ``IRLConfig.state_estimate``."""

from __future__ import annotations

import numpy as np
import pytest

from mtepp.estimation import KalmanWindConfig, KalmanWindEstimator
from mtepp.interface import Observation
from mtepp.irl.config import IRLConfig, IRLConfigError
from mtepp.irl.controller import IRLController
from mtepp.problem import TeamProblem

H = 0.05  # the control period


def _track(
    *,
    n: int,
    steps: int,
    rng: np.random.Generator,
    position_noise: float = 0.0,
    velocity_noise: float = 0.0,
    wind=(0.8, -0.5),
):
    """Eq. 1 under held sinusoidal inputs (``B_s = 1``), sensed with Gaussian noise; returns
    the filtered ``L`` and ``V``, the sensed ones and the true ones, each ``(steps, n, 2)``.
    """
    estimator = KalmanWindEstimator(np.ones((n, 2)), control_period=H, config=KalmanWindConfig())
    L, V = np.zeros((n, 2)), np.zeros((n, 2))
    W = np.broadcast_to(np.asarray(wind, dtype=float), (n, 2))
    phase = rng.uniform(0, 2 * np.pi, (n, 2))
    filtered, sensed, truth = [], [], []
    for k in range(steps):
        t = k * H
        obs = Observation(
            t,
            L + rng.normal(0, position_noise, L.shape) if position_noise else L.copy(),
            V + rng.normal(0, velocity_noise, V.shape) if velocity_noise else V.copy(),
            0.0,
        )
        estimator.update(obs)
        filtered.append(np.stack([estimator.positions, estimator.velocities]))
        sensed.append(np.stack([obs.positions, obs.velocities]))
        truth.append(np.stack([L, V]))
        u = np.sin(0.4 * t + phase)
        estimator.hold(u)
        L = L + (V + W) * H + 0.5 * u * H * H
        V = V + u * H
    return np.array(filtered), np.array(sensed), np.array(truth)


def test_before_the_first_observation_there_is_no_state_estimate():
    estimator = KalmanWindEstimator(np.ones((2, 2)), control_period=H)
    assert estimator.positions is None and estimator.velocities is None
    obs = Observation(0.0, np.array([[1.0, 2.0], [3.0, 4.0]]), np.array([[0.5, 0], [0, -1]]), 0.0)
    estimator.update(obs)
    assert np.array_equal(estimator.positions, obs.positions)
    assert np.array_equal(estimator.velocities, obs.velocities)
    estimator.positions[0, 0] = 99.0  # a copy: the caller cannot change the filter's state
    assert estimator.positions[0, 0] == 1.0


def test_on_clean_sensors_the_filtered_state_is_the_sensed_one():
    filtered, sensed, _ = _track(n=3, steps=400, rng=np.random.default_rng(1))
    assert filtered.shape == (400, 2, 3, 2)
    # the model is exact here and the noise stays at its floors (1 mm, 1 mm/s): the filter
    # follows the samples to rounding, far closer than the floors
    assert np.max(np.abs(filtered[:, 0] - sensed[:, 0])) < 1e-9
    assert np.max(np.abs(filtered[:, 1] - sensed[:, 1])) < 1e-9


def test_under_noise_the_filtered_state_is_closer_to_the_truth_than_the_sensed_one():
    filtered, sensed, truth = _track(
        n=3, steps=1200, rng=np.random.default_rng(2), position_noise=0.5, velocity_noise=0.1
    )
    late = slice(200, None)  # after the noise estimate has settled (10 s)

    def rms(a):
        return np.sqrt(np.mean(a[late] ** 2))

    # measured 0.18 of 0.50 m and 0.057 of 0.10 m/s
    for index, sigma, ratio in ((0, 0.5, 0.5), (1, 0.1, 0.75)):
        raw = rms(sensed[:, index] - truth[:, index])
        est = rms(filtered[:, index] - truth[:, index])
        assert raw == pytest.approx(sigma, rel=0.1)
        assert est < ratio * raw, (index, est, raw)


@pytest.mark.parametrize(
    ("settings", "words"),
    [
        (
            {"state_estimate": "filtered", "wind_estimate": "difference"},
            "state_estimate='filtered' needs wind_estimate='kalman'.*got "
            "wind_estimate='difference'; use state_estimate='sensed' or 'auto'",
        ),
        (
            {"state_estimate": "smoothed"},
            "state_estimate must be 'auto', 'filtered' or 'sensed'; got 'smoothed'",
        ),
    ],
)
def test_bad_state_estimate_settings_name_the_field_and_the_fix(settings, words):
    with pytest.raises(IRLConfigError, match=words):
        IRLConfig(**settings)
    with pytest.raises(IRLConfigError, match=words):
        IRLController(**settings)


def _closed_loop(state_estimate: str, wind_estimate: str, seed: int, steps: int = 300):
    """One robot under the learner on eq. 1, sensed with ``noise`` (0.5 m, 0.1 m/s); returns
    the position error of the learner's ``z`` and of the sensed positions after 5 s (RMS, m).
    """
    problem = TeamProblem(starts=[[0.0, 0.0]], goals=[[40.0, 10.0]])
    controller = IRLController(state_estimate=state_estimate, wind_estimate=wind_estimate)
    controller.reset(problem, rng=seed)
    rng = np.random.default_rng(seed)
    L, V, W = np.zeros((1, 2)), np.zeros((1, 2)), np.array([[0.8, -0.5]])
    z_error, raw_error = [], []
    for k in range(steps):
        sensed = L + rng.normal(0, 0.5, L.shape)
        obs = Observation(k * H, sensed, V + rng.normal(0, 0.1, V.shape), 0.0)
        u = controller.act(obs)
        if k >= 100:
            z_error.append(controller._z_now[:, :2] - (L - problem.goals))
            raw_error.append(sensed - L)
        L = L + (V + W) * H + 0.5 * u * H * H
        V = V + u * H
    return np.sqrt(np.mean(np.square(z_error))), np.sqrt(np.mean(np.square(raw_error)))


def test_the_learner_reads_the_filtered_state_when_told():
    filtered, raw = _closed_loop("filtered", "kalman", seed=3)
    assert filtered < 0.6 * raw  # measured 0.21 of 0.50 m
    auto, _ = _closed_loop("auto", "kalman", seed=3)
    assert auto == filtered
    sensed, raw = _closed_loop("sensed", "kalman", seed=3)
    assert sensed == pytest.approx(raw, rel=1e-9)
    # the differencing estimate has no state estimate: "auto" reads the observation
    difference, raw = _closed_loop("auto", "difference", seed=3)
    assert difference == pytest.approx(raw, rel=1e-9)


def _final_distances(state_estimate: str) -> tuple[np.ndarray, list]:
    """Run 2 of the paper scenario's ``noise`` suite (``bench/faults.py``, seed 0): the true
    distances to the goals at the end (about 6 s for both), and the times each robot first
    reached its goal. Measured: filtered 0.10, 0.12, 0.18 m; sensed 0.11, 184, 322 m.
    """
    from harness.runner import run_episode
    from harness.scenario import load_scenario
    from mtepp.irl.team import TeamIRLController

    scenario = load_scenario("models/paper_three_robots.xml")
    last = []
    result = run_episode(
        scenario,
        TeamIRLController(state_estimate=state_estimate),
        disturbance="random-constant:max_speed=2",
        faults=["noise:position=0.5,velocity=0.1"],
        rng=8597659618385908031,
        observers=[lambda sample: last.append(sample.positions)],
    ).to_dict()
    distances = np.linalg.norm(last[-1] - scenario.problem.goals, axis=1)
    return distances, result["reached_times"]


def test_under_noise_the_learner_on_its_filtered_state_ends_closer_to_its_goals():
    filtered, reached = _final_distances("auto")
    assert all(t is not None for t in reached)
    assert np.all(filtered < 1.0), filtered
    sensed, reached = _final_distances("sensed")
    assert any(t is None for t in reached)  # a robot that never got within 1 m below 0.1 m/s
    assert np.max(sensed) > 10 * np.max(filtered), (sensed, filtered)

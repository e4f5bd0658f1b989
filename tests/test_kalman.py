"""The Kalman wind estimate (mtepp.estimation.kalman) against closed forms and its own
covariance, and the learner's choice of wind estimate."""

from __future__ import annotations

import numpy as np
import pytest

from mtepp.estimation import (
    KalmanWindBank,
    KalmanWindConfig,
    KalmanWindError,
    KalmanWindEstimator,
    WindEstimator,
    wind_track,
)
from mtepp.interface import Observation, Rollout
from mtepp.irl.config import IRLConfig, IRLConfigError
from mtepp.irl.controller import IRLController

H = 0.05  # the control period


def _world(
    estimator,
    *,
    n: int,
    steps: int,
    wind: np.ndarray,
    rng: np.random.Generator,
    position_noise: float = 0.0,
    velocity_noise: float = 0.0,
    strength: float = 1.0,
    latency: int = 0,
    wind_walk: float = 0.0,
    inputs=None,
    stop_at: int | None = None,
):
    """Eq. 1 in closed form under held inputs (``B_s = 1``, the motors deliver ``strength``
    times the command), sensed with Gaussian noise, observations ``latency`` periods old.
    Returns the estimates and the true winds at the observations' times, ``(steps, n, 2)``.
    """
    L = np.zeros((n, 2))
    V = np.zeros((n, 2))
    W = np.array(np.broadcast_to(wind, (n, 2)), dtype=float)
    sensed, truth, estimates, winds = [], [], [], []
    phase = rng.uniform(0, 2 * np.pi, (n, 2))
    for k in range(steps):
        t = k * H
        sensed.append(
            Observation(
                t,
                L + rng.normal(0, position_noise, L.shape) if position_noise else L.copy(),
                V + rng.normal(0, velocity_noise, V.shape) if velocity_noise else V.copy(),
                0.0,
            )
        )
        truth.append(W.copy())
        seen = max(0, k - latency)
        estimates.append(estimator.update(sensed[seen]).copy())
        winds.append(truth[seen])
        u = np.sin(0.4 * t + phase) if inputs is None else np.broadcast_to(inputs, (n, 2))
        estimator.hold(u)
        a = strength * u
        if stop_at is not None and k >= stop_at:  # stopped dead: no input, no ground speed
            a, V = 0.0 * a, -W
        L = L + (V + W) * H + 0.5 * a * H * H
        V = V + a * H
        if wind_walk:
            W = W + rng.normal(0, wind_walk * np.sqrt(H), W.shape)
    return np.array(estimates), np.array(winds)


def _filter(n: int, **config) -> KalmanWindEstimator:
    return KalmanWindEstimator(np.ones((n, 2)), control_period=H, config=KalmanWindConfig(**config))


def test_constant_wind_without_noise_is_estimated_exactly():
    rng = np.random.default_rng(0)
    wind = rng.uniform(-3, 3, (5, 2))
    estimates, _ = _world(_filter(5), n=5, steps=60, wind=wind, rng=rng)
    assert np.all(estimates[0] == 0)  # one observation: nothing known
    assert np.max(np.abs(estimates[1:] - wind)) < 1e-12  # two: exact, and it stays


def test_without_noise_it_is_the_exact_differencing_without_its_lag():
    rng = np.random.default_rng(1)
    n, steps = 3, 200
    # a gust: the wind walks; differencing gives the mean wind of the last period exactly
    kalman, winds = _world(_filter(n), n=n, steps=steps, wind=1.0, rng=rng, wind_walk=0.5)
    rng = np.random.default_rng(1)
    raw, _ = _world(
        WindEstimator(time_constant=0.0), n=n, steps=steps, wind=1.0, rng=rng, wind_walk=0.5
    )
    lagged, _ = _world(
        WindEstimator(time_constant=0.1),
        n=n,
        steps=steps,
        wind=1.0,
        rng=np.random.default_rng(1),
        wind_walk=0.5,
    )

    def error(estimates):
        return np.sqrt(np.mean((estimates[20:] - winds[20:]) ** 2))

    # the wind walks 0.11 m/s per period: no estimate from the past does much better than that
    assert error(kalman) < 1.05 * error(raw)
    assert error(kalman) < 0.8 * error(lagged)  # the learner's old estimate lags 0.1 s


def test_known_noise_the_error_variance_is_the_filters_covariance():
    """Noise levels told, the model exact (constant wind, no walk): the covariance is the
    exact error covariance of the estimate, over 2000 robots (4000 axes)."""
    n = 2000
    rng = np.random.default_rng(2)
    estimator = _filter(
        n,
        wind_drift=0.0,
        acceleration_noise=0.0,
        position_noise=0.5,
        velocity_noise=0.1,
        noise_window=0.0,
    )
    wind = rng.uniform(-2, 2, (n, 2))
    estimates, _ = _world(
        estimator, n=n, steps=100, wind=wind, rng=rng, position_noise=0.5, velocity_noise=0.1
    )
    error = estimates[-1] - wind
    predicted = estimator.covariance[:, 2, 2]
    assert np.allclose(predicted, predicted[0])
    ratio = np.mean(error**2) / predicted[0]
    assert 0.9 < ratio < 1.1, ratio  # the sample variance's 1-sigma spread is 2 %
    assert abs(np.mean(error)) < 4 * np.sqrt(predicted[0] / error.size)


def test_a_walking_wind_of_the_models_density_gives_the_predicted_variance():
    n = 2000
    rng = np.random.default_rng(3)
    estimator = _filter(n, wind_drift=0.5, position_noise=0.5, velocity_noise=0.1, noise_window=0)
    estimates, winds = _world(
        estimator,
        n=n,
        steps=200,
        wind=0.0,
        rng=rng,
        position_noise=0.5,
        velocity_noise=0.1,
        wind_walk=0.5,
    )
    ratio = np.mean((estimates[-1] - winds[-1]) ** 2) / estimator.covariance[0, 2, 2]
    assert 0.85 < ratio < 1.15, ratio


def test_unknown_noise_is_estimated_from_the_samples():
    """Default settings (noise floors of 1 mm and 1 mm/s, a wind drift of 1 m/s per sqrt(s)),
    a wind that walks at that rate: the noise found is the sensors', and the estimate's error
    is what the filter predicts."""
    n = 1000
    rng = np.random.default_rng(4)
    estimator = _filter(n)
    sensed = {"position_noise": 0.5, "velocity_noise": 0.1}
    estimates, winds = _world(estimator, n=n, steps=400, wind=0.0, rng=rng, wind_walk=1.0, **sensed)
    noise = estimator.noise.mean(axis=0)
    assert noise == pytest.approx([0.5, 0.1], rel=0.05)
    error = estimates[-1] - winds[-1]
    ratio = np.mean(error**2) / np.mean(estimator.covariance[:, 2, 2])
    assert 0.85 < ratio < 1.15, ratio
    # differencing positions this noisy is far worse (the learner's old estimate)
    old, _ = _world(
        WindEstimator(time_constant=0.1),
        n=n,
        steps=400,
        wind=0.0,
        rng=np.random.default_rng(4),
        wind_walk=1.0,
        **sensed,
    )
    assert np.sqrt(np.mean((old[-1] - winds[-1]) ** 2)) > 5 * np.sqrt(np.mean(error**2))


@pytest.mark.parametrize("noisy", [False, True])
def test_a_weaker_motor_than_the_model_leaves_the_wind_unbiased(noisy):
    """The motors deliver 70 % of the command the filter was told; the constant command is the
    worst case (the missing acceleration never averages out). The sensed velocity corrects
    the model, and the wind estimate stays unbiased."""
    n = 400
    rng = np.random.default_rng(5)
    wind = rng.uniform(-2, 2, (n, 2))
    sigma = (0.5, 0.1) if noisy else (0.0, 0.0)
    estimates, _ = _world(
        _filter(n),
        n=n,
        steps=400,
        wind=wind,
        rng=rng,
        position_noise=sigma[0],
        velocity_noise=sigma[1],
        strength=0.7,
        inputs=np.array([1.0, -1.0]),
    )
    bias = np.mean(estimates[200:] - wind, axis=(0, 1))  # per axis, over robots and time
    # the mismatch is 0.3 m/s^2; a filter that believed its input model would be off by
    # metres per second within seconds
    assert np.all(np.abs(bias) < (0.03 if noisy else 1e-3)), bias


def test_late_and_repeated_observations_use_the_inputs_of_their_time():
    rng = np.random.default_rng(6)
    wind = np.array([[1.5, -0.5]])
    estimates, _ = _world(_filter(1), n=1, steps=80, wind=wind, rng=rng, latency=2)
    assert np.max(np.abs(estimates[30:] - wind)) < 1e-9
    estimator = _filter(1)
    first = Observation(0.0, np.zeros((1, 2)), np.zeros((1, 2)), 0.0)
    estimator.update(first)
    estimator.hold(np.ones((1, 2)))
    before = estimator.estimate.copy()
    assert np.array_equal(estimator.update(first), before)  # a repeat changes nothing


def test_wind_track_is_the_estimate_a_controller_would_have_had():
    rng = np.random.default_rng(7)
    steps, n = 40, 2
    times = np.arange(steps + 1) * H
    inputs = rng.uniform(-1, 1, (steps, n, 2))
    wind = np.array([0.7, -1.1])
    L = np.zeros((steps + 1, n, 2))
    V = np.zeros_like(L)
    for k in range(steps):
        L[k + 1] = L[k] + (V[k] + wind) * H + 0.5 * inputs[k] * H * H
        V[k + 1] = V[k] + inputs[k] * H
    rollout = Rollout(times, L, V, inputs, np.zeros(steps + 1))
    track = wind_track(rollout, _filter(n))
    assert track.shape == (steps + 1, n, 2)
    assert np.max(np.abs(track[10:] - wind)) < 1e-9
    old = wind_track(rollout, WindEstimator(time_constant=0.1))
    assert np.max(np.abs(old[1:] - wind)) < 1e-9


@pytest.mark.parametrize(
    ("settings", "words"),
    [
        ({"wind_drift": -1.0}, "KalmanWindConfig.wind_drift must be a finite number >= 0"),
        ({"noise_window": np.nan}, "KalmanWindConfig.noise_window"),
        ({"position_noise": 0.0}, "KalmanWindConfig.position_noise must be a positive number"),
        ({"velocity_noise": -1e-3}, "e.g. 1e-3"),
        ({"acceleration_noise": np.inf}, "KalmanWindConfig.acceleration_noise"),
    ],
)
def test_bad_filter_settings_name_the_field_and_the_fix(settings, words):
    with pytest.raises(KalmanWindError, match=words.replace(".", r"\.")):
        KalmanWindConfig(**settings)
    assert issubclass(KalmanWindError, ValueError)


def test_bad_filter_inputs_are_named():
    with pytest.raises(KalmanWindError, match="input_gain must be a positive"):
        KalmanWindEstimator(np.zeros((2, 2)), control_period=H)
    with pytest.raises(KalmanWindError, match="control_period must be a positive"):
        KalmanWindEstimator(np.ones((2, 2)), control_period=0.0)
    estimator = _filter(2)
    with pytest.raises(KalmanWindError, match=r"inputs must have shape \(2, 2\); got \(3, 2\)"):
        estimator.hold(np.zeros((3, 2)))
    with pytest.raises(KalmanWindError, match="positions and velocities must have shape"):
        estimator.update(Observation(0.0, np.zeros((3, 2)), np.zeros((3, 2)), 0.0))


@pytest.mark.parametrize(
    ("settings", "words"),
    [
        ({"wind_estimate": "ekf"}, "wind_estimate must be 'kalman' or 'difference'; got 'ekf'"),
        ({"wind_drift": -0.5}, "wind_drift must be >= 0"),
        ({"wind_noise_window": np.inf}, "wind_noise_window must be >= 0"),
        ({"wind_acceleration_noise": -1}, "wind_acceleration_noise must be >= 0"),
        ({"wind_noise_floor": (0.0, 1e-3)}, r"wind_noise_floor must be \(position m, velocity"),
        ({"wind_noise_floor": (1e-3,)}, r"e\.g\. \(1e-3, 1e-3\); got \(0\.001,\)"),
        ({"wind_noise_floor": ("a", "b")}, "wind_noise_floor must be"),
    ],
)
def test_bad_learner_settings_name_the_field(settings, words):
    with pytest.raises(IRLConfigError, match=words):
        IRLConfig(**settings)
    with pytest.raises(IRLConfigError, match=words):
        IRLController(**settings)


def test_the_learner_builds_the_estimate_it_is_told():
    from mtepp.problem import TeamProblem

    problem = TeamProblem(starts=[[0.0, 0.0]], goals=[[10.0, 0.0]])
    for kind, cls in (("kalman", KalmanWindEstimator), ("difference", WindEstimator)):
        controller = IRLController(wind_estimate=kind)
        controller.reset(problem, rng=0)
        assert type(controller.estimator) is cls
    controller = IRLController(wind_noise_floor=(0.2, 0.05), wind_noise_window=0.0)
    controller.reset(problem, rng=0)
    assert controller.estimator.noise[0] == pytest.approx([0.2, 0.05])


def test_a_motor_that_delivers_nothing_does_not_make_the_filter_diverge():
    """The model's worst error: a saturated command the motors ignore (a stopped robot,
    1 m/s^2 missing). The noise estimate does not read the model's error as sensor noise."""
    n = 50
    rng = np.random.default_rng(8)
    wind = rng.uniform(-2, 2, (n, 2))
    estimator = _filter(n)
    estimates, _ = _world(
        estimator, n=n, steps=600, wind=wind, rng=rng, strength=0.0, inputs=np.array([1.0, 1.0])
    )
    assert np.all(estimator.noise <= 1.1e-3)
    assert np.max(np.abs(estimates[100:] - wind)) < 0.01


def test_a_robot_stopped_dead_is_a_velocity_jump_not_wind():
    """At about 9 m/s the ground velocity is set to zero (the ``stop`` fault's ``hold``): the filter
    takes the new velocity as a jump and its wind estimate does not move; the noise estimate
    stays at its floors."""
    n = 4
    rng = np.random.default_rng(9)
    wind = rng.uniform(-2, 2, (n, 2))
    estimator = _filter(n)
    estimates, _ = _world(
        estimator, n=n, steps=240, wind=wind, rng=rng, inputs=np.array([1.0, 0.5]), stop_at=160
    )
    assert np.all(estimator.jumps == 1)
    assert np.max(np.abs(estimates[160:] - wind)) < 0.05
    assert np.all(estimator.noise <= 1.1e-3)


# The learner's paper run (`mtepp run models/paper_three_robots.xml --seed 0`) with the paper's
# differencing wind estimate (`wind_estimate="difference"`): pinned, so a change to the Kalman
# default cannot move the differencing setting. A deliberate change of the learner elsewhere
# (e.g. the plan round parked robots' static margin, the pair term's horizon) re-pins it.
DIFFERENCE_RECORD = {
    "J_per_robot": 158.2249469168497,
    "J_team": 84.10509111880583,
    "V": 78.37683942492,
    "arrival_times": [42.42000000000013, 44.68999999999968, 31.78000000000217],
    "min_separation": 42.16933361336106,
    "learner": {
        "iterations": 278,
        "fits": 119,
        "accepted": 20,
        "weights": [
            [1.0238896215866773, 9.946204952761923, 10.173253166572986, 3.272337886374411],
            [1.0111776173313334, 10.278410556888472, 10.322445738948133, 3.2264713221833374],
            [0.9972538102591592, 10.49250475767974, 10.521519368122203, 3.266285838107173],
        ],
    },
}


def test_the_differencing_setting_gives_the_learner_of_before_exactly():
    from harness.runner import run_episode
    from harness.scenario import load_scenario
    from mtepp.irl.team import TeamIRLController

    scenario = load_scenario("models/paper_three_robots.xml")
    got = run_episode(scenario, TeamIRLController(wind_estimate="difference"), rng=0).to_dict()
    for key in ("J_per_robot", "J_team", "V", "min_separation"):
        assert got[key] == pytest.approx(DIFFERENCE_RECORD[key], rel=1e-7), key
    assert got["arrival_times"] == pytest.approx(DIFFERENCE_RECORD["arrival_times"], rel=1e-7)
    for key in ("iterations", "fits", "accepted"):
        assert got["learner"][key] == DIFFERENCE_RECORD["learner"][key], key
    weights = np.array(got["learner"]["weights"])
    assert np.allclose(weights, DIFFERENCE_RECORD["learner"]["weights"], rtol=1e-7, atol=0)


def _streams(runs: int, n: int, steps: int, rng: np.random.Generator):
    """Each run's observations and inputs, the runs unlike each other: latency, lost
    observations, noisy sensors, a clock offset, a robot stopped dead (eq. 1, ``B_s = 1.3``).
    """
    out = []
    for b in range(runs):
        L, V = np.zeros((n, 2)), np.zeros((n, 2))
        W = rng.uniform(-2, 2, (n, 2))
        noise = 0.1 * (b % 2)
        sensed, seen, inputs = [], [], []
        for k in range(steps):
            t = k * H + (0.013 if b % 5 == 4 else 0.0)
            sensed.append(
                Observation(
                    t, L + rng.normal(0, noise, L.shape), V + rng.normal(0, noise, V.shape), 0.0
                )
            )
            late = max(0, k - b % 3)
            if b % 4 == 1 and rng.uniform() < 0.2:  # lost: the one before comes again
                late = max(0, late - 1)
            seen.append(sensed[late])
            u = rng.uniform(-1, 1, (n, 2))
            inputs.append(u)
            a = 1.3 * u
            if b == 2 and k > 50:
                a, V = 0.0 * a, -W
            L = L + (V + W) * H + 0.5 * a * H * H
            V = V + a * H
        out.append((seen, inputs))
    return out


def test_a_bank_of_runs_gives_each_run_its_estimates_alone_to_the_bit():
    """The array filter over the robots of several runs (a Monte Carlo batch) is element by
    element: every run's estimates, state, covariance, noise and jumps are the ones it has
    alone, whatever the others do (latency, lost observations, noise, a jump) and when a run
    leaves the bank early."""
    runs, n, steps = 7, 3, 200
    data = _streams(runs, n, steps, np.random.default_rng(10))
    gain = np.full((n, 2), 1.3)
    alone = [KalmanWindEstimator(gain, control_period=H) for _ in range(runs)]
    members = [KalmanWindEstimator(gain, control_period=H) for _ in range(runs)]
    bank = KalmanWindBank.join(members)
    assert bank is not None and bank.runs == runs
    for k in range(steps):
        live = [b for b in range(runs) if not (b == 6 and k > 120)]
        seen = [data[b][0][k] for b in live]
        expected = np.concatenate([alone[b].update(o) for b, o in zip(live, seen)])
        got = bank.update(
            live,
            [o.time for o in seen],
            np.concatenate([o.positions for o in seen]),
            np.concatenate([o.velocities for o in seen]),
        )
        assert np.array_equal(got, expected), k
        for b in live:
            alone[b].hold(data[b][1][k])
            members[b].hold(data[b][1][k])
    for b in range(runs):
        for name in ("estimate", "state", "covariance", "noise", "jumps", "positions"):
            assert np.array_equal(getattr(members[b], name), getattr(alone[b], name)), (b, name)
    assert alone[2].jumps.sum() > 0 and members[1].noise[0, 0] > 0.05  # the cases happened
    other = KalmanWindEstimator(np.ones((n + 1, 2)), control_period=H)
    assert KalmanWindBank.join([alone[0], other]) is None  # another team size: not joined
    with pytest.raises(KalmanWindError, match=r"must have shape \(6, 2\) and times 2 entries"):
        bank.update([0, 1], [1.0, 1.0], np.zeros((3, 2)), np.zeros((3, 2)))
    with pytest.raises(KalmanWindError, match=r"inputs must have shape \(3, 2\); got \(2, 2\)"):
        bank.hold(0, np.zeros((2, 2)))


def _joseph_update(P, x, y, variance):
    """The textbook update of one robot: gain by ``np.linalg.solve``, Joseph form."""
    R = np.diag(variance)
    Hm = np.hstack([np.eye(2), np.zeros((2, 1))])
    S = Hm @ P @ Hm.T + R
    K = np.linalg.solve(S, Hm @ P).T
    keep = np.eye(3) - K @ Hm
    return x + (K @ (y - x[:, :2]).T).T, keep @ P @ keep.T + K @ R @ K.T


def test_the_closed_form_update_is_the_textbook_one():
    """The 2 x 2 closed form of the update (state and covariance) against the gain from
    ``np.linalg.solve`` and the Joseph form, on random covariances and noise levels."""
    rng = np.random.default_rng(11)
    n = 50
    estimator = _filter(n, noise_window=0.0)
    first = Observation(0.0, rng.normal(size=(n, 2)), rng.normal(size=(n, 2)), 0.0)
    estimator.update(first)
    estimator.update(Observation(H, rng.normal(size=(n, 2)), rng.normal(size=(n, 2)), 0.0))
    bank = estimator._bank
    A = rng.normal(size=(n, 3, 3))
    P = A @ A.transpose(0, 2, 1) + 0.1 * np.eye(3)
    bank._cov[:] = [P[:, 0, 0], P[:, 0, 1], P[:, 0, 2], P[:, 1, 1], P[:, 1, 2], P[:, 2, 2]]
    bank._variance[:] = rng.uniform(0.01, 1.0, (n, 2))
    x = estimator.state
    y = x[..., :2] + 0.1 * rng.normal(size=(n, 2, 2))  # small: no velocity jump
    variance = bank._variance.copy()
    bank._correct(np.array([0]), slice(None), y)
    for i in range(n):
        state, cov = _joseph_update(P[i], x[i], y[i], variance[i])
        assert np.allclose(estimator.state[i], state, rtol=1e-12, atol=1e-12)
        assert np.allclose(estimator.covariance[i], cov, rtol=1e-10, atol=1e-12)
    assert np.all(estimator.jumps == 0)

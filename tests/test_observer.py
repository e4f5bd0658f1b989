"""The disturbance observer: closed forms on a double integrator, validation, the closed loop
in the exact world and under the harness's ``force`` coupling."""

from __future__ import annotations

import numpy as np
import pytest

from mtepp.estimation.observer import (
    DisturbanceObserver,
    DisturbanceObserverConfig,
    DisturbanceObserverError,
)
from mtepp.irl.controller import IRLConfigError, IRLController, run_exact_episode
from mtepp.problem import TeamProblem

GAIN = np.array([[1.0, 1.0], [0.5, 2.0]])
BOUND = np.ones((2, 2))
ROBOT_1 = TeamProblem(starts=[[185.0, 160.0]], goals=[[0.0, 0.0]])


def _double_integrator(
    acceleration: np.ndarray, *, steps: int = 40, h: float = 0.05, seed: int = 0
) -> tuple[DisturbanceObserver, list[np.ndarray], list[np.ndarray], np.ndarray]:
    """Feed the observer ``dV/dt = B U + d`` in closed form under random held inputs."""
    rng = np.random.default_rng(seed)
    observer = DisturbanceObserver(GAIN)
    velocity = rng.normal(size=(2, 2))
    observer.update(0.0, velocity, None)
    inputs, velocities = [], [velocity]
    for k in range(1, steps + 1):
        u = rng.uniform(-1, 1, size=(2, 2))
        velocity = velocity + (GAIN * u + acceleration) * h
        observer.update(k * h, velocity, u)
        inputs.append(u)
        velocities.append(velocity)
    return observer, inputs, velocities, velocity


def test_recovers_a_constant_acceleration_exactly() -> None:
    d = np.array([[0.4, -0.3], [-1.2, 0.05]])
    observer, inputs, velocities, _ = _double_integrator(d)
    np.testing.assert_allclose(observer.estimate, d, atol=1e-12)
    np.testing.assert_allclose(observer.last_sample, d, atol=1e-12)
    # the model input of the last period reproduces the velocity change with B U alone
    model = observer.model_inputs(inputs[-1])
    np.testing.assert_allclose(GAIN * model * 0.05, velocities[-1] - velocities[-2], atol=1e-12)
    np.testing.assert_allclose(model, inputs[-1] + d / GAIN, atol=1e-12)
    assert observer.samples == 40
    assert observer.mean_abs == pytest.approx(np.mean(np.linalg.norm(d, axis=1)))


def test_sees_nothing_without_a_disturbance() -> None:
    observer, inputs, _, _ = _double_integrator(np.zeros((2, 2)))
    assert np.max(np.abs(observer.estimate)) < 1e-12
    np.testing.assert_allclose(observer.model_inputs(inputs[-1]), inputs[-1], atol=1e-12)
    u = np.array([[0.3, -0.9], [1.0, 0.0]])
    np.testing.assert_allclose(observer.compensate(u, BOUND), u, atol=1e-12)


def test_compensation_cancels_d_and_stays_in_the_box() -> None:
    d = np.array([[0.4, -0.3], [-1.2, 0.05]])
    observer, _, _, _ = _double_integrator(d)
    u = np.array([[0.1, -0.2], [0.9, 0.0]])
    applied = observer.compensate(u, BOUND)
    np.testing.assert_allclose(applied[0], u[0] - d[0] / GAIN[0], atol=1e-12)
    assert np.all(np.abs(applied) <= BOUND)
    assert applied[1, 0] == 1.0  # 0.9 + 1.2 / 0.5 is beyond the bound: clipped


def test_the_low_pass_follows_a_step() -> None:
    observer = DisturbanceObserver(
        np.ones((1, 2)), config=DisturbanceObserverConfig(time_constant=0.2)
    )
    zero = np.zeros((1, 2))
    observer.update(0.0, zero, None)
    observer.update(0.05, zero, zero)  # first sample: d = 0
    observer.update(0.10, np.full((1, 2), 0.05), zero)  # a step to d = 1
    np.testing.assert_allclose(observer.estimate, 0.05 / 0.25)  # dt / (dt + tau)


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: DisturbanceObserverConfig(time_constant=-1.0), "time_constant"),
        (lambda: DisturbanceObserverConfig(time_constant=np.nan), "time_constant"),
        (lambda: DisturbanceObserverConfig(max_acceleration=0.0), "max_acceleration"),
        (lambda: DisturbanceObserver(np.ones(2)), "input_gain"),
        (lambda: DisturbanceObserver(-np.ones((1, 2))), "input_gain"),
        (
            lambda: DisturbanceObserver(np.ones((1, 2))).update(0.0, np.zeros((2, 2)), None),
            "velocities",
        ),
    ],
)
def test_validation_names_the_field(make, field: str) -> None:
    with pytest.raises(DisturbanceObserverError, match=field):
        make()


def test_controller_setting_is_validated() -> None:
    with pytest.raises(IRLConfigError, match="observer_time_constant"):
        IRLController(observer_time_constant=-0.1)


def test_closed_loop_cancels_a_constant_acceleration_in_the_exact_world() -> None:
    d = np.array([0.3, -0.2])
    out = run_exact_episode(ROBOT_1, IRLController(), (2.0, 2.0), rng=0, acceleration=d)
    assert np.isfinite(out["arrival_times"][0])
    assert np.linalg.norm(out["rollout"].positions[-1, 0]) < 1e-3  # no steady offset
    block = out["learner"]["disturbance_observer"]
    assert block["on"] and block["mean_abs_d_hat"] == pytest.approx(np.linalg.norm(d), rel=1e-6)


def test_without_a_disturbance_the_observer_changes_nothing_measurable() -> None:
    on = run_exact_episode(ROBOT_1, IRLController(), (2.0, 2.0), rng=0)
    off = run_exact_episode(ROBOT_1, IRLController(disturbance_observer=False), (2.0, 2.0), rng=0)
    assert on["arrival_times"][0] == off["arrival_times"][0]
    assert on["J"][0] == pytest.approx(off["J"][0], abs=1e-6)
    assert on["learner"]["disturbance_observer"]["mean_abs_d_hat"] < 1e-12
    assert off["learner"]["disturbance_observer"] == {
        "on": False,
        "time_constant_s": 0.2,
        "mean_abs_d_hat": None,
        "samples": 0,
    }


def test_single_robot_arrives_under_force_coupling_and_wind() -> None:
    pytest.importorskip("mujoco")
    from harness.runner import RunSettings, run_episode
    from harness.scenario import load_scenario

    scenario = load_scenario("models/single_robot.xml")
    result = run_episode(
        scenario,
        IRLController(),
        disturbance="constant:2,2",
        settings=RunSettings(coupling="force"),
        rng=0,
    )
    assert result.arrival_times[0] is not None
    assert result.max_abs_u <= 1.0
    assert result.learner["disturbance_observer"]["mean_abs_d_hat"] > 0.1

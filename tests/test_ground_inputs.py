"""Eq. 19's recorded input under a time-varying wind (``IRLConfig.ground_inputs``).

In the ground frame ``g = V + w_hat`` changes by ``B_s U dt`` *and* by the change of the wind
estimate; under OU gusts the second part is about half the first per IRL interval. The learner
records the input the ground-frame double integrator needed for the ``g`` change it saw, so the
model ``dg/dt = B_s U`` holds exactly on the stored data.
"""

from __future__ import annotations

import numpy as np
import pytest

from mtepp.irl.controller import IRLController, run_exact_episode
from mtepp.problem import TeamProblem

ROBOT_1 = TeamProblem(starts=[[185.0, 160.0]], goals=[[0.0, 0.0]])


def _mismatch(controller: IRLController) -> tuple[float, float]:
    """RMS over the stored intervals of ``g_end - g_start - B_s sum(u) h`` and of
    ``B_s sum(u) h``."""
    robot = controller.robots[0]
    states, inputs = np.array(robot.states), np.array(robot.inputs)
    gain = np.diag(robot.input_matrix[2:])
    predicted = gain * inputs.sum(axis=1) * controller.config.control_period
    seen = states[:, -1, 2:] - states[:, 0, 2:]
    return (float(np.sqrt(np.mean((seen - predicted) ** 2))), float(np.sqrt(np.mean(predicted**2))))


@pytest.mark.parametrize("mode", ["online", "episodic"])
def test_the_ground_frame_model_holds_on_the_data_under_gusts(mode: str) -> None:
    pytest.importorskip("mujoco")
    from harness.runner import RunSettings, run_episode
    from harness.scenario import load_scenario

    scenario = load_scenario("models/single_robot.xml")
    wind = "gust:sigma=0.2,tau=5,wx=2,wy=2"
    settings = RunSettings(duration=10.0)
    extra = (
        dict(mode="episodic", episodes=1, episode_duration=10.0, check_duration=10.0)
        if mode == "episodic"
        else {}
    )
    # the identity is exact on the sensed state; on the Kalman-filtered state (the default) the
    # filter's velocity corrections are not in the recorded inputs: a small, bounded mismatch
    fixed = IRLController(state_estimate="sensed", **extra)
    off = IRLController(state_estimate="sensed", ground_inputs=False, **extra)
    default = IRLController(**extra)
    for controller in (fixed, off, default):
        run_episode(
            scenario,
            controller,
            disturbance=wind,
            settings=settings,
            rng=3,
            episodic=mode == "episodic",
        )
    error, scale = _mismatch(fixed)
    assert error < 1e-9 * max(scale, 1.0)
    error_off, scale_off = _mismatch(off)
    assert error_off > 0.2 * scale_off  # the unmodelled dW the fix removes
    error_default, scale_default = _mismatch(default)
    assert error_default < 1e-4 * scale_default < error_off


def test_a_constant_wind_is_unchanged() -> None:
    on = run_exact_episode(ROBOT_1, IRLController(), (2.0, 2.0), rng=0)
    off = run_exact_episode(ROBOT_1, IRLController(ground_inputs=False), (2.0, 2.0), rng=0)
    assert on["arrival_times"][0] == pytest.approx(off["arrival_times"][0], abs=1e-9)
    assert on["J"][0] == pytest.approx(off["J"][0], rel=1e-9)

"""The MuJoCo world realises eq. 1: closed forms and an ODE reference."""

import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from harness.scenario import load_scenario
from harness.wind import parse_disturbance
from harness.world import CouplingError, World


@pytest.fixture(scope="module")
def single():
    return load_scenario("models/single_robot.xml")


def _drive(world, schedule, duration):
    """Apply piecewise-constant inputs: schedule is [(until_time, (ux, uy)), ...]."""
    steps = int(round(duration / world.timestep))
    for _ in range(steps):
        u = next(u for until, u in schedule if world.time < until - 1e-9)
        world.step(np.array([u]))


def test_current_coupling_matches_closed_form_for_constant_wind(single):
    wind = np.array([2.0, 2.0])
    world = World(single, parse_disturbance("constant:2,2").draw(np.random.default_rng(0)))
    start = single.problem.starts[0]
    schedule = [(20.0, (0.6, -0.3)), (45.0, (-0.4, 0.5)), (60.0, (0.1, 0.2))]
    _drive(world, schedule, 60.0)
    # closed form of eq. 1 with V(0) = 0: piecewise parabolas in position, ramps in V
    position, velocity, t0 = start.astype(float), np.zeros(2), 0.0
    for until, u in schedule:
        dt = until - t0
        position = position + (velocity + wind) * dt + 0.5 * np.array(u) * dt**2
        velocity = velocity + np.array(u) * dt
        t0 = until
    travelled = np.linalg.norm(position - start)
    assert np.linalg.norm(world.positions[0] - position) / travelled <= 1e-6
    assert np.allclose(world.velocities[0], velocity, rtol=1e-6, atol=1e-9)
    assert np.allclose(world.ground_velocities[0], velocity + wind, rtol=1e-6, atol=1e-9)


def test_current_coupling_follows_eq1_in_a_spatial_field(single):
    spec = parse_disturbance("vortex:100,80,strength=300,core=40")
    wind = spec.draw(np.random.default_rng(0))
    world = World(single, wind)
    u = np.array([-0.3, -0.2])
    _drive(world, [(30.0, tuple(u))], 30.0)

    def rhs(t, x):
        w = wind.velocity(t, x[None, :2])[0]
        return np.concatenate([x[2:] + w, u])

    start = single.problem.starts[0]
    reference = solve_ivp(rhs, (0, 30), [*start, 0, 0], rtol=1e-10, atol=1e-10).y[:, -1]
    assert np.linalg.norm(world.positions[0] - reference[:2]) < 0.05
    assert np.linalg.norm(world.velocities[0] - reference[2:]) < 0.01


def test_force_coupling_is_a_drag_towards_the_wind(single):
    world = World(
        single, parse_disturbance("constant:2,0").draw(np.random.default_rng(0)), coupling="force"
    )
    assert np.allclose(world.velocities, 0)  # the sensor reads the velocity over ground
    _drive(world, [(100.0, (0.0, 0.0))], 40.0)
    expected = 2.0 * (1 - np.exp(-0.2 * 40.0))
    assert world.ground_velocities[0, 0] == pytest.approx(expected, rel=1e-3)


def test_reset_restores_start_and_wind(single):
    world = World(
        single, parse_disturbance("gust:sigma=0.5,tau=3,wx=1,wy=1").draw(np.random.default_rng(4))
    )
    first = [world.wind_at_robots().copy()]
    _drive(world, [(10.0, (0.5, 0.5))], 5.0)
    world.reset()
    assert np.allclose(world.positions, single.problem.starts)
    assert np.allclose(world.velocities, 0) and np.allclose(world.wind_at_robots(), first[0])


def test_unknown_coupling_is_a_clear_error(single):
    with pytest.raises(CouplingError, match="unknown coupling 'drag'"):
        World(single, parse_disturbance("none").draw(np.random.default_rng(0)), coupling="drag")


# --- the physics is checked as it runs -------------------------------------------------------
def test_a_diverging_simulation_is_a_simulation_error_not_a_run(diverging_scenario):
    from harness.scenario.findings import ScenarioError
    from harness.world import SimulationError

    scenario = load_scenario(diverging_scenario)
    world = World(scenario, parse_disturbance("constant:2,2").draw(np.random.default_rng(0)))
    n = scenario.problem.n_robots
    steps = 5
    out = np.empty((steps, n, 2)), np.empty((steps, n, 2)), np.empty(steps)
    with pytest.raises(SimulationError) as info:
        world.advance(np.full((n, 2), 0.5), *out)
    message = str(info.value)
    assert "mjWARN_BADQ" in message and "reset the state" in message
    assert "masses" in message and "\n" not in message
    assert isinstance(info.value, ScenarioError)  # the CLI's exit 2 for scenario problems


def test_time_that_stops_advancing_is_caught(single):
    from harness.world import SimulationError

    world = World(single, parse_disturbance("none").draw(np.random.default_rng(0)))
    world.step(np.zeros((1, 2)))
    world.data.time = 0.0  # what MuJoCo's auto-reset does to the clock
    with pytest.raises(SimulationError, match="simulated time did not advance"):
        world.check(0.01)


def test_a_non_finite_state_is_caught(single):
    from harness.world import SimulationError

    world = World(single, parse_disturbance("none").draw(np.random.default_rng(0)))
    world.step(np.zeros((1, 2)))
    world.data.qvel[:] = np.nan
    with pytest.raises(SimulationError, match="position or velocity is not finite"):
        world.check(0.0)


def test_a_non_finite_wind_is_refused_not_run(single):
    from harness.wind import ConstantWind, DisturbanceError, ShearWind

    with pytest.raises(DisturbanceError, match="wind at the robots' starts is not finite"):
        World(single, ConstantWind(np.inf, 0.0))
    with pytest.raises(DisturbanceError, match="wind at the robots' starts is not finite"):
        with np.errstate(over="ignore"):
            World(single, ShearWind(rate=1e308))

    class Runaway:
        """Finite at t = 0, infinite from t = 0.05 s."""

        def velocity(self, time, positions):
            return np.full((len(positions), 2), np.inf if time >= 0.05 else 1.0)

        def advance(self, time, dt):
            pass

        def describe(self):
            return {"kind": "runaway"}

    world = World(single, Runaway())
    for _ in range(4):
        world.step(np.zeros((1, 2)))
    with pytest.raises(DisturbanceError, match=re.escape("wind is not finite at t = 0.04 s")):
        world.step(np.zeros((1, 2)))

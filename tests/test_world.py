"""The MuJoCo world realises eq. 1: closed forms and an ODE reference."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from harness.disturbance import parse_disturbance
from harness.scenario import load_scenario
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

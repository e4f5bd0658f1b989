"""The learner's wall barrier (mtepp.irl.obstacle_term.wall_values): the stopping profile's closed
form, finite-difference gradients for every shape, where it is zero, its scaling with r_s and its
input-law wiring (inert without obstacles)."""

from __future__ import annotations

import numpy as np
import pytest

from mtepp.geometry import Obstacle
from mtepp.irl.obstacle_term import (
    ObstacleTermError,
    WallBarrier,
    apply_wall_barrier,
    stopping_speed,
    wall_argument,
    wall_values,
)
from mtepp.problem import TeamProblem

SHAPES = [
    Obstacle("disc", "disc", (10.0, -5.0), 0.0, (8.0,)),
    Obstacle("box", "box", (-20.0, 15.0), 0.6, (12.0, 4.0)),
    Obstacle("capsule", "capsule", (30.0, 30.0), -0.4, (9.0, 3.0)),
    Obstacle("ellipse", "ellipse", (-5.0, -40.0), 1.1, (11.0, 4.0)),
]
KW = {"safety_distance": 10.0, "robot_radius": np.array([0.0, 2.0]), "acceleration": np.ones(2)}


def test_the_stopping_speed_stops_the_robot_within_the_room():
    room = np.array([0.0, 0.5, 3.0, 40.0, 250.0])
    speed, slope = stopping_speed(room, 0.5, 1.0)
    # react for t_b at c, then brake at a_b: exactly the room
    np.testing.assert_allclose(speed * 1.0 + speed**2 / (2 * 0.5), room, rtol=1e-12, atol=1e-12)
    h = 1e-6
    up, _ = stopping_speed(room + h, 0.5, 1.0)
    down, _ = stopping_speed(np.maximum(room - h, 0.0), 0.5, 1.0)
    np.testing.assert_allclose(slope[1:], ((up - down) / (2 * h))[1:], rtol=1e-6)
    inside, inside_slope = stopping_speed(np.array([-2.0]), 0.5, 1.0)
    assert inside[0] == pytest.approx(-2.0) and inside_slope[0] == 1.0  # |h| / t_b outward
    assert slope[0] == pytest.approx(1.0)  # C1 at the edge


@pytest.mark.parametrize("obstacle", SHAPES, ids=lambda o: o.kind)
def test_the_wall_barriers_velocity_gradient_matches_finite_differences(obstacle):
    rng = np.random.default_rng(3)
    positions = np.array(obstacle.centre) + rng.uniform(-35, 35, size=(40, 2))
    positions = positions[obstacle.signed_distance(positions) > 1.0][:2]
    for _ in range(20):
        velocities = rng.normal(scale=6.0, size=(2, 2))
        values, dv = wall_values(positions, velocities, [obstacle], WallBarrier(), **KW)
        if np.any(values > 0):
            break
    assert np.any(values > 0)  # the draw exercises the active branch
    h = 1e-6
    for axis in range(2):
        step = np.zeros(2)
        step[axis] = h
        up, _ = wall_values(positions, velocities + step, [obstacle], WallBarrier(), **KW)
        down, _ = wall_values(positions, velocities - step, [obstacle], WallBarrier(), **KW)
        np.testing.assert_allclose(dv[:, axis], (up - down) / (2 * h), rtol=1e-5, atol=1e-7)


def test_the_wall_barrier_brakes_only_the_speed_towards_the_wall():
    wall = Obstacle("wall", "box", (0.0, -60.0), 0.0, (150.0, 10.0))  # top face at y = -50
    barrier = WallBarrier(reference_safety_distance=None)
    kw = {"safety_distance": 30.0, "robot_radius": np.zeros(1), "acceleration": np.ones(1)}
    here = np.array([[0.0, 0.0]])  # 50 m from the face, h = 50 - 33 = 17 m
    along = wall_values(here, np.array([[10.0, 0.0]]), [wall], barrier, **kw)
    away = wall_values(here, np.array([[3.0, 5.0]]), [wall], barrier, **kw)
    slow = wall_values(here, np.array([[8.0, -2.0]]), [wall], barrier, **kw)
    assert along[0][0] == 0 and away[0][0] == 0 and slow[0][0] == 0  # c <= c_max(17) = 3.7
    value, dv = wall_values(here, np.array([[8.0, -6.0]]), [wall], barrier, **kw)
    limit, _ = stopping_speed(np.array(17.0), 0.5, 1.0)
    assert value[0] == pytest.approx(0.5 * 5.0 * (6.0 - float(limit)) ** 2)
    # -dV/dg = K (c - c_max) n: along the outward normal (+y) only
    assert dv[0, 0] == 0 and dv[0, 1] == pytest.approx(-5.0 * (6.0 - float(limit)))
    # inside the edge it asks a still robot to back out
    value, dv = wall_values(np.array([[0.0, -20.0]]), np.zeros((1, 2)), [wall], barrier, **kw)
    assert value[0] > 0 and dv[0, 1] < 0  # -dV/dg points away from the wall (+y)


def test_the_wall_barrier_scales_with_the_safety_distance():
    assert WallBarrier().at_safety_distance(30.0) == WallBarrier(reference_safety_distance=None)
    assert WallBarrier().at_safety_distance(10.0).margin == pytest.approx(1.0)
    assert WallBarrier(reference_safety_distance=None).at_safety_distance(10.0).margin == 3.0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"price": -1.0}, "WallBarrier.price must be a number >= 0; got -1.0"),
        ({"margin": float("nan")}, "WallBarrier.margin must be a number >= 0; got nan"),
        ({"braking": 0.0}, "WallBarrier.braking must be in (0, 1]; got 0.0"),
        ({"reaction_time": 0.0}, "WallBarrier.reaction_time must be a positive number; got 0.0"),
        (
            {"reference_safety_distance": -3.0},
            "positive number of metres or None (absolute lengths); got -3.0",
        ),
        ({"hold_speed": 0.0}, "WallBarrier.hold_speed must be a positive number (inf: off)"),
    ],
)
def test_bad_wall_barrier_settings_say_which(kwargs, message):
    with pytest.raises(ObstacleTermError) as caught:
        WallBarrier(**kwargs)
    assert message in str(caught.value)


def test_bad_shapes_say_which():
    with pytest.raises(ObstacleTermError, match=r"ground_velocities must have shape \(2, 2\)"):
        wall_values(np.zeros((2, 2)), np.zeros((3, 2)), SHAPES, WallBarrier(), **KW)


def test_without_obstacles_the_wall_argument_is_zero():
    problem = TeamProblem(starts=np.array([[0.0, 0.0]]), goals=np.array([[10.0, 0.0]]))
    out = wall_argument(np.zeros((1, 2)), np.array([[-50.0, 3.0]]), problem, WallBarrier())
    assert np.array_equal(out, np.zeros((1, 2)))


def test_the_learner_has_the_wall_rules_only_with_obstacles() -> None:
    from mtepp.irl.team import TeamConfig, TeamIRLController

    wall = Obstacle("wall", "box", (0.0, 60.0), 0.0, (150.0, 5.0))
    starts, goals = np.array([[-100.0, 0.0], [100.0, 0.0]]), np.array([[100.0, 0.0], [-100.0, 0.0]])
    open_field = TeamProblem(starts=starts, goals=goals)
    walled = TeamProblem(starts=starts, goals=goals, obstacles=(wall,))
    blind = TeamIRLController(team=TeamConfig())
    blind.reset(open_field, rng=0)
    assert blind.law.wall is None and blind.law.bottlenecks is None
    assert not blind.law.has_map_terms
    seeing = TeamIRLController(team=TeamConfig())
    seeing.reset(walled, rng=0)
    assert seeing.law.wall == WallBarrier().at_safety_distance(walled.safety_distance)
    assert seeing.law.bottlenecks is not None and seeing.law.has_map_terms
    # a robot driving at the wall at 8 m/s, 45 m from it (12 m beyond the edge), is braked
    # along the wall's normal (-y) only
    z = np.array([[-100.0, 10.0, 0.0, 8.0], [-100.0, 0.0, 0.0, 0.0]])  # e = L - goal, g
    pushed = seeing.law.wall_barrier(z, np.zeros((2, 2)))
    assert pushed[0, 1] < 0 and pushed[0, 0] == 0  # an input towards -y
    assert np.array_equal(pushed[1], [0.0, 0.0])


def test_the_barrier_takes_the_arguments_push_into_the_wall_and_leaves_the_rest() -> None:
    wall = Obstacle("wall", "box", (0.0, -60.0), 0.0, (150.0, 10.0))  # top face at y = -50
    problem = TeamProblem(starts=np.zeros((3, 2)), goals=np.full((3, 2), 100.0), obstacles=(wall,))
    barrier = WallBarrier()
    positions = np.zeros((3, 2))  # 50 m from the face, h = 17 m, c_max = 3.65 m/s
    ground = np.array([[8.0, -6.0], [8.0, -3.8], [8.0, 0.0]])  # excess 2.35, 0.15, 0 m/s
    arguments = np.array([[4.0, -5.0], [4.0, -5.0], [4.0, -5.0]])
    out = apply_wall_barrier(arguments, positions, ground, problem, barrier)
    push = wall_argument(positions, ground, problem, barrier)
    assert np.array_equal(out[2], arguments[2])  # the barrier does not act: nothing changes
    np.testing.assert_allclose(out[0], [4.0, 0.0] - push[0])  # the push into it is gone
    excess = 3.8 - float(stopping_speed(np.array(17.0), 0.5, 1.0)[0])
    np.testing.assert_allclose(out[1], [4.0, -5.0 * (1 - excess / 0.5)] - push[1])  # in part
    assert np.all(out[:2, 0] == 4.0) and out[0, 1] > 0  # along the wall as it was; pushed off
    # an argument away from the wall is kept as it is, plus the push
    away = apply_wall_barrier(-arguments, positions, ground, problem, barrier)
    np.testing.assert_allclose(away[0], -arguments[0] - push[0])

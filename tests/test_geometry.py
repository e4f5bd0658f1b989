"""mtepp.geometry: the planar obstacles' signed distances against closed forms, a brute-force
sampler of their boundaries, and finite differences of their gradients."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mtepp.geometry import Obstacle, ObstacleError, clearance
from mtepp.problem import ProblemError, TeamProblem

SHAPES = [
    Obstacle("disc", "disc", (1.0, 2.0), 0.3, (2.0,)),
    Obstacle("box", "box", (1.0, 2.0), 0.7, (3.0, 1.0)),
    Obstacle("capsule", "capsule", (-1.0, 0.5), -0.4, (3.0, 1.0)),
    Obstacle("ellipse", "ellipse", (1.0, 2.0), 0.5, (4.0, 1.5)),
    Obstacle("tall ellipse", "ellipse", (0.0, 0.0), 0.0, (1.0, 3.0)),
]


def _brute(obstacle: Obstacle, points: np.ndarray) -> np.ndarray:
    """Distance to a dense sampling of the boundary, signed by an independent inside test."""
    boundary = obstacle.outline(20000)
    distance = np.min(np.linalg.norm(points[:, None] - boundary[None], axis=2), axis=1)
    local = obstacle.to_local(points)
    if obstacle.kind == "disc":
        inside = np.hypot(*local.T) < obstacle.sizes[0]
    elif obstacle.kind == "box":
        inside = np.all(np.abs(local) < obstacle.sizes, axis=1)
    elif obstacle.kind == "ellipse":
        inside = np.sum((local / obstacle.sizes) ** 2, axis=1) < 1
    else:
        half, radius = obstacle.sizes
        along = np.clip(local[:, 0], -half, half)
        inside = np.hypot(local[:, 0] - along, local[:, 1]) < radius
    return np.where(inside, -distance, distance)


@pytest.mark.parametrize("obstacle", SHAPES, ids=[o.name for o in SHAPES])
def test_signed_distance_matches_a_brute_force_sampler(obstacle):
    rng = np.random.default_rng(3)
    points = obstacle.centre + rng.normal(size=(300, 2)) * 4
    # the sampler's chord error is below 1e-3 m for these sizes
    np.testing.assert_allclose(
        obstacle.signed_distance(points), _brute(obstacle, points), atol=2e-3
    )


@pytest.mark.parametrize("obstacle", SHAPES, ids=[o.name for o in SHAPES])
def test_gradient_matches_finite_differences_and_is_a_unit_vector(obstacle):
    rng = np.random.default_rng(4)
    points = obstacle.centre + rng.normal(size=(500, 2)) * 4
    _distance, gradient = obstacle.distance_and_gradient(points)
    step = 1e-6
    numeric = np.stack(
        [
            (
                obstacle.signed_distance(points + [step, 0])
                - obstacle.signed_distance(points - [step, 0])
            )
            / (2 * step),
            (
                obstacle.signed_distance(points + [0, step])
                - obstacle.signed_distance(points - [0, step])
            )
            / (2 * step),
        ],
        axis=1,
    )
    # away from the medial axis (where the distance has a kink) the two agree
    kink = np.abs(np.linalg.norm(numeric, axis=1) - 1) > 1e-4
    assert kink.mean() < 0.02
    np.testing.assert_allclose(gradient[~kink], numeric[~kink], atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(gradient, axis=1), 1.0, atol=1e-12)


def test_closed_forms():
    box = Obstacle("wall", "box", (0.0, 0.0), math.pi / 2, (1.0, 10.0))  # turned: long along x
    np.testing.assert_allclose(
        box.signed_distance(np.array([[0.0, 4.0], [0.0, 0.5], [13.0, 5.0]])), [3.0, -0.5, 5.0]
    )
    capsule = Obstacle("c", "capsule", (0.0, 0.0), 0.0, (3.0, 1.0))
    np.testing.assert_allclose(
        capsule.signed_distance(np.array([[0.0, 3.0], [7.0, 3.0]])), [2.0, 4.0]
    )
    ellipse = Obstacle("e", "ellipse", (0.0, 0.0), 0.0, (4.0, 2.0))
    np.testing.assert_allclose(
        ellipse.signed_distance(np.array([[6.0, 0.0], [0.0, 5.0], [0.0, 0.0]])), [2.0, 3.0, -2.0]
    )


def test_clearance_is_the_nearest_obstacle():
    obstacles = (
        Obstacle("a", "disc", (0.0, 0.0), 0.0, (1.0,)),
        Obstacle("b", "disc", (10.0, 0.0), 0.0, (2.0,)),
    )
    distance, index = clearance(obstacles, np.array([[4.0, 0.0], [7.0, 0.0]]))
    np.testing.assert_allclose(distance, [3.0, 1.0])
    assert index.tolist() == [0, 1]
    assert np.all(np.isinf(clearance((), np.zeros((2, 2)))[0]))


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (("w", "triangle", (0, 0), 0, (1,)), "kind must be one of disc, box, capsule, ellipse"),
        (("w", "box", (0, 0), 0, (1,)), "a box has 2 size(s) (half_x, half_y); got 1"),
        (("w", "disc", (0, math.nan), 0, (1,)), "centre must be two finite numbers"),
        (("w", "disc", (0, 0), 0, (-1,)), "radius must be a positive finite number"),
        (("w", "capsule", (0, 0), math.inf, (0, 1)), "angle must be finite"),
    ],
)
def test_bad_obstacles_are_refused_with_the_reason(arguments, message):
    with pytest.raises(ObstacleError, match="obstacle") as caught:
        Obstacle(*arguments)
    assert message in str(caught.value)
    assert isinstance(caught.value, ValueError)


def test_the_problem_carries_obstacles_and_defaults_to_none():
    wall = Obstacle("wall", "box", (50.0, 0.0), 0.0, (2.0, 20.0))
    problem = TeamProblem(starts=[[0, 0]], goals=[[100, 0]], obstacles=[wall])
    assert problem.obstacles == (wall,)
    assert TeamProblem(starts=[[0, 0]], goals=[[100, 0]]).obstacles == ()
    with pytest.raises(ProblemError, match=r"obstacles\[0\] must be an mtepp.geometry.Obstacle"):
        TeamProblem(starts=[[0, 0]], goals=[[100, 0]], obstacles=[(50, 0)])


def test_row_norms_are_numpys_norms_to_the_bit() -> None:
    from mtepp.geometry import row_norms

    rng = np.random.default_rng(3)
    for shape in [(1, 2), (7, 2), (300, 2), (5, 4), (0, 2)]:
        x = rng.normal(0, 10, shape) * 10.0 ** rng.integers(-8, 8, shape)
        assert np.array_equal(row_norms(x), np.linalg.norm(x, axis=1))
        view = np.concatenate([x, x], axis=1)[:, : shape[1]]  # not contiguous
        assert np.array_equal(row_norms(view), np.linalg.norm(view, axis=1))
    assert np.isnan(row_norms(np.array([[np.nan, 1.0]])))[0]
    assert row_norms(np.array([[3.0, 4.0]]))[0] == 5.0

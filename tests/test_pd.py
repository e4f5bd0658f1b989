"""The PD baseline's pair repulsion, vectorised, against the loop over pairs it replaced."""

from __future__ import annotations

import numpy as np
import pytest

from mtepp.pd import PDController, PDGains
from mtepp.problem import TeamProblem


def _repulsion_reference(problem: TeamProblem, gains: PDGains, positions, ground) -> np.ndarray:
    accel = np.zeros_like(positions)
    for i, j in problem.pairs:
        offset = positions[i] - positions[j]
        distance = float(np.linalg.norm(offset))
        clearance = distance - problem.robot_radius[i] - problem.robot_radius[j]
        margin = clearance - problem.safety_distance
        if margin >= gains.repulsion_range or distance == 0:
            continue
        normal = offset / distance
        closing = max(0.0, -float(np.dot(ground[i] - ground[j], normal)))
        strength = gains.repulsion_gain * (1 - max(margin, 0.0) / gains.repulsion_range) ** 2
        strength += gains.velocity_gain * closing
        right = np.array([normal[1], -normal[0]])
        push = strength * (normal + gains.swerve * right)
        accel[i] += push
        accel[j] -= push
    return accel


@pytest.mark.parametrize(("n_robots", "seed"), [(3, 0), (4, 1), (16, 2), (64, 3)])
def test_the_repulsion_equals_the_loop_over_pairs(n_robots, seed):
    rng = np.random.default_rng(seed)
    starts = rng.uniform(-120, 120, size=(n_robots, 2))
    problem = TeamProblem(
        starts=starts,
        goals=-starts,
        safety_distance=10.0,
        robot_radius=rng.uniform(0, 2, size=n_robots),
    )
    gains = PDGains()
    controller = PDController(gains)
    controller.reset(problem, rng=rng)
    positions = rng.uniform(-1, 1, size=(n_robots, 2)) * 10 * np.sqrt(n_robots)
    positions[-1] = positions[0]  # a pair at distance 0 is skipped
    ground = rng.normal(scale=3, size=(n_robots, 2))
    got = controller._repulsion(positions, ground)
    expected = _repulsion_reference(problem, gains, positions, ground)
    assert np.any(expected != 0)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)

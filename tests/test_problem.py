"""TeamProblem validation: bad parameters raise clear errors."""

import numpy as np
import pytest

from mtepp.problem import ProblemError, TeamProblem

STARTS = [[0.0, 0.0], [100.0, 0.0]]
GOALS = [[100.0, 100.0], [0.0, 100.0]]


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"input_bound": 0.0}, "input_bound must be positive"),
        ({"input_bound": -1.0}, "input_bound must be positive"),
        ({"input_bound": [1.0, 2.0, 3.0]}, "input_bound must be a number, a pair"),
        ({"repulsor_kappa": (0.2, 0.95)}, "0 < kappa_2 < kappa_1 < 1"),
        ({"repulsor_kappa": (1.2, 0.5)}, "0 < kappa_2 < kappa_1 < 1"),
        ({"repulsor_kappa": (0.9,)}, "repulsor_kappa must be two numbers"),
        ({"rho": float("nan")}, "rho must be a positive finite number"),
        ({"safety_distance": float("inf")}, "safety_distance must be a positive finite"),
        ({"beta": 0.0}, "beta must be a positive"),
        ({"starts": [[0.0, float("nan")], [1.0, 1.0]]}, "starts must be finite"),
        ({"goals": [[1.0, 2.0]]}, "goals must have the shape of starts"),
        ({"starts": [1.0, 2.0]}, r"starts must have shape \(n_robots, 2\)"),
        ({"robot_radius": -1.0}, "robot_radius must be >= 0"),
        ({"robot_names": ("a",)}, "robot_names must have 2 names"),
    ],
)
def test_bad_parameters_raise_clear_errors(changes, message):
    kwargs = {"starts": STARTS, "goals": GOALS, **changes}
    with pytest.raises(ProblemError, match=message):
        TeamProblem(**kwargs)


def test_parameters_broadcast_and_freeze():
    problem = TeamProblem(starts=STARTS, goals=GOALS, input_bound=[1.0, 2.0])
    assert problem.input_bound.shape == (2, 2)
    assert problem.input_bound[1].tolist() == [1.0, 2.0]
    assert problem.robot_names == ("robot_1", "robot_2")
    assert problem.pairs.tolist() == [[0, 1]]
    with pytest.raises(ValueError, match="read-only"):
        problem.starts[0, 0] = 5.0
    assert isinstance(problem.input_weight, np.ndarray)

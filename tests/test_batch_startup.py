"""Start-up cost: the k-d tree of the neighbour search is imported only when a team needs it."""

from __future__ import annotations

import subprocess
import sys

import numpy as np

from mtepp.irl.neighbours import Neighbours
from mtepp.irl.pair_term import PairTerm
from mtepp.problem import TeamProblem


def test_neighbours_import_does_not_load_scipy_spatial() -> None:
    code = (
        "import sys\n"
        "import mtepp.irl.neighbours, mtepp.irl.team\n"
        "print('scipy.spatial' in sys.modules)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.strip() == "False"


def _problem(n: int) -> TeamProblem:
    rng = np.random.default_rng(3)
    starts = rng.uniform(0, 400, size=(n, 2))
    return TeamProblem(starts=starts, goals=starts[::-1].copy(), safety_distance=30.0)


def test_tree_and_all_pairs_find_the_same_neighbours() -> None:
    problem = _problem(40)
    positions = problem.starts
    tree = Neighbours(problem, PairTerm(), tree_above=32).pairs_within(positions)
    plain = Neighbours(problem, PairTerm(), tree_above=1000).pairs_within(positions)
    assert len(tree) > 0
    np.testing.assert_array_equal(tree, plain)

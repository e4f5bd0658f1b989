"""Start-up cost: scipy (the k-d tree of the neighbour search, the plan's shortest paths) is
imported only when a team needs it."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from mtepp.irl.neighbours import Neighbours
from mtepp.irl.pair_term import PairTerm
from mtepp.problem import TeamProblem


def test_the_learner_s_import_does_not_load_scipy() -> None:
    code = (
        "import sys\n"
        "import mtepp.irl.neighbours, mtepp.irl.team\n"
        "print(any(name.startswith('scipy') for name in sys.modules))\n"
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


@pytest.mark.parametrize("tree_above", [32, 1000])
def test_neighbours_of_a_batch_are_each_runs_own(tree_above: int) -> None:
    problem = _problem(40)
    rng = np.random.default_rng(9)
    runs = [problem.starts + rng.normal(0, 20, size=problem.starts.shape) for _ in range(3)]
    alone = Neighbours(problem, PairTerm(), tree_above=tree_above)
    batch = Neighbours(problem, PairTerm(), tree_above=tree_above, runs=3)
    found = batch.pairs_within(np.concatenate(runs))
    expected = np.concatenate([alone.pairs_within(p) + 40 * b for b, p in enumerate(runs)])
    assert len(found) > 0
    np.testing.assert_array_equal(found, expected)
    assert np.all(found[:, 0] // 40 == found[:, 1] // 40)  # never a pair across runs

"""The pairs of robots close enough for the pair term, found with a spatial index.

The pair term of :mod:`mtepp.irl.pair_term` is zero, with a zero gradient, for a pair whose
centres are ``range`` or more apart (its barrier and urgency parts are gated by distance); so
only the pairs of neighbours within ``range`` need evaluating. :class:`Neighbours` finds them with
a k-d tree (:class:`scipy.spatial.cKDTree`, about ``N log N`` per period) for large teams and by
the distances of all pairs for small ones, in the order of ``TeamProblem.pairs`` (``i < j``,
lexicographic) either way, so the sums over pairs are the same as over all pairs. The short-range
barrier ``near_price`` is not gated by distance: with it on, every pair is kept.

With ``runs = B`` the robots are ``B`` copies of the problem's team, one per run of a lockstep
batch (:mod:`mtepp.irl.batched`), robot ``i`` of run ``b`` at row ``b N + i``: pairs are only
within a run, in the order above run by run, each run's the same as alone.
"""

from __future__ import annotations

import numpy as np

from mtepp.irl.pair_term import PairTerm
from mtepp.problem import TeamProblem

__all__ = ["Neighbours"]


class Neighbours:
    """Neighbour pairs within the pair term's ``range``, with their per-pair constants.

    Parameters
    ----------
    problem : TeamProblem
    term : PairTerm
        Its lengths are resolved for the problem's ``r_s``
        (:meth:`mtepp.irl.pair_term.PairTerm.at_safety_distance`).
    tree_above : int
        Teams of more robots than this use the k-d tree; smaller ones test every pair.
    runs : int
        Copies of the team, one per run of a batch (1: the team alone).
    """

    def __init__(
        self, problem: TeamProblem, term: PairTerm, *, tree_above: int = 32, runs: int = 1
    ) -> None:
        term = term.at_safety_distance(problem.safety_distance)  # lengths in metres
        self.n_robots = problem.n_robots  # of one run
        self.runs = int(runs)
        self.range = float(term.range)
        self.all_pairs = term.near_price > 0  # the near barrier is not gated by distance
        self.tree_above = int(tree_above)
        self._radius = np.tile(problem.robot_radius, self.runs)
        self._safety = problem.safety_distance
        self._margin = term.margin
        # the acceleration each robot has in any direction (the box bound's smaller side)
        self._reach = np.tile(np.min(problem.input_bound * problem.input_gain, axis=1), self.runs)
        self._pairs = (
            problem.pairs
            if self.runs == 1
            else np.concatenate([problem.pairs + b * self.n_robots for b in range(self.runs)])
        )
        self._outer, self._acceleration = self._constants(self._pairs)

    def _constants(self, pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        i, j = pairs[:, 0], pairs[:, 1]
        outer = self._safety + self._margin + self._radius[i] + self._radius[j]
        return outer, self._reach[i] + self._reach[j]

    def pairs_within(self, positions: np.ndarray) -> np.ndarray:
        """Pairs ``(i, j)``, ``i < j``, whose centres are closer than ``range``, ``(n, 2)``
        (of every run, run by run, at ``positions`` ``(runs * n_robots, 2)``).
        """
        if self.runs > 1 and self.n_robots > self.tree_above:
            n = self.n_robots
            return np.concatenate(
                [self._team_pairs(positions[b * n : (b + 1) * n]) + b * n for b in range(self.runs)]
            )
        return self._team_pairs(positions)

    def _team_pairs(self, positions: np.ndarray) -> np.ndarray:
        if self.n_robots > self.tree_above:
            from scipy.spatial import cKDTree  # only large teams pay for importing it

            found = cKDTree(positions).query_pairs(self.range, output_type="ndarray")
            found = np.sort(found, axis=1)
            order = np.lexsort((found[:, 1], found[:, 0]))
            found = found[order]
            p = positions[found[:, 0]] - positions[found[:, 1]]
            return found[np.linalg.norm(p, axis=1) < self.range]
        p = positions[self._pairs[:, 0]] - positions[self._pairs[:, 1]]
        return self._pairs[np.linalg.norm(p, axis=1) < self.range]  # every run's at once

    def within_range(self, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The pairs to evaluate at ``positions`` ``(runs * n_robots, 2)``, their outer distances
        ``R`` and accelerations ``a_max`` (:func:`mtepp.irl.pair_term.pair_values`).
        """
        if self.all_pairs:
            return self._pairs, self._outer, self._acceleration
        pairs = self.pairs_within(positions)
        outer, acceleration = self._constants(pairs)
        return pairs, outer, acceleration

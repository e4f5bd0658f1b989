"""Multi-robot IRL: per-robot learned values plus pairwise conflict values.

The team value is decomposed as

.. math::

    V(X) = \\sum_i w_i^T \\psi(z_i) + \\sum_{i<j} V_{ij}(X),

with ``w_i^T psi(z_i)`` each robot's learned time-energy value in its ground frame
``z_i = (L_i - L_if, V_i + w_hat_i)`` (:mod:`mtepp.irl.controller`, eqs. 16-20) and ``V_ij`` the
designed pairwise conflict value of :mod:`mtepp.irl.pair_term` (the collision part of eq. 4: a
keep-right soft barrier of the predicted miss distance plus an urgency term). The inputs of eq. 15
add the pair gradients ``dV_ij/dg_i``, shared by :func:`mtepp.irl.pair_term.responsibility`.

The per-robot values keep learning off-policy (eq. 19 with the correction term), the pair
term's deviation from each robot's own policy being part of the behaviour input. An optional,
explicit :class:`SafetyFilter` (``--safety-filter``) filters the inputs and counts the periods it
changed.

:class:`TeamIRLController` is :class:`mtepp.irl.controller.IRLController` given a
:class:`TeamConfig`: the same parts (:mod:`mtepp.irl.learning`, :mod:`mtepp.irl.input_law`)
with the pair term on and, by default, per-robot acceptance of online refits.
"""

from __future__ import annotations

from mtepp.irl.config import IRLConfig, TeamConfig
from mtepp.irl.controller import IRLController
from mtepp.irl.pair_term import PairTerm, PairTermError
from mtepp.irl.safety_filter import SafetyFilter
from mtepp.irl.stop_barrier import StopBarrier

__all__ = [
    "PairTerm",
    "PairTermError",
    "SafetyFilter",
    "StopBarrier",
    "TeamConfig",
    "TeamIRLController",
]


class TeamIRLController(IRLController):
    """The IRL planner for a team: per-robot learned values plus pairwise conflict values.

    Implements :class:`mtepp.interface.Controller`. Everything the per-robot learner does
    (online or episodic, :class:`mtepp.irl.controller.IRLConfig`) is unchanged; the inputs of eq.
    15 add the pair-term gradients (:func:`mtepp.irl.pair_term.pair_values`), and an optional
    :class:`SafetyFilter` (explicit, counted in :meth:`summary`) filters them.

    Parameters
    ----------
    config : IRLConfig, optional
        The per-robot learner's settings.
    team : TeamConfig, optional
    **overrides
        Fields of :class:`IRLConfig`.
    """

    name = "irl"

    def __init__(
        self,
        config: IRLConfig | None = None,
        *,
        team: TeamConfig | None = None,
        **overrides: object,
    ) -> None:
        super().__init__(config, team=team or TeamConfig(), **overrides)

"""Learn once, reuse: the state a learning run exports and a later run loads (Monte Carlo suites).

:func:`export_state` is JSON-ready (each robot's weights and the learner's report);
:func:`apply_state` checks that it fits the problem and the basis and deploys it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from mtepp.irl.config import IRLConfigError

if TYPE_CHECKING:
    from mtepp.irl.controller import IRLController

__all__ = ["apply_state", "export_state"]


def export_state(controller: IRLController) -> dict[str, object]:
    """What learning produced, JSON-ready: each robot's weights and the learner's report."""
    if not hasattr(controller, "learner"):
        raise IRLConfigError("export_state() before reset(): nothing has been learned yet")
    learner = controller.learner
    return {
        "weights": [None if r.weights is None else r.weights.tolist() for r in controller.robots],
        "converged": bool(learner.converged),
        "reason": learner.reason,
        "iterations": int(learner.iterations),
        "weight_change": float(learner.weight_change),
        "learning_wall_time_s": float(learner.learning_wall),
    }


def apply_state(controller: IRLController, state: dict[str, object]) -> None:
    """Deploy the weights of a state :func:`export_state` gave; the run then does not learn."""
    weights = state["weights"]
    if len(weights) != len(controller.robots):
        raise IRLConfigError(
            f"the loaded state has weights for {len(weights)} robots; this problem has "
            f"{len(controller.robots)} (relearn for this scenario)"
        )
    for robot, w in zip(controller.robots, weights):
        if w is not None and len(w) != robot.basis.n_features:
            raise IRLConfigError(
                f"the loaded weights have {len(w)} entries; the basis has "
                f"{robot.basis.n_features} (relearn with these settings)"
            )
        robot.weights = None if w is None else np.asarray(w, dtype=float)
    learner = controller.learner
    learner.converged = bool(state.get("converged", False))
    learner.iterations = int(state.get("iterations", 0))
    learner.weight_change = float(state.get("weight_change", float("nan")))
    learner.learning_wall = 0.0
    learner.reason = f"policy loaded from an earlier learning run ({state.get('reason', '')})"

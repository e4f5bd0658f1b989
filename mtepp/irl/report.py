"""The learner's report: the JSON ``learner`` block of a run (``IRLController.summary()``).

Counters and verdicts of the fits (:mod:`mtepp.irl.learning`), the deployed weights, parking,
the disturbance observer and, for a team, the pair term's and the safety filter's counts and the
time shares.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from mtepp.interface import ControllerReport

if TYPE_CHECKING:
    from mtepp.irl.controller import IRLController
    from mtepp.irl.pair_term import PairTerm

__all__ = ["learner_report"]


def learner_report(controller: IRLController) -> ControllerReport:
    """The JSON ``learner`` block of a controller's run (its ``summary()``)."""
    learner = getattr(controller, "learner", None)
    robots = learner.robots if learner is not None else []
    cfg = controller.config
    details = {
        "iterations": int(learner.iterations) if learner else 0,
        "fits": int(learner.fits) if learner else 0,
        "accepted": int(learner.accepted) if learner else 0,
        "rejected": int(learner.rejected) if learner else 0,
        "weight_change": float(learner.weight_change) if learner else float("nan"),
        "policy_change": float(learner.policy_change) if learner else float("nan"),
        "basis": f"time-to-go {cfg.family}, tau_floor {cfg.tau_floor:g} s",
        "basis_size": int(sum(r.basis.n_features for r in robots)),
        "residual": (float(robots[0].last.residual) if robots and robots[0].last else None),
        "converged_at_s": learner.converged_at if learner else None,
        "learning_wall_time_s": learner.learning_wall if learner else 0.0,
        "time_cost": controller.running_cost.time_cost if controller.running_cost else None,
        "intervals": int(sum(len(r.costs) for r in robots)),
        "weights": [None if r.weights is None else r.weights.tolist() for r in robots],
        "check_costs": list(getattr(controller, "check_costs", [])),
        "history": list(learner.history) if learner else [],
        "initial_policy": cfg.initial_policy,
        "learn": bool(cfg.learn),
        "parked_at_s": list(controller.arrival.parked_at) if learner else [],
        "rejections": dict(learner.rejections) if learner else {},
        "disturbance_observer": _observer_summary(controller),
    }
    if controller.team is not None:
        details.update(_team_summary(controller, details))
    return ControllerReport(
        mode=cfg.mode,
        converged=bool(learner.converged) if learner else False,
        reason=learner.reason if learner else "not started",
        details=details,
    )


def _team_summary(controller: IRLController, details: dict[str, object]) -> dict[str, object]:
    team = controller.team
    law = getattr(controller, "law", None)
    problem = getattr(controller, "problem", None)
    out: dict[str, object] = {
        "time_cost": (
            team.time_accounting
            if problem is not None and problem.n_robots > 1
            else details.get("time_cost")
        ),
        "pair_term": {
            **_pair_lengths(team.pair if law is None or law.pair is None else law.pair),
            "active_periods": int(law.pair_active_periods if law else 0),
            "plan_periods": int(law.plan_periods if law else 0),
        },
    }
    if problem is not None:
        out["time_shares"] = [float(s) for s in controller.learner.time_shares]
        out["team_time_s"] = controller.team_time
    if team.obstacle_term is not None:
        out["obstacle_term"] = vars(team.obstacle_term)
    if team.wall_barrier is not None and problem is not None and problem.obstacles:
        out["wall_barrier"] = vars(team.wall_barrier.at_safety_distance(problem.safety_distance))
    if team.stop_barrier is not None and problem is not None:
        out["stop_barrier"] = vars(team.stop_barrier.at_safety_distance(problem.safety_distance))
    bottlenecks = getattr(law, "bottlenecks", None)
    if bottlenecks is not None:
        out["bottleneck"] = {**vars(bottlenecks.settings), "events": int(bottlenecks.events)}
    out["safety_filter"] = (
        None
        if team.safety_filter is None
        else {**vars(team.safety_filter), "periods_changed": int(law.filter_periods)}
    )
    return out


def _pair_lengths(term: PairTerm) -> dict[str, object]:
    """The pair term's settings as used: lengths in metres for the run's ``r_s`` (the scaling
    settings, already applied, are left out).
    """
    return {k: v for k, v in vars(term).items() if k != "reference_safety_distance"}


def _observer_summary(controller: IRLController) -> dict[str, object]:
    observer = getattr(controller, "observer", None)
    return {
        "on": bool(controller.config.disturbance_observer),
        "time_constant_s": float(controller.config.observer_time_constant),
        "mean_abs_d_hat": None if observer is None else float(observer.mean_abs),
        "samples": 0 if observer is None else int(observer.samples),
    }

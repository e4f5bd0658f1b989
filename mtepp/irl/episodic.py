"""Episodic learning: rollouts in the harness's resettable simulator before the run.

Each episode rolls the current policy plus probing noise out from the start, adds its intervals
to every robot's replay buffer, runs policy iteration for every robot, and accepts the new weights
only if a noise-free check rollout arrives (sensed: within ``home_radius`` of every goal, slower
than ``home_speed`` over ground at the end) with a declared cost ``int r dt`` no higher than the
best so far; else it tries the blends ``episode_blend`` with the current weights, else it stops.
``converged`` means: the last accepted update is the fixed point of policy iteration on its batch
(weight change below ``tolerance``) and passed its check rollout unblended.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from mtepp.estimation.wind import wind_track
from mtepp.interface import Observation, Rollout, Simulator
from mtepp.irl.robot import _disturbance_track, _ground_frame

if TYPE_CHECKING:
    from mtepp.irl.controller import IRLController

__all__ = ["learn_episodic"]

Weights = list[np.ndarray | None]  # per robot: (n_features,) weights, or None (the PD prior)


def _table(weights: Weights, n_features: int) -> tuple[np.ndarray, np.ndarray]:
    has = np.array([w is not None for w in weights], dtype=bool)
    values = np.array([np.zeros(n_features) if w is None else w for w in weights], dtype=float)
    return values.reshape(len(weights), n_features), has


def _policy(ctl: IRLController, weights: Weights, *, probing: bool):
    cfg = ctl.config
    estimator = ctl._new_wind_estimator()
    observer = ctl._new_observer()
    applied: list[np.ndarray | None] = [None]
    table = _table(weights, ctl.learner.table.values.shape[1])
    goals = ctl.problem.goals

    def policy(observation: Observation) -> np.ndarray:
        wind = estimator.update(observation)
        if not cfg.ground_frame:
            wind = np.zeros_like(wind)
        z = _ground_frame(observation.positions, observation.velocities, wind, goals)
        u = ctl.law(z, observation.time, probing=probing, weights=table)
        if observer is not None:
            observer.update(observation.time, observation.velocities, applied[0])
            u = observer.compensate(u, ctl.problem.input_bound)
            applied[0] = u
        estimator.hold(u)
        return u

    return policy


def _rollout(
    ctl: IRLController, simulator: Simulator, weights: Weights, *, probing: bool, duration: float
) -> Rollout:
    return simulator.rollout(
        _policy(ctl, weights, probing=probing),
        duration=duration,
        control_period=ctl.control_period,
        running_cost=ctl.running_cost,
    )


def _add_rollout(ctl: IRLController, rollout: Rollout) -> None:
    """Every robot's IRL intervals along ``rollout`` into its replay buffer."""
    cfg = ctl.config
    m = cfg.interval_steps
    wind = wind_track(rollout, ctl._new_wind_estimator())
    if not cfg.ground_frame:
        wind = np.zeros_like(wind)
    observer = ctl._new_observer()
    model = (
        rollout.inputs if observer is None else _disturbance_track(rollout, observer)
    )  # the inputs the model saw
    if cfg.ground_inputs:  # plus the change of w_hat in g = V + w_hat
        model = model + (np.diff(wind, axis=0) / (ctl.problem.input_gain * cfg.control_period))
    z = _ground_frame(rollout.positions, rollout.velocities, wind, ctl.problem.goals)
    starts = np.arange(1, len(rollout.times) - m, m)
    if len(starts) == 0:
        return
    index = starts[:, None] + np.arange(m + 1)  # (n_intervals, m + 1)
    states = z[index]
    costs = ctl.learner.state_costs(
        rollout.cost_integrals[starts],
        rollout.cost_integrals[starts + m],
        states,
        rollout.inputs[index[:, :m]],
        running_cost_width=ctl._goal_width(),
    )
    ctl.learner.add(states, model[index[:, :m]], costs)


def _check(ctl: IRLController, rollout: Rollout) -> tuple[bool, float]:
    """Arrived (sensed, at the end) and the rollout's declared cost."""
    cfg = ctl.config
    h = np.diff(rollout.times)[:, None, None]
    ground = np.diff(rollout.positions, axis=0) / h
    err = np.linalg.norm(rollout.positions[-1] - ctl.problem.goals, axis=1)
    ok = bool(
        np.all(err < cfg.home_radius)
        and np.all(np.linalg.norm(ground[-1], axis=1) < cfg.home_speed)
    )
    return ok, float(rollout.cost_integrals[-1] - rollout.cost_integrals[0])


def learn_episodic(ctl: IRLController, simulator: Simulator) -> None:
    """Learn over ``config.episodes`` episodes (module docstring); deploys the accepted weights."""
    cfg = ctl.config
    learner = ctl.learner
    robots = learner.robots
    weights: Weights = [r.weights for r in robots]  # the prior
    # The initial PD is admissible but slow; it is not checked: the first candidate only
    # has to arrive within check_duration, later ones must also lower the check cost.
    best = np.inf
    learner.reason = "no episode run"
    for episode in range(cfg.episodes):
        _add_rollout(
            ctl, _rollout(ctl, simulator, weights, probing=True, duration=cfg.episode_duration)
        )
        results = [robot.fit() for robot in robots]
        learner.fits += len(results)
        learner.iterations += sum(r.iterations for r in results)
        candidate = [r.weights for r in results]
        accepted = False
        for alpha in cfg.episode_blend:
            if alpha < 1 and weights[0] is None:
                break
            trial = [
                c if w is None else (1 - alpha) * w + alpha * c for w, c in zip(weights, candidate)
            ]
            ok, cost = _check(
                ctl, _rollout(ctl, simulator, trial, probing=False, duration=cfg.check_duration)
            )
            ctl.check_costs.append(cost)
            if ok and cost <= best:
                accepted = True
                break
        if not accepted:
            learner.rejected += 1
            learner.log_fit(None, accepted=False, cost=float(cost))
            learner.reason = (
                f"episode {episode + 1}: no candidate passed the check rollout "
                f"(arrive and lower cost than {best:.3f}); kept the last policy"
                + (" (converged, accepted earlier)" if learner.converged else "")
            )
            break
        learner.accepted += 1
        change = (
            np.inf
            if weights[0] is None
            else max(np.linalg.norm(t - w) / np.linalg.norm(w) for t, w in zip(trial, weights))
        )
        weights, best = trial, cost
        for robot, w in zip(robots, weights):
            robot.weights = w
        learner.weight_change = float(change)
        learner.log_fit(None, accepted=True, cost=float(cost))
        # the stopping rule: policy iteration converged (weight change below
        # the tolerance) and the improved policy passed the check rollout
        learner.converged = alpha == 1.0 and all(r.converged for r in results)
        state = (
            "policy iteration converged and the check rollout passed"
            if learner.converged
            else "accepted a blended or unconverged update"
        )
        learner.reason = (
            f"episode {episode + 1}: {state} (check cost {cost:.3f}, change "
            f"from the previous episode {change:.2e})"
        )
        if change < cfg.settle_change:
            learner.reason += f"; stopped: change < {cfg.settle_change:g}"
            break

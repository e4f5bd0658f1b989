"""A closed-form world of eq. 1 for tests and benchmarks: :class:`ExactSimulator`.

The wind is the world's, never the controller's. The harness's MuJoCo world is the product;
this one is exact and fast: eq. 1 with ``A_s = E_s = I`` is integrated in closed form under
inputs held over each control period, and :func:`run_exact_episode` runs any
:class:`mtepp.interface.Controller` in it the way the harness's ``run_episode`` does.
"""

from __future__ import annotations

import time as wallclock

import numpy as np

from mtepp.cost import RunningCost
from mtepp.interface import Observation, Rollout
from mtepp.problem import TeamProblem

__all__ = ["ExactSimulator", "run_exact_episode"]


class ExactSimulator:
    """Episodes of eq. 1 with ``A_s = E_s = I`` under held inputs, solved in closed form.

    ``L(t+h) = L + (V + W) h + (B_s U + d) h^2 / 2``, ``V(t+h) = V + (B_s U + d) h``, with
    ``d = 0`` (eq. 1) unless an unmodelled constant ``acceleration`` is given; the running cost
    is integrated by Simpson's rule on ``substeps`` points per control period. Implements
    :class:`mtepp.interface.Simulator`.

    Parameters
    ----------
    problem : TeamProblem
    wind : callable or (2,) array
        Constant wind, or ``wind(t) -> (2,)`` (held per control period: a gust model).
    substeps : int
    acceleration : (2,) or (n_robots, 2) array, optional
        ``d``, m/s^2: an acceleration eq. 1 does not have, hidden from the controller like the
        wind (the tests of :class:`mtepp.estimation.observer.DisturbanceObserver`). Default zero.
    """

    def __init__(
        self,
        problem: TeamProblem,
        wind,
        *,
        substeps: int = 10,
        acceleration: np.ndarray | None = None,
    ) -> None:
        self.problem = problem
        if callable(wind):
            self.wind = wind
        else:
            constant = np.asarray(wind, dtype=float)
            self.wind = lambda t: constant
        self.substeps = int(substeps)
        self.acceleration = np.broadcast_to(
            np.zeros(2) if acceleration is None else np.asarray(acceleration, dtype=float),
            problem.starts.shape,
        )

    def rollout(
        self,
        policy,
        *,
        duration: float,
        control_period: float,
        running_cost: RunningCost,
        positions: np.ndarray | None = None,
        velocities: np.ndarray | None = None,
    ) -> Rollout:
        """Run ``policy`` (``Observation -> (n, 2)``) for ``duration`` seconds."""
        p = self.problem
        n_steps = int(round(duration / control_period))
        h = control_period
        L = np.array(p.starts if positions is None else positions, dtype=float)
        V = np.zeros_like(L) if velocities is None else np.array(velocities, dtype=float)
        s = np.linspace(0.0, h, 2 * self.substeps + 1)
        simpson = np.ones(len(s))
        simpson[1:-1:2], simpson[2:-1:2] = 4, 2
        simpson *= h / (6 * self.substeps)
        times = np.arange(n_steps + 1) * h
        pos = np.zeros((n_steps + 1, *L.shape))
        vel = np.zeros_like(pos)
        inputs = np.zeros((n_steps, *L.shape))
        costs = np.zeros(n_steps + 1)
        pos[0], vel[0] = L, V
        for k in range(n_steps):
            obs = Observation(float(times[k]), L.copy(), V.copy(), float(costs[k]))
            u = np.clip(np.asarray(policy(obs), dtype=float), -p.input_bound, p.input_bound)
            a = p.input_gain * u + self.acceleration
            w = np.asarray(self.wind(times[k]), dtype=float)
            ss = s[:, None, None]
            path = L[None] + (V + w)[None] * ss + 0.5 * a[None] * ss**2
            r = running_cost(path, np.broadcast_to(u, path.shape))
            costs[k + 1] = costs[k] + float(simpson @ r)
            L = L + (V + w) * h + 0.5 * a * h * h
            V = V + a * h
            pos[k + 1], vel[k + 1], inputs[k] = L, V, u
        return Rollout(times, pos, vel, inputs, costs)


def run_exact_episode(
    problem: TeamProblem,
    controller,
    wind,
    *,
    duration: float = 80.0,
    rng: int | np.random.Generator | None = None,
    episodic: bool = False,
    substeps: int = 10,
    acceleration: np.ndarray | None = None,
) -> dict[str, object]:
    """Run ``controller`` in :class:`ExactSimulator` like the harness's ``run_episode``.

    Returns a dict with ``arrival_times`` (held within 1 m and below 0.1 m/s over ground to the
    end, ``nan`` if never), ``J`` (per robot: ``int_0^{T_i} (rho + U^T P U) dt``), ``max_abs_u``,
    ``wall_time_s`` (reset, learning and the run) and ``learner`` (``summary()``).
    ``acceleration`` is :class:`ExactSimulator`'s unmodelled ``d``.
    """
    started = wallclock.perf_counter()
    sim = ExactSimulator(problem, wind, substeps=substeps, acceleration=acceleration)
    learning_world = (
        ExactSimulator(problem, wind, substeps=substeps, acceleration=acceleration)
        if episodic
        else None
    )
    setup = controller.reset(problem, rng=np.random.default_rng(rng), simulator=learning_world)
    roll = sim.rollout(
        controller.act,
        duration=duration,
        control_period=setup.control_period,
        running_cost=setup.running_cost,
    )
    wall = wallclock.perf_counter() - started
    h = setup.control_period
    wind_path = np.array([np.asarray(sim.wind(t), float) for t in roll.times[:-1]])
    end_ground = roll.velocities[1:] + wind_path[:, None, :]
    err = np.linalg.norm(roll.positions[1:] - problem.goals, axis=2)
    ok = (err <= 1.0) & (np.linalg.norm(end_ground, axis=2) < 0.1)
    n = problem.n_robots
    arrival = np.full(n, np.nan)
    J = np.full(n, np.nan)
    power = np.sum(problem.energy_weight * roll.inputs**2, axis=2)
    for i in range(n):
        if ok[-1, i]:
            bad = np.nonzero(~ok[:, i])[0]
            k = -1 if len(bad) == 0 else bad[-1]  # ok[k] is the state at times[k + 1]
            arrival[i] = roll.times[k + 1]
            J[i] = problem.rho * arrival[i] + power[: k + 1, i].sum() * h
    return {
        "arrival_times": arrival,
        "J": J,
        "max_abs_u": float(np.abs(roll.inputs).max()),
        "wall_time_s": wall,
        "learner": controller.summary().to_dict(),
        "rollout": roll,
    }

"""A Gymnasium ``Env`` over any mtepp scenario: one agent that moves the whole team.

=================  ===========================================================================
action             ``Box(-U_M, U_M, (2 N,))``: every robot's input ``U_i``, robot by robot
                   (clipped to the bounds)
observation        ``Box((4 N,))``: for every robot, ``L_i - L_if`` and its sensed velocity
                   ``V_i`` (never the wind)
reward             minus the declared running cost of eq. 4 (per-robot time cost, energy,
                   collision) integrated over the control period
terminated         every robot is home (the harness's arrival rule over a whole period)
truncated          after ``duration`` simulated seconds
info               ``time``, ``home`` (per robot), ``min_separation`` (m, this period),
                   ``safety_distance`` and ``violations`` (so far)
=================  ===========================================================================

For a single-robot scenario this is the usual single-agent control task; for a team it is the
centralised version of :class:`harness.rl.parallel.TeamParallelEnv`. :meth:`TeamEnv.sensed` is
the sensed :class:`mtepp.interface.Observation` of the team, for :mod:`mtepp`'s controllers.
"""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

import numpy as np

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as exc:  # pragma: no cover - the message is the point
    raise ImportError(
        f"harness.rl.single needs Gymnasium: pip install 'mtepp[rl]' ({exc})"
    ) from None

from harness.rl.simulation import TeamSimulation
from harness.scenario import Scenario
from mtepp.interface import Observation

__all__ = ["TeamEnv"]


class TeamEnv(gymnasium.Env):
    """The whole team as one agent (module table).

    Parameters
    ----------
    scenario : Scenario or path
    disturbance, coupling, duration, control_period
        As :class:`~harness.rl.simulation.TeamSimulation`.
    """

    metadata: ClassVar[dict] = {"render_modes": []}

    def __init__(
        self,
        scenario: Scenario | str | Path,
        *,
        disturbance: str | None = None,
        coupling: str = "current",
        duration: float = 80.0,
        control_period: float = 0.15,
    ) -> None:
        self.simulation = TeamSimulation(
            scenario,
            disturbance=disturbance,
            coupling=coupling,
            duration=duration,
            control_period=control_period,
        )
        problem = self.simulation.problem
        bound = problem.input_bound.ravel().astype(np.float32)
        self.action_space = spaces.Box(-bound, bound, dtype=np.float32)
        self.observation_space = spaces.Box(
            -np.inf, np.inf, shape=(4 * problem.n_robots,), dtype=np.float32
        )
        self.render_mode = None

    def _vector(self, observation: Observation) -> np.ndarray:
        offsets = observation.positions - self.simulation.problem.goals
        return np.concatenate([offsets, observation.velocities], axis=1).ravel().astype(np.float32)

    def _info(self, observation: Observation, home, min_separation: float, violations: int):
        return {
            "time": observation.time,
            "home": np.asarray(home, dtype=bool),
            "min_separation": float(min_separation),
            "safety_distance": self.simulation.problem.safety_distance,
            "violations": int(violations),
        }

    def sensed(self) -> Observation:
        """What the robots sense now, as :mod:`mtepp`'s controllers take it."""
        return self.simulation.observation()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode: the wind drawn from ``seed``; returns ``(observation, info)``."""
        super().reset(seed=seed)
        observation = self.simulation.reset(self.np_random)
        home = np.zeros(self.simulation.problem.n_robots, dtype=bool)
        return self._vector(observation), self._info(observation, home, np.inf, 0)

    def step(self, action: np.ndarray):
        """Hold ``action`` ``(2 N,)`` for one control period; returns ``(observation, reward,
        terminated, truncated, info)`` (module table).
        """
        outcome = self.simulation.step(np.asarray(action, dtype=float))
        observation = self.simulation.observation()
        terminated = bool(np.all(outcome.home))
        truncated = self.simulation.truncated and not terminated
        info = self._info(observation, outcome.home, outcome.min_separation, outcome.violations)
        return self._vector(observation), -float(outcome.cost), terminated, truncated, info

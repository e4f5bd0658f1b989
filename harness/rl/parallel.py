"""A PettingZoo ``ParallelEnv`` over any mtepp scenario: one agent per robot.

=================  ===========================================================================
agents             the robot names (``robot_1``, ...)
action             ``Box(-U_M, U_M, (2,))``: the robot's input ``U_i``, in actuator units
                   (clipped to the bound)
observation        ``Box((4 + 4 (N - 1),))``: the robot's own ``L_i - L_if`` and sensed
                   velocity ``V_i``, then, for every other robot in order, its position
                   relative to this one and its sensed velocity (what the robots sense; never
                   the wind)
reward             shared by all agents: minus the declared running cost of eq. 4 (per-robot
                   time cost, energy, collision) integrated over the control period
termination        every agent at once, when every robot is home (the harness's arrival rule:
                   within 1 m of its goal below 0.1 m/s over a whole period)
truncation         every agent at once, after ``duration`` simulated seconds
infos              per agent: ``time``, ``home``, ``min_separation`` (the period's smallest pair
                   distance, m), ``safety_distance`` and ``violations`` (stretches below
                   ``r_s`` so far)
=================  ===========================================================================

The world is :class:`~harness.rl.simulation.TeamSimulation`: the same MuJoCo physics, hidden wind
and safety monitor as ``mtepp run``. ``reset(seed=S)`` draws the wind from ``S``.
:meth:`TeamParallelEnv.sensed` is the sensed :class:`mtepp.interface.Observation` of the team, for
:mod:`mtepp`'s controllers.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import ClassVar

import numpy as np

try:
    from gymnasium import spaces
    from pettingzoo import ParallelEnv
except ImportError as exc:  # pragma: no cover - the message is the point
    raise ImportError(
        f"harness.rl.parallel needs PettingZoo and Gymnasium: pip install 'mtepp[rl]' ({exc})"
    ) from None

from harness.rl.simulation import TeamSimulation
from harness.scenario import Scenario
from mtepp.interface import Observation

__all__ = ["TeamParallelEnv", "agent_observations"]


def agent_observations(observation: Observation, goals: np.ndarray) -> np.ndarray:
    """Each robot's observation vector, ``(n_robots, 4 n_robots)`` float32 (module table)."""
    positions, velocities = observation.positions, observation.velocities
    n = len(positions)
    rows = np.empty((n, 4 * n), dtype=np.float32)
    for i in range(n):
        others = [j for j in range(n) if j != i]
        rows[i, :4] = [*(positions[i] - goals[i]), *velocities[i]]
        relative = positions[others] - positions[i]
        rows[i, 4:] = np.concatenate([relative, velocities[others]], axis=1).ravel()
    return rows


class TeamParallelEnv(ParallelEnv):
    """One agent per robot of ``scenario`` (module table).

    Parameters
    ----------
    scenario : Scenario or path
    disturbance, coupling, duration, control_period
        As :class:`~harness.rl.simulation.TeamSimulation`.
    """

    metadata: ClassVar[dict] = {"name": "mtepp_team_v0", "render_modes": []}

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
        self.possible_agents = list(problem.robot_names)
        self.agents: list[str] = []
        self.render_mode = None
        self._rng = np.random.default_rng()
        self._size = 4 * problem.n_robots

    @functools.cache  # noqa: B019 - one space object per agent, as the API asks
    def observation_space(self, agent: str) -> spaces.Box:
        """The agent's observation vector (module table)."""
        return spaces.Box(-np.inf, np.inf, shape=(self._size,), dtype=np.float32)

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Box:
        """The agent's input, bounded by its motors' ``ctrlrange``."""
        bound = self.simulation.problem.input_bound[self.possible_agents.index(agent)]
        return spaces.Box(-bound.astype(np.float32), bound.astype(np.float32), dtype=np.float32)

    def _observations(self, observation: Observation) -> dict[str, np.ndarray]:
        rows = agent_observations(observation, self.simulation.problem.goals)
        return {agent: rows[k] for k, agent in enumerate(self.possible_agents)}

    def sensed(self) -> Observation:
        """What the robots sense now, as :mod:`mtepp`'s controllers take it."""
        return self.simulation.observation()

    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        """Start an episode: the wind drawn from ``seed``; observations and infos by agent."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        observation = self.simulation.reset(self._rng)
        self.agents = list(self.possible_agents)
        problem = self.simulation.problem
        infos = {
            agent: {
                "time": observation.time,
                "home": False,
                "min_separation": float("inf"),
                "safety_distance": problem.safety_distance,
                "violations": 0,
            }
            for agent in self.agents
        }
        return self._observations(observation), infos

    def step(self, actions: dict[str, np.ndarray]):
        """Hold each agent's action for one control period (an agent without one holds zero);
        returns observations, rewards, terminations, truncations and infos by agent.
        """
        if not self.agents:
            raise RuntimeError("the episode is over; call reset()")
        inputs = np.zeros((len(self.possible_agents), 2))
        for k, agent in enumerate(self.possible_agents):
            if agent in actions:
                inputs[k] = actions[agent]
        outcome = self.simulation.step(inputs)
        observation = self.simulation.observation()
        everyone_home = bool(np.all(outcome.home))
        truncated = self.simulation.truncated and not everyone_home
        agents = list(self.agents)
        infos = {
            agent: {
                "time": observation.time,
                "home": bool(outcome.home[self.possible_agents.index(agent)]),
                "min_separation": outcome.min_separation,
                "safety_distance": self.simulation.problem.safety_distance,
                "violations": outcome.violations,
            }
            for agent in agents
        }
        observations = self._observations(observation)
        rewards = dict.fromkeys(agents, -float(outcome.cost))
        terminations = dict.fromkeys(agents, everyone_home)
        truncations = dict.fromkeys(agents, truncated)
        if everyone_home or truncated:
            self.agents = []
        return (
            {a: observations[a] for a in agents},
            rewards,
            terminations,
            truncations,
            infos,
        )

    def render(self) -> None:
        """No live rendering: record with ``mtepp run --video`` instead."""
        return None

    def close(self) -> None:
        """End the episode."""
        self.agents = []

"""The contract between a controller and the world that runs it.

The harness owns physics, wind and files; a controller sees only what a robot senses, the
time, and the running cost integrated by the harness (the integral reinforcement of eq. 16).
It lives in ``mtepp`` (not ``harness``) so that learners can implement it without importing
the world. Data flows one way per control period::

    world --Observation--> controller.act --inputs (n_robots, 2)--> world

Call order, per episode: ``setup = controller.reset(problem, rng=...)`` returns an
:class:`EpisodeSetup` (the control period and the running cost the harness integrates); ``act``
once per ``setup.control_period`` from ``time = 0``; ``summary()`` at the end. A controller that
learns over repeated episodes receives a :class:`Simulator` in ``reset`` (``simulator=None`` in a
single online run).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from mtepp.cost import RunningCost
from mtepp.problem import TeamProblem

__all__ = [
    "Controller",
    "ControllerReport",
    "EpisodeSetup",
    "LearnsOnce",
    "Observation",
    "Rollout",
    "Simulator",
]


@dataclass(frozen=True, eq=False)
class Observation:
    """What the robots sense at one instant.

    Attributes
    ----------
    time : float
        Seconds since the episode started.
    positions : (n_robots, 2) array
        ``L_i`` in metres (over ground).
    velocities : (n_robots, 2) array
        ``V_i``, each robot's own velocity relative to the medium (an airspeed or water-speed
        sensor), m/s. Under the ``current`` coupling ``dL/dt = V + W``.
    cost_integral : float
        ``int_0^time r(X, U) dt`` of the controller's declared running cost, integrated by the
        harness at the physics rate. Differences over any interval give eq. 16's integral.
    """

    time: float
    positions: np.ndarray
    velocities: np.ndarray
    cost_integral: float


@dataclass(frozen=True)
class EpisodeSetup:
    """What :meth:`Controller.reset` tells the harness about the episode it starts.

    Attributes
    ----------
    control_period : float
        Seconds between calls to ``act``; a whole number of the world's physics steps.
    running_cost : RunningCost
        The cost the harness integrates at the physics rate into ``Observation.cost_integral``
        (the integral reinforcement of eq. 16).
    """

    control_period: float
    running_cost: RunningCost


@dataclass(frozen=True)
class ControllerReport:
    """What a controller reports about a run: the ``learner`` block of the run's JSON.

    Attributes
    ----------
    mode : str
        ``"none"`` for a controller that does not learn, else how it learned (``"online"``,
        ``"episodic"``).
    converged : bool or None
        Whether its learning converged (``None``: it does not learn).
    reason : str or None
        Why it stopped learning, or why it did not converge.
    details : mapping
        Everything else it reports, JSON values only (``str``, numbers, ``bool``, ``None``,
        lists and dicts of them).
    """

    mode: str
    converged: bool | None = None
    reason: str | None = None
    details: Mapping[str, object] = field(default_factory=dict)

    def to_dict(self) -> dict[str, object]:
        """The JSON block: ``mode``, ``converged`` and ``reason`` (when set), then the details."""
        out: dict[str, object] = {"mode": self.mode}
        if self.converged is not None:
            out["converged"] = bool(self.converged)
        if self.reason is not None:
            out["reason"] = self.reason
        return {**out, **dict(self.details)}


@runtime_checkable
class Controller(Protocol):
    """A team controller run by the harness.

    Attributes
    ----------
    name : str
        Short name used in reports (``"pd"``, ``"irl"``).
    control_period : float
        Seconds between calls to ``act`` (an integer multiple of the physics timestep), known
        before ``reset`` so that a command can check it against a scenario first; ``reset``
        returns it again in its :class:`EpisodeSetup`, which is what the harness uses.
    """

    name: str
    control_period: float

    def reset(
        self,
        problem: TeamProblem,
        *,
        rng: np.random.Generator,
        simulator: Simulator | None = None,
    ) -> EpisodeSetup:
        """Start an episode on ``problem``; learners may use ``simulator`` first."""

    def act(self, observation: Observation) -> np.ndarray:
        """Inputs ``U``, ``(n_robots, 2)``, held for one control period; ``|U| <= U_M``."""

    def summary(self) -> ControllerReport:
        """What the controller reports about itself (the JSON ``learner`` block)."""


@runtime_checkable
class LearnsOnce(Protocol):
    """A controller whose learning can be kept and reused: the episodic-learning state protocol.

    A Monte Carlo suite of an episodic learner learns once: it calls :meth:`export_state` after
    the first learning ``reset``, caches the state (JSON values only), and every run calls
    :meth:`load_state` on a fresh controller before its ``reset``, which then uses the state
    instead of learning again. A controller without these two methods learns in every run.
    """

    def export_state(self) -> dict[str, object]:
        """What was learned, as JSON values (e.g. the weights), after ``reset``."""
        ...

    def load_state(self, state: dict[str, object]) -> None:
        """Use ``state`` (from :meth:`export_state`) instead of learning at the next ``reset``."""
        ...


@dataclass(frozen=True, eq=False)
class Rollout:
    """A simulated episode: observations at every control period.

    Attributes
    ----------
    times : (n_steps + 1,) array
    positions, velocities : (n_steps + 1, n_robots, 2) arrays
    inputs : (n_steps, n_robots, 2) array
        Held on ``[times[k], times[k+1])``.
    cost_integrals : (n_steps + 1,) array
        Cumulative integral of the running cost.
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    inputs: np.ndarray
    cost_integrals: np.ndarray


class Simulator(Protocol):
    """Episodes on demand in the harness's world, wind hidden (for episodic learning)."""

    def rollout(
        self,
        policy: Callable[[Observation], np.ndarray],
        *,
        duration: float,
        control_period: float,
        running_cost: RunningCost,
        positions: np.ndarray | None = None,
        velocities: np.ndarray | None = None,
    ) -> Rollout:
        """Run ``policy`` from the given state (default: the scenario's start) for ``duration``."""
        ...

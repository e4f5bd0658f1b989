"""The learner's data as arrays over robots: the open IRL interval and the replay buffer.

Every control period the controller folds the team's ground-frame state ``z`` ``(n_robots, 4)``
and the input it applies ``(n_robots, 2)`` into :class:`IntervalRecorder`; when an interval of
``m = interval_steps`` periods closes, its ``m + 1`` states, ``m`` model inputs and each robot's
``int q dt`` go into :class:`ReplayBuffer` (eq. 16's data, one buffer row per robot). Both hold
numpy arrays indexed by robot; nothing here loops over robots.
"""

from __future__ import annotations

import numpy as np

__all__ = ["IntervalRecorder", "ReplayBuffer"]


class IntervalRecorder:
    """The open IRL interval of every robot at once.

    Parameters
    ----------
    n_robots : int
    steps : int
        ``m``, control periods per interval.
    """

    def __init__(self, n_robots: int, steps: int) -> None:
        self.steps = int(steps)
        self.states = np.zeros((steps + 1, n_robots, 4))
        self.inputs = np.zeros((steps, n_robots, 2))  # what the model saw (eq. 19)
        self.applied = np.zeros((steps, n_robots, 2))  # what the world applied (Phi)
        self.n_states = 0  # 0: no interval open
        self.n_inputs = 0
        self.cost0 = 0.0

    @property
    def is_open(self) -> bool:
        """Whether an interval is open."""
        return self.n_states > 0

    @property
    def has_input(self) -> bool:
        """Whether the open interval holds at least one input (the period that just ended)."""
        return self.n_states > 0 and self.n_inputs > 0

    @property
    def full(self) -> bool:
        """Whether the open interval holds its ``m`` inputs (the next state closes it)."""
        return self.n_states > 0 and self.n_inputs == self.steps

    def open(self, z: np.ndarray, cost: float) -> None:
        """Start an interval at states ``z`` ``(n_robots, 4)`` with the cost integral ``cost``."""
        self.states[0] = z
        self.n_states, self.n_inputs = 1, 0
        self.cost0 = cost

    def add_state(self, z: np.ndarray) -> None:
        """Append the states ``z`` ``(n_robots, 4)`` to the open interval."""
        self.states[self.n_states] = z
        self.n_states += 1

    def add_input(self, inputs: np.ndarray) -> None:
        """Append the input applied next ``(n_robots, 2)`` (model and applied alike)."""
        self.inputs[self.n_inputs] = inputs
        self.applied[self.n_inputs] = inputs
        self.n_inputs += 1

    def set_last_model_input(self, inputs: np.ndarray) -> None:
        """Replace the model input of the period that just ended, ``(n_robots, 2)``."""
        self.inputs[self.n_inputs - 1] = inputs

    def shift_last_model_input(self, shift: np.ndarray) -> None:
        """Add ``shift`` ``(n_robots, 2)`` to the model input of the period that just ended."""
        self.inputs[self.n_inputs - 1] = self.inputs[self.n_inputs - 1] + shift

    def close(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """The closed interval: states ``(m + 1, n, 4)``, model and applied inputs
        ``(m, n, 2)`` (copies) and the cost integral at its start; the recorder is then empty.
        """
        self.n_states = self.n_inputs = 0
        return self.states.copy(), self.inputs.copy(), self.applied.copy(), self.cost0


class ReplayBuffer:
    """Every robot's stored intervals, ``(n_robots, capacity, ...)`` arrays grown by doubling.

    Robot ``i`` holds ``count[i]`` intervals (an interval with a non-finite entry is dropped for
    that robot alone, so the counts can differ).

    Parameters
    ----------
    n_robots, steps : int
    capacity : int
        Initial room, intervals per robot.
    """

    def __init__(self, n_robots: int, steps: int, *, capacity: int = 256) -> None:
        self.steps = int(steps)
        self.count = np.zeros(n_robots, dtype=int)
        self._states = np.zeros((n_robots, capacity, steps + 1, 4))
        self._inputs = np.zeros((n_robots, capacity, steps, 2))
        self._costs = np.zeros((n_robots, capacity))

    def _grow(self, need: int) -> None:
        capacity = self._costs.shape[1]
        if need <= capacity:
            return
        new = max(need, 2 * capacity)
        for name in ("_states", "_inputs", "_costs"):
            old = getattr(self, name)
            grown = np.zeros((old.shape[0], new, *old.shape[2:]))
            grown[:, :capacity] = old
            setattr(self, name, grown)

    def add(self, states: np.ndarray, inputs: np.ndarray, costs: np.ndarray) -> None:
        """Append intervals, each robot's in order.

        Parameters
        ----------
        states : (n_intervals, m + 1, n_robots, 4) array
        inputs : (n_intervals, m, n_robots, 2) array
        costs : (n_intervals, n_robots) array
            ``int q dt`` of each interval and robot.
        """
        if len(states) == 1 and np.isfinite(costs).all():  # one interval (every period's case)
            if np.isfinite(states).all() and np.isfinite(inputs).all():
                # every robot keeps it: the general path's copies, without its bookkeeping
                count = self.count
                self._grow(int(count.max()) + 1)
                robots = np.arange(len(count))
                self._states[robots, count] = states[0].transpose(1, 0, 2)
                self._inputs[robots, count] = inputs[0].transpose(1, 0, 2)
                self._costs[robots, count] = costs[0]
                count += 1
                return
        ok = (
            np.all(np.isfinite(states), axis=(1, 3))
            & np.all(np.isfinite(inputs), axis=(1, 3))
            & np.isfinite(costs)
        )  # (n_intervals, n_robots)
        slot = self.count[None, :] + np.cumsum(ok, axis=0) - 1
        self._grow(int(self.count.max() + ok.sum(axis=0).max()) if ok.size else 0)
        k, i = np.nonzero(ok)
        self._states[i, slot[k, i]] = states[k, :, i]
        self._inputs[i, slot[k, i]] = inputs[k, :, i]
        self._costs[i, slot[k, i]] = costs[k, i]
        self.count += ok.sum(axis=0)

    def states(self, robot: int) -> np.ndarray:
        """Robot ``robot``'s stored states, ``(count, m + 1, 4)`` (a view)."""
        return self._states[robot, : self.count[robot]]

    def inputs(self, robot: int) -> np.ndarray:
        """Robot ``robot``'s stored model inputs, ``(count, m, 2)`` (a view)."""
        return self._inputs[robot, : self.count[robot]]

    def costs(self, robot: int) -> np.ndarray:
        """Robot ``robot``'s stored ``int q dt``, ``(count,)`` (a view)."""
        return self._costs[robot, : self.count[robot]]

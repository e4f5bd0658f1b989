"""A run's faults, drawn and applied: :func:`draw_faults` gives a :class:`RunFaults`.

The run loop (:func:`harness.runner.run_episode`) calls two methods, and nothing else of the run
changes:

* :meth:`RunFaults.observe` turns what the robots sensed into what the controller gets:
  sensor faults first (``bias``, then ``noise``, each robot and axis on its own), then the link
  (``latency``, then ``drop``), in the order the specs were given within each stage;
* :meth:`RunFaults.actuate` turns the controller's checked inputs into what the motors deliver
  (``degrade`` scales a robot's input, ``stop`` zeroes it from the period the robot stops in;
  ``stop`` with ``mode=hold`` also sets its velocity over ground to zero at the start of every
  period from then on, so that it stays where it stopped).

The records keep the truth: a run's trajectory holds the positions and velocities the world
had, never the corrupted ones; its inputs are those the motors delivered.

Randomness: :func:`draw_faults` draws, spec by spec in the order given, from the one generator
it is handed (the run's fault stream): ``noise`` and ``drop`` one integer seed each for their
own generator, ``bias`` the position then the velocity offsets ``(n_robots, 2)``, ``degrade``
its robot when it is drawn, ``stop`` its robot when drawn then its time. With no spec nothing is
drawn and both methods return their argument itself.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from harness.faults.spec import FaultError, FaultSpec
from mtepp.interface import Observation

if TYPE_CHECKING:
    from harness.world import World

__all__ = ["DrawnFault", "RunFaults", "draw_faults"]

_STAGES = {"bias": 0, "noise": 0, "latency": 1, "drop": 1, "degrade": 2, "stop": 2}


@dataclass
class DrawnFault:
    """One fault of one run: its spec and what was drawn for it.

    Attributes
    ----------
    spec : FaultSpec
    robot : int or None
        Index from 0 of the robot it acts on (``degrade``, ``stop``).
    time : float or None
        ``stop``: the drawn time at which the robot stops responding, s.
    offsets : (2, n_robots, 2) array or None
        ``bias``: the position and velocity offsets.
    generator : numpy.random.Generator or None
        ``noise``, ``drop``: their own stream.
    stopped_at : float or None
        ``stop``: the start of the first control period the robot did not respond in (set as
        the run goes; ``None`` if the run ended first).
    dropped : int
        ``drop``: observations lost so far.
    """

    spec: FaultSpec
    robot: int | None = None
    time: float | None = None
    offsets: np.ndarray | None = field(default=None, repr=False)
    generator: np.random.Generator | None = field(default=None, repr=False)
    stopped_at: float | None = None
    dropped: int = 0

    def describe(self, robot_names: Sequence[str]) -> dict[str, object]:
        """What a record stores: the spec, its arguments and the draw."""
        p = self.spec.params
        out: dict[str, object] = {"spec": self.spec.text, "kind": self.spec.kind}
        out.update({k: v for k, v in p.items() if k != "robot"})
        if self.robot is not None:
            out["robot"] = self.robot + 1
            out["robot_name"] = robot_names[self.robot]
            out["robot_drawn"] = p.get("robot") is None
        if self.spec.kind == "stop":
            out["time"] = self.time
            out["stopped_at"] = self.stopped_at
        if self.offsets is not None:
            out["position_bias"] = self.offsets[0].tolist()
            out["velocity_bias"] = self.offsets[1].tolist()
        if self.spec.kind == "drop":
            out["dropped"] = self.dropped
        return out


def _draw(spec: FaultSpec, rng: np.random.Generator, n_robots: int) -> DrawnFault:
    p = spec.params
    drawn = DrawnFault(spec)
    if spec.kind in ("noise", "drop"):
        drawn.generator = np.random.default_rng(int(rng.integers(0, 2**63 - 1)))
    elif spec.kind == "bias":
        drawn.offsets = np.stack(
            [
                rng.normal(0.0, p["position"], size=(n_robots, 2)),
                rng.normal(0.0, p["velocity"], size=(n_robots, 2)),
            ]
        )
    if spec.kind in ("degrade", "stop"):
        robot = p["robot"]
        drawn.robot = int(rng.integers(n_robots)) if robot is None else int(robot) - 1
        if not 0 <= drawn.robot < n_robots:
            raise FaultError(
                f"fault '{spec.text}': robot {robot} is out of range: the scenario has robots "
                f"1..{n_robots}; use robot=1..{n_robots} or leave it out to draw one per run"
            )
    if spec.kind == "stop":
        drawn.time = float(rng.uniform(p["start"], p["end"]))
    return drawn


class RunFaults:
    """The faults of one run, applied as it goes (see the module notes).

    Parameters
    ----------
    faults : sequence of DrawnFault
    robot_names : sequence of str
    """

    def __init__(self, faults: Sequence[DrawnFault], robot_names: Sequence[str]) -> None:
        self.faults = list(faults)
        self.robot_names = tuple(robot_names)
        order = sorted(range(len(self.faults)), key=lambda k: _STAGES[self.faults[k].spec.kind])
        self._sensing = [self.faults[k] for k in order if _STAGES[self.faults[k].spec.kind] == 0]
        self._link = [self.faults[k] for k in order if _STAGES[self.faults[k].spec.kind] == 1]
        self._motors = [self.faults[k] for k in order if _STAGES[self.faults[k].spec.kind] == 2]
        self._queues: dict[int, deque[Observation]] = {}
        self._last: dict[int, Observation] = {}
        self._world: World | None = None

    def __bool__(self) -> bool:
        return bool(self.faults)

    def attach(self, world: World) -> None:
        """The world a ``stop`` with ``mode=hold`` anchors its robot in, and whose clock
        ``stop`` reads.
        """
        self._world = world

    def describe(self) -> list[dict[str, object]]:
        """Every fault as a record stores it (spec, arguments, what was drawn)."""
        return [fault.describe(self.robot_names) for fault in self.faults]

    def observe(self, observation: Observation) -> Observation:
        """What the controller gets instead of ``observation`` (``observation`` itself when
        there is no sensor or link fault).
        """
        if not (self._sensing or self._link):
            return observation
        positions, velocities = observation.positions, observation.velocities
        for fault in self._sensing:
            p = fault.spec.params
            if fault.offsets is not None:
                positions = positions + fault.offsets[0]
                velocities = velocities + fault.offsets[1]
            else:
                generator = fault.generator
                positions = positions + generator.normal(0.0, p["position"], positions.shape)
                velocities = velocities + generator.normal(0.0, p["velocity"], velocities.shape)
        seen = Observation(
            time=observation.time,
            positions=positions,
            velocities=velocities,
            cost_integral=observation.cost_integral,
        )
        for fault in self._link:
            key = id(fault)
            if fault.spec.kind == "latency":
                queue = self._queues.setdefault(key, deque(maxlen=fault.spec.params["periods"] + 1))
                queue.append(seen)
                seen = queue[0]
            else:
                last = self._last.get(key)
                lost = fault.generator.random() < fault.spec.params["probability"]
                if last is not None and lost:
                    fault.dropped += 1
                    seen = last
                self._last[key] = seen
        return seen

    def actuate(self, inputs: np.ndarray) -> np.ndarray:
        """What the motors deliver for the checked ``inputs`` ``(n_robots, 2)`` (``inputs``
        itself when there is no motor fault).
        """
        if not self._motors:
            return inputs
        delivered = np.array(inputs, dtype=float)
        now = self._world.time if self._world is not None else 0.0
        for fault in self._motors:
            robot = fault.robot
            if fault.spec.kind == "degrade":
                delivered[robot] *= fault.spec.params["strength"]
                continue
            if fault.stopped_at is None and now >= fault.time - 1e-9:
                fault.stopped_at = now
            if fault.stopped_at is not None:
                delivered[robot] = 0.0
                if fault.spec.params["mode"] == "hold" and self._world is not None:
                    dof = list(self._world.scenario.robots[robot].dof)
                    self._world.data.qvel[dof] = 0.0
        return delivered


def draw_faults(
    specs: Sequence[FaultSpec],
    rng: np.random.Generator | None,
    *,
    robot_names: Sequence[str],
) -> RunFaults:
    """Draw the random parts of ``specs`` for one run (order in the module notes).

    Parameters
    ----------
    specs : sequence of FaultSpec
    rng : numpy.random.Generator or None
        The run's fault stream; may be ``None`` only when ``specs`` is empty.
    robot_names : sequence of str
        The scenario's robots, in order.

    Returns
    -------
    RunFaults

    Raises
    ------
    FaultError
        A spec's ``robot`` is not one of the scenario's.
    """
    if specs and not isinstance(rng, np.random.Generator):
        raise FaultError(
            f"faults need a numpy.random.Generator to draw from; got {type(rng).__name__} "
            "(pass numpy.random.default_rng(seed))"
        )
    n = len(robot_names)
    return RunFaults([_draw(spec, rng, n) for spec in specs], robot_names)

"""The MuJoCo world: robots as planar point masses, the wind applied as physics, sensors.

Two couplings of the wind ``W(L, t)`` (never shown to the controller):

* ``current`` (default, the paper's eq. 1): the robots move in a medium that moves with ``W``.
  MuJoCo's joint velocity is the velocity over ground ``dL/dt = V + W``; the robot's own
  velocity sensor reads ``V = dL/dt - W(L, t)`` (airspeed, water speed). The medium's
  acceleration along the path, ``dW/dt``, is applied as an external force
  ``M (W(L + dL/dt dt, t + dt) - W(L, t)) / dt`` through ``xfrc_applied``, so that ``dV/dt = B U``
  holds. For a constant wind no force is needed and the motion is exactly eq. 1.
* ``force``: the wind is a drag force ``M drag_rate (W - dL/dt)`` on the body and the velocity
  sensor reads the velocity over ground: a stress test beyond the paper's assumptions.

The physics is checked as it runs: :class:`SimulationError` is raised when MuJoCo reports a bad
number in ``qpos``, ``qvel`` or ``qacc`` (its warnings ``mjWARN_BADQPOS``, ``mjWARN_BADQVEL``,
``mjWARN_BADQACC``, after which MuJoCo resets the state and time jumps back), when simulated time
stops advancing, or when a position, velocity or the wind is not finite. A run that diverged is
never reported as if it had finished.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence

import mujoco
import numpy as np

from harness.scenario import Scenario
from harness.scenario.findings import Finding, ScenarioError
from harness.wind import ConstantWind, DisturbanceError, GustWind, Wind

__all__ = ["COUPLINGS", "CouplingError", "SimulationError", "World", "check_worlds", "sense_worlds"]

COUPLINGS = ("current", "force")


class CouplingError(ValueError):
    """An unknown wind coupling."""


class SimulationError(ScenarioError):
    """The physics of a run diverged: a MuJoCo bad-number warning, a non-finite state, or
    simulated time that stopped advancing.

    A :class:`~harness.scenario.findings.ScenarioError` with one finding (element
    ``simulation``), so that ``mtepp run`` reports it as one line with exit status 2, like the
    other problems of a scenario; ``str()`` is that one line.
    """

    def __init__(self, path: object, message: str, *, time: float) -> None:
        super().__init__(path, [Finding("error", "simulation", message)])
        self.message = message
        self.time = time

    def __str__(self) -> str:
        return f"scenario '{self.path}': {self.message}"


_BAD_NUMBER_WARNINGS = (
    ("qpos", mujoco.mjtWarning.mjWARN_BADQPOS),
    ("qvel", mujoco.mjtWarning.mjWARN_BADQVEL),
    ("qacc", mujoco.mjtWarning.mjWARN_BADQACC),
)
_BAD_NUMBER_INDICES = np.array([int(index) for _, index in _BAD_NUMBER_WARNINGS])
_FIX = (
    "check the bodies' masses and the springs and forces on them (a stiff joint on a tiny mass "
    "diverges), the timestep and the wind"
)


class World:
    """One MuJoCo simulation of a scenario under a drawn wind.

    Parameters
    ----------
    scenario : Scenario
    wind : Wind
        The disturbance, already drawn; the world keeps its own copy.
    coupling : {"current", "force"}
    drag_rate : float
        ``1/s``, for the ``force`` coupling only.
    """

    def __init__(
        self, scenario: Scenario, wind: Wind, *, coupling: str = "current", drag_rate: float = 0.2
    ) -> None:
        if coupling not in COUPLINGS:
            raise CouplingError(f"unknown coupling {coupling!r} (known: {', '.join(COUPLINGS)})")
        if not drag_rate > 0:
            raise CouplingError(f"drag_rate must be positive; got {drag_rate}")
        self.scenario = scenario
        self.model = scenario.model
        self.data = mujoco.MjData(self.model)
        self.coupling = coupling
        self.drag_rate = float(drag_rate)
        self._initial_wind = copy.deepcopy(wind)
        self.wind = copy.deepcopy(wind)
        robots = scenario.robots
        self._qpos = np.array([r.qpos for r in robots])
        self._dof = np.array([r.dof for r in robots])
        self._actuators = np.array([r.actuators for r in robots])
        self._bodies = np.array([r.body for r in robots])
        full = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_forward(self.model, self.data)  # computes the inertia that mj_fullM reads
        mujoco.mj_fullM(self.model, self.data, full)
        self._inertia = full[self._dof, self._dof]  # (n_robots, 2)
        # robots are direct children of the worldbody (checked), so body_pos is the start
        self._origins = np.array([self.model.body_pos[r.body][:2] for r in robots])
        self.timestep = float(self.model.opt.timestep)
        if isinstance(wind, GustWind) and wind.tau < self.timestep:
            raise DisturbanceError(
                f"gust tau = {wind.tau:g} s is out of range for scenario '{scenario.name}': "
                f"tau >= its physics timestep {self.timestep:g} s (a shorter correlation time "
                "is noise redrawn every step, whose effect depends on the timestep)"
            )
        # a constant uniform current has dW/dt = 0: the force of step() is exactly zero
        self._steady = coupling == "current" and isinstance(wind, ConstantWind)
        self.reset()

    # --- state -------------------------------------------------------------------------
    def reset(
        self, positions: np.ndarray | None = None, velocities: np.ndarray | None = None
    ) -> None:
        """Back to ``time = 0`` at ``positions`` (default: the starts) with own ``velocities``
        (default: zero, the paper's ``V(0) = 0``); the wind restarts too.
        """
        mujoco.mj_resetData(self.model, self.data)
        self.wind = copy.deepcopy(self._initial_wind)
        problem = self.scenario.problem
        positions = problem.starts if positions is None else np.asarray(positions, dtype=float)
        velocities = np.zeros_like(positions) if velocities is None else np.asarray(velocities)
        self.data.qpos[self._qpos] = positions - self._origins
        if self.coupling == "current":
            wind = self.wind.velocity(0.0, positions)
            if not np.all(np.isfinite(wind)):
                raise DisturbanceError(
                    f"the wind at the robots' starts is not finite ({wind.tolist()} m/s at "
                    "t = 0 s); use a wind with finite parameters"
                )
            self.data.qvel[self._dof] = velocities + wind
        else:
            self.data.qvel[self._dof] = velocities
        mujoco.mj_forward(self.model, self.data)
        self._warnings = self._bad_number_counts()

    @property
    def time(self) -> float:
        """Simulated seconds since the start."""
        return float(self.data.time)

    @property
    def positions(self) -> np.ndarray:
        """``L``, ``(n_robots, 2)``."""
        return self._origins + self.data.qpos[self._qpos]

    @property
    def ground_velocities(self) -> np.ndarray:
        """``dL/dt``, ``(n_robots, 2)``."""
        return self.data.qvel[self._dof].copy()

    def wind_at_robots(self) -> np.ndarray:
        """``W(L, t)`` at each robot, ``(n_robots, 2)`` (harness side only)."""
        return self.wind.velocity(self.time, self.positions)

    @property
    def velocities(self) -> np.ndarray:
        """What the robots' own velocity sensors read, ``(n_robots, 2)``."""
        if self.coupling == "current":
            return self.ground_velocities - self.wind_at_robots()
        return self.ground_velocities

    def sense(self) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:attr:`time`, :attr:`positions`, :attr:`ground_velocities`, :meth:`wind_at_robots`
        and :attr:`velocities` at once (the same numbers, each computed once).
        """
        time = self.time
        positions = self.positions
        ground = self.ground_velocities
        wind = self.wind.velocity(time, positions)
        velocities = ground - wind if self.coupling == "current" else ground.copy()
        return time, positions, ground, wind, velocities

    # --- dynamics ----------------------------------------------------------------------
    def step(self, inputs: np.ndarray) -> None:
        """One physics step with ``inputs`` (``(n_robots, 2)``, actuator units) held.

        Raises
        ------
        SimulationError
            If MuJoCo reset the state after a bad number (time did not advance).
        DisturbanceError
            If the wind is not finite at the robots.
        """
        data, dt, t = self.data, self.timestep, self.time
        data.ctrl[self._actuators] = inputs
        if self._steady:  # xfrc_applied stays zero from reset
            mujoco.mj_step(self.model, data)
            if not data.time > t:
                self.check(t)
            return
        positions, ground = self.positions, self.ground_velocities
        wind_now = self.wind.velocity(t, positions)
        if self.coupling == "current":
            self.wind.advance(t, dt)
            wind_next = self.wind.velocity(t + dt, positions + ground * dt)
            force = self._inertia * (wind_next - wind_now) / dt
        else:
            self.wind.advance(t, dt)
            force = self._inertia * self.drag_rate * (wind_now - ground)
        if not np.all(np.isfinite(force)):
            self._non_finite_wind(t, wind_now)
        data.xfrc_applied[self._bodies, :2] = force
        mujoco.mj_step(self.model, data)
        if not data.time > t:
            self.check(t)

    # --- health -------------------------------------------------------------------------
    def _bad_number_counts(self) -> tuple[int, ...]:
        warning = self.data.warning
        return tuple(int(warning[index].number) for _, index in _BAD_NUMBER_WARNINGS)

    def _non_finite_wind(self, time: float, wind_now: np.ndarray) -> None:
        raise DisturbanceError(
            f"the wind is not finite at t = {time:.2f} s (W = {wind_now.tolist()} m/s at the "
            f"robots, or its change over one step); use a wind with finite parameters"
        )

    def check(self, time_before: float, steps: int = 1) -> None:
        """Raise :class:`SimulationError` if the physics diverged since ``time_before``.

        Checks MuJoCo's bad-number warnings (``mjWARN_BADQPOS``, ``mjWARN_BADQVEL``,
        ``mjWARN_BADQACC``), that time advanced by ``steps`` timesteps, and that positions and
        velocities are finite.
        """
        data = self.data
        counts = self._bad_number_counts()
        expected = time_before + steps * self.timestep
        for (field, index), now, before in zip(_BAD_NUMBER_WARNINGS, counts, self._warnings):
            if now > before:
                dof = int(data.warning[index].lastinfo)
                raise SimulationError(
                    self.scenario.path,
                    f"the simulation diverged after t = {time_before:.2f} s: MuJoCo found a "
                    f"bad number (NaN, inf or above 1e10) in {field} at DOF {dof} "
                    f"({mujoco.mjtWarning(index).name}) and reset the state; {_FIX}",
                    time=time_before,
                )
        if not abs(data.time - expected) <= 1e-6 * max(1.0, abs(expected)):
            raise SimulationError(
                self.scenario.path,
                f"simulated time did not advance: {data.time:.4g} s after {steps} step(s) of "
                f"{self.timestep:g} s from t = {time_before:.4g} s (expected {expected:.4g} s); "
                f"{_FIX}",
                time=time_before,
            )
        state = np.concatenate([data.qpos[self._qpos].ravel(), data.qvel[self._dof].ravel()])
        if not np.all(np.isfinite(state)):
            raise SimulationError(
                self.scenario.path,
                f"a robot's position or velocity is not finite at t = {data.time:.2f} s; {_FIX}",
                time=time_before,
            )

    def advance(
        self,
        inputs: np.ndarray,
        positions: np.ndarray,
        ground_velocities: np.ndarray,
        times: np.ndarray,
        *,
        check: bool = True,
    ) -> None:
        """``len(times)`` physics steps with ``inputs`` held, writing in place the state after
        each: ``positions`` and ``ground_velocities`` ``(len(times), n_robots, 2)``, ``times``
        ``(len(times),)``; the same numbers as :meth:`step` and the properties, faster.
        Then :meth:`check` the physics over those steps (raises :class:`SimulationError`);
        ``check=False`` leaves that to the caller (:func:`check_worlds` checks a batch's
        worlds at once).
        """
        data, qpos, qvel, origins = self.data, self.data.qpos, self.data.qvel, self._origins
        qpos_index, dof_index = self._qpos, self._dof
        start = data.time
        if self._steady:
            # step() without the wind: MuJoCo reads ctrl and never writes it, so writing the
            # held inputs once is writing them before every step
            # the whole qpos and qvel after each step, the robots' entries picked afterwards
            model, mj_step = self.model, mujoco.mj_step
            data.ctrl[self._actuators] = inputs
            qs = np.empty((len(times), len(qpos)))
            vs = np.empty((len(times), len(qvel)))
            for k in range(len(times)):
                t = data.time
                mj_step(model, data)
                if not data.time > t:
                    self.check(t)
                qs[k] = qpos
                vs[k] = qvel
                times[k] = data.time
            np.add(origins, qs[:, qpos_index], out=positions)
            ground_velocities[:] = vs[:, dof_index]
        else:
            step = self.step
            for k in range(len(times)):
                step(inputs)
                np.add(origins, qpos[qpos_index], out=positions[k])
                ground_velocities[k] = qvel[dof_index]
                times[k] = data.time
        if check:
            self.check(start, len(times))


def check_worlds(
    worlds: Sequence[World],
    starts: np.ndarray,
    steps: int,
    positions: np.ndarray,
    ground_velocities: np.ndarray,
    times: np.ndarray,
) -> list[int]:
    """:meth:`World.check` of several worlds, each advanced ``steps`` steps from
    ``starts[r]`` by :meth:`World.advance` (``check=False``) into ``positions[r]``,
    ``ground_velocities[r]`` ``(steps, n_robots, 2)`` and ``times[r]`` ``(steps,)``: the
    worlds whose check may fail (their warnings grew, their time is off, or a last position
    or velocity is not finite), tested for all at once; each of those is then to be checked
    on its own (:meth:`World.check` raises its message), the others passed it.
    """
    if not worlds:
        return []
    counts = np.array([w.data.warning.number for w in worlds])[:, _BAD_NUMBER_INDICES]
    before = np.array([w._warnings for w in worlds])
    expected = starts + steps * np.array([w.timestep for w in worlds])
    # World.check's own tests, element by element (origins + qpos is finite iff qpos is)
    on_time = np.abs(times[:, -1] - expected) <= 1e-6 * np.maximum(1.0, np.abs(expected))
    finite = np.isfinite(positions[:, -1]).all(axis=(1, 2)) & np.isfinite(
        ground_velocities[:, -1]
    ).all(axis=(1, 2))
    ok = ~(counts > before).any(axis=1) & on_time & finite
    return np.flatnonzero(~ok).tolist()


def sense_worlds(
    worlds: Sequence[World], positions: np.ndarray, ground_velocities: np.ndarray
) -> list[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None]:
    """:meth:`World.sense` of several worlds from the state :meth:`World.advance` wrote last
    (``positions``, ``ground_velocities`` ``(len(worlds), n_robots, 2)``: each world's now):
    the same numbers; the winds of constant currents as one array. ``None`` for a world
    whose wind raised (its own :meth:`World.sense` raises the same).
    """
    times = [w.time for w in worlds]
    positions = positions.copy()
    ground = ground_velocities.copy()
    if all(type(w.wind) is ConstantWind and w.coupling == "current" for w in worlds):
        wind = np.empty_like(ground)
        wind[:, :, 0] = np.array([w.wind.wx for w in worlds], dtype=float)[:, None]
        wind[:, :, 1] = np.array([w.wind.wy for w in worlds], dtype=float)[:, None]
        velocities = ground - wind
        return list(zip(times, positions, ground, wind, velocities))
    out: list = []
    for w, t, p, g in zip(worlds, times, positions, ground):
        try:
            wind = w.wind.velocity(t, p)
        except Exception:  # that world's own sense() raises it where its run ends
            out.append(None)
            continue
        out.append((t, p, g, wind, g - wind if w.coupling == "current" else g.copy()))
    return out

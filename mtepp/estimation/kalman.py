"""The medium's velocity from noisy sensed states: a Kalman filter on eq. 1.

Per robot and axis the state is ``x = (L, V, W)``: the position over ground, the own velocity
relative to the medium and the medium's velocity, with eq. 1 of the paper and a random-walk
wind,

.. math::

    \\dot L = V + W, \\qquad \\dot V = B_s U + a, \\qquad \\dot W = \\eta,

where ``U`` is the input the controller applied (it knows it; held over each control period),
``a`` white acceleration noise of density ``acceleration_noise^2`` (what the model of the motors
does not have: a weaker actuator, drag; the sensed velocity corrects it) and ``eta`` white noise
of density ``wind_drift^2`` (gusts). Both ``L`` and ``V`` are measured, with white noise of
standard deviations ``sigma_L`` and ``sigma_V``.

Discretised exactly over a step ``h`` with the input held (the state matrix ``A`` has
``A^2 = 0``, so ``exp(A h) = I + A h``):

.. math::

    F = \\begin{pmatrix} 1 & h & h \\\\ 0 & 1 & 0 \\\\ 0 & 0 & 1 \\end{pmatrix}, \\quad
    G = \\begin{pmatrix} B_s h^2/2 \\\\ B_s h \\\\ 0 \\end{pmatrix}, \\quad
    Q = q_a \\begin{pmatrix} h^3/3 & h^2/2 & 0 \\\\ h^2/2 & h & 0 \\\\ 0 & 0 & 0
    \\end{pmatrix} + q_W \\begin{pmatrix} h^3/3 & 0 & h^2/2 \\\\ 0 & 0 & 0 \\\\
    h^2/2 & 0 & h \\end{pmatrix},

``x_k^- = F x_{k-1} + G U``, ``P_k^- = F P_{k-1} F^T + Q``, then the usual update with
``H = (I_2, 0)`` and ``R = diag(sigma_L^2, sigma_V^2)``, in closed form: with
``S = P_HH + R`` (``2 x 2``, inverted by its determinant) the gain is ``K = P H^T S^-1`` and the
posterior covariance is written so that no entry is a difference of near-equal numbers,
``P_HH^+ = K_H R`` and ``P_WH^+ = K_W R`` (``K_H``, ``K_W`` the gain's rows of ``L, V`` and of
``W``) and ``P_WW^+ = P_WW - K_W P_HW``, the Joseph form's value for the optimal gain. The two
axes share ``F``, ``Q``, ``H`` and the noise levels, so one ``3 x 3`` covariance per robot
serves both.

Everything is an array over robots, and over the robots of several runs:
:class:`KalmanWindBank` is the filter of ``runs`` teams side by side (a Monte Carlo batch),
each run with its own clock, inputs and noise estimate, every operation element by element
over the rows (so a run's estimates are the same, to the bit, in a bank of any size);
:class:`KalmanWindEstimator` is one run's filter, a bank of one run or a member of a larger
bank (:meth:`KalmanWindBank.join`).

The first two samples start it (two-point differencing, a diffuse prior on ``W``): ``L`` and
``V`` as sensed and ``W = (L_1 - L_0)/h - (V_0 + V_1)/2``, with the covariance of their sensor
noise, so that on clean sensors the estimate is the exact one of differencing from the second
sample on, as the paper's form.

The measurement noise is not told: it is estimated online, per robot, from the sensed
samples themselves. Over two equal steps ``h`` with inputs ``U_a`` then ``U_b``, eq. 1 gives
exactly

.. math::

    L_k - 2 L_{k-1} + L_{k-2} = B_s h^2 \\frac{U_a + U_b}{2}, \\qquad
    V_k - 2 V_{k-1} + V_{k-2} = B_s h (U_b - U_a),

so the mean square of what is left of these second differences is ``6 sigma^2`` of white
sensor noise, whatever the (constant) wind and whatever constant acceleration the model misses
(a weak motor). It is averaged over both axes and exponentially over ``noise_window`` seconds
(a running mean over the first samples) and floored at ``position_noise^2`` and
``velocity_noise^2``. On clean sensors the differences vanish, the noise stays at the floors
(1 mm, 1 mm/s by default) and the estimate of ``W`` stays the exact one of differencing,
``(L_k - L_{k-1})/h - (V_k + V_{k-1})/2``, without its low-pass lag; on noisy
sensors the filter weighs the sensed velocity against the sensed positions by the noise it
found. (Covariance matching of the innovations, the textbook alternative, was tried first:
with a model that misses an acceleration it reads the model's error as sensor noise, trusts
the model more, and diverged in the weak-motor test when ``acceleration_noise`` was set ten
times below its default; the second differences do not depend on the filter.)

A sensed velocity more than ``GATE`` (5) standard deviations of its prediction away from it is
a jump, not noise (a robot stopped dead, a collision): for that robot and step the filter adds
the jump's square to the velocity's variance at the start of the step (``P^- += nu_V^2 F e_V
e_V^T F^T``), so the sensed velocity is taken as it is and the position it moved with it,
and the wind estimate is left alone; the noise estimate counts each second difference at most
``GATE`` of its standard deviations.

Observations that arrive late (their time stamp is older) are handled by the time stamps:
the filter steps from the time of its last observation to that of the new one with the inputs
the controller held over each control period in between (:meth:`KalmanWindEstimator.hold`
records them on the controller's own clock, the first observation's time plus one control
period per call). An observation that is not newer than the last (a repeat after a lost one)
changes nothing.

References
----------
J. von Neumann, "Distribution of the ratio of the mean square successive difference to the
variance", Annals of Mathematical Statistics 12(4), 1941 (variance from differences).
R. K. Mehra, "Approaches to adaptive filtering", IEEE Trans. Automatic Control 17(5), 1972
(covariance matching). Y. Bar-Shalom, X. R. Li and T. Kirubarajan, "Estimation with
Applications to Tracking and Navigation", Wiley, 2001 (two-point initialisation).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mtepp.interface import Observation

__all__ = [
    "GATE",
    "KalmanWindBank",
    "KalmanWindConfig",
    "KalmanWindError",
    "KalmanWindEstimator",
]

GATE = 5.0
"""Standard deviations beyond which a sensed velocity is a jump, not noise (module notes)."""


class KalmanWindError(ValueError):
    """A setting or input of the Kalman wind estimate is out of range or inconsistent."""


@dataclass(frozen=True)
class KalmanWindConfig:
    """Settings of :class:`KalmanWindEstimator` (none of them is the sensors' true noise).

    Parameters
    ----------
    wind_drift : float
        m/s per sqrt(s): how fast the filter lets the wind change, the root of the density
        ``q_W`` of its random walk (the RMS change over one second). Larger follows gusts
        faster and passes more sensor noise.
    acceleration_noise : float
        m/s per sqrt(s): the root of the density ``q_a`` of the accelerations the model
        ``dV/dt = B_s U`` does not have (a weaker motor than ``B_s``, drag).
    position_noise, velocity_noise : float
        m and m/s: the floors of the estimated sensor noise standard deviations (the values
        used when ``noise_window`` is 0). The defaults are right for clean sensors.
    noise_window : float
        Seconds, the time constant of the online noise estimate (from the samples' second
        differences); ``0`` keeps the noise at ``position_noise`` and ``velocity_noise``.
    """

    wind_drift: float = 1.0
    acceleration_noise: float = 0.3
    position_noise: float = 1e-3
    velocity_noise: float = 1e-3
    noise_window: float = 2.0

    def __post_init__(self) -> None:
        for name in ("wind_drift", "acceleration_noise", "noise_window"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise KalmanWindError(
                    f"KalmanWindConfig.{name} must be a finite number >= 0; got {value!r}"
                )
        for name, unit in (("position_noise", "m"), ("velocity_noise", "m/s")):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise KalmanWindError(
                    f"KalmanWindConfig.{name} must be a positive number ({unit}; a standard "
                    f"deviation, e.g. 1e-3); got {value!r}"
                )


def _rows(runs: np.ndarray, team_size: int) -> np.ndarray:
    """The rows (robot ``i`` of run ``b`` at ``b n + i``) of the runs ``runs``."""
    return (runs[:, None] * team_size + np.arange(team_size)).ravel()


class KalmanWindBank:
    """The Kalman filter of the module notes for the robots of ``runs`` teams, as arrays.

    Robot ``i`` of run ``b`` is row ``b n + i``. Each run has its own clock (the time of its
    last observation, its first observation's time), its held inputs, its chain of samples for
    the noise estimate, and each robot its own state, covariance and noise; a call updates the
    runs it is given. Every operation is element by element over rows (or over runs), so a
    run's estimates do not depend on the other runs of the bank nor on its size.

    Parameters
    ----------
    input_gain : (runs, n_robots, 2) array
        ``B_s`` per run, robot and axis.
    control_period : float
        Seconds between the controller's calls (the step of :meth:`hold`'s clock).
    config : KalmanWindConfig, optional
    """

    def __init__(
        self,
        input_gain: np.ndarray,
        *,
        control_period: float,
        config: KalmanWindConfig | None = None,
    ) -> None:
        gain = np.asarray(input_gain, dtype=float)
        if gain.ndim != 3 or gain.shape[2] != 2 or not np.all(np.isfinite(gain) & (gain > 0)):
            raise KalmanWindError(
                "input_gain must be a positive (runs, n_robots, 2) array (B_s); got shape "
                f"{gain.shape}"
            )
        if not (np.isfinite(control_period) and control_period > 0):
            raise KalmanWindError(
                f"control_period must be a positive number of seconds; got {control_period!r}"
            )
        self.runs, self.team_size = gain.shape[0], gain.shape[1]
        self.input_gain = gain.reshape(-1, 2)  # (rows, 2)
        self.control_period = float(control_period)
        self.config = config or KalmanWindConfig()
        self._floor = np.array([self.config.position_noise, self.config.velocity_noise]) ** 2
        self._qa, self._qw = self.config.acceleration_noise**2, self.config.wind_drift**2
        self._window = self.config.noise_window
        b, r = self.runs, self.runs * self.team_size
        self._order, self._every = list(range(b)), np.arange(b)
        # per run
        self._started = np.zeros(b, dtype=bool)
        self._pending = np.zeros(b, dtype=bool)  # the next sample starts W (two-point)
        self._time = np.zeros(b)  # the time of the filter's state
        self._origin = np.zeros(b)  # the controller's clock: the first observation
        self._last_step = np.full(b, self.control_period)
        self._samples = np.zeros(b, dtype=np.int64)  # second differences averaged
        self._chain_length = np.zeros(b, dtype=np.int64)  # samples kept for the next one
        self._chain_time = np.zeros((b, 2))  # (older, newer)
        self._ring = np.zeros((b, 4, self.team_size, 2))  # held inputs, one per hold()
        self._ring_start = np.zeros(b, dtype=np.int64)
        self._ring_count = np.zeros(b, dtype=np.int64)
        self._first = np.zeros(b, dtype=np.int64)  # the control period of the oldest input
        # per row
        self._state = np.zeros((r, 2, 3))  # (L, V, W) per axis
        self._cov = np.zeros((6, r))  # P00, P01, P02, P11, P12, P22
        self._variance = np.tile(self._floor, (r, 1))  # R's diagonal
        self._matched = np.zeros((r, 2))  # the averaged noise variances
        self._estimate = np.zeros((r, 2))
        self._jumps = np.zeros(r, dtype=np.int64)
        self._first_sample = np.zeros((r, 2, 2))
        self._chain_sample = np.zeros((2, r, 2, 2))  # (older, newer), (L, V) per axis
        self._chain_input = np.zeros((r, 2))  # the input held before the newer sample

    @classmethod
    def join(cls, estimators: Sequence[KalmanWindEstimator]) -> KalmanWindBank | None:
        """One bank for the runs of ``estimators`` (run ``k`` is ``estimators[k]``), each
        estimator's state moved into it and the estimator made its member; ``None`` when they
        differ in team size, control period or settings.
        """
        estimators = list(estimators)
        if not estimators:
            return None
        first = estimators[0]
        for e in estimators:
            if (
                e.input_gain.shape != first.input_gain.shape
                or e.control_period != first.control_period
                or e.config != first.config
            ):
                return None
        bank = cls(
            np.stack([e.input_gain for e in estimators]),
            control_period=first.control_period,
            config=first.config,
        )
        for k, e in enumerate(estimators):
            bank._copy_run(e._bank, e._run, k)
            e._bank, e._run = bank, k
        return bank

    def _copy_run(self, source: KalmanWindBank, run: int, to: int) -> None:
        n = self.team_size
        for name in (
            "_started", "_pending", "_time", "_origin", "_last_step", "_samples",
            "_chain_length", "_chain_time", "_first",
        ):  # fmt: skip
            getattr(self, name)[to] = getattr(source, name)[run]
        a, b = slice(run * n, (run + 1) * n), slice(to * n, (to + 1) * n)
        for name in (
            "_state", "_variance", "_matched", "_estimate", "_jumps", "_first_sample",
            "_chain_input",
        ):  # fmt: skip
            getattr(self, name)[b] = getattr(source, name)[a]
        self._cov[:, b] = source._cov[:, a]
        self._chain_sample[:, b] = source._chain_sample[:, a]
        count = int(source._ring_count[run])
        depth = source._ring.shape[1]
        held = source._ring[run, (source._ring_start[run] + np.arange(count)) % depth]
        self._grow(count)
        self._ring[to, :count] = held
        self._ring_start[to], self._ring_count[to] = 0, count

    def _grow(self, count: int) -> None:
        """Room for ``count`` held inputs per run (the ring's depth doubled, order kept)."""
        depth = self._ring.shape[1]
        if count <= depth:
            return
        new = max(count, 2 * depth)
        order = (self._ring_start[:, None] + np.arange(depth)) % depth
        ring = np.zeros((self.runs, new, self.team_size, 2))
        ring[:, :depth] = np.take_along_axis(self._ring, order[:, :, None, None], axis=1)
        self._ring, self._ring_start[:] = ring, 0

    # -- per run -------------------------------------------------------------------------
    def reset(self, run: int) -> None:
        """Forget run ``run``'s observations and inputs."""
        n = self.team_size
        rows = slice(run * n, (run + 1) * n)
        self._started[run] = self._pending[run] = False
        self._last_step[run] = self.control_period
        self._samples[run] = self._chain_length[run] = 0
        self._ring_start[run] = self._ring_count[run] = self._first[run] = 0
        self._variance[rows] = self._floor
        self._matched[rows] = 0.0
        self._jumps[rows] = 0

    def started(self, run: int) -> bool:
        """Whether run ``run`` has had an observation."""
        return bool(self._started[run])

    def hold(self, run: int, inputs: np.ndarray) -> None:
        """Record run ``run``'s input ``(n_robots, 2)`` from now until its next call."""
        if np.shape(inputs) != (self.team_size, 2):
            raise KalmanWindError(
                f"KalmanWindBank.hold: inputs must have shape ({self.team_size}, 2); got "
                f"{np.shape(inputs)}"
            )
        count = int(self._ring_count[run])
        if count == self._ring.shape[1]:
            self._grow(count + 1)
        depth = self._ring.shape[1]
        self._ring[run, (self._ring_start[run] + count) % depth] = inputs
        self._ring_count[run] = count + 1

    def update(
        self,
        runs: Sequence[int] | np.ndarray,
        times: Sequence[float] | np.ndarray,
        positions: np.ndarray,
        velocities: np.ndarray,
    ) -> np.ndarray:
        """Fold in one observation of each run of ``runs``; return their ``W_hat``.

        Parameters
        ----------
        runs : (m,) ints
            Distinct runs of the bank.
        times : (m,) floats
            Each observation's time stamp.
        positions, velocities : (m n_robots, 2) arrays
            The sensed ``L`` and ``V``, the runs' rows in the order of ``runs``.

        Returns
        -------
        (m n_robots, 2) array
            ``W_hat`` of those rows (a new array).
        """
        n = self.team_size
        shape = (len(runs) * n, 2)
        if np.shape(positions) != shape or np.shape(velocities) != shape or len(times) != len(runs):
            raise KalmanWindError(
                f"KalmanWindBank.update: positions and velocities must have shape {shape} and "
                f"times {len(runs)} entries for {len(runs)} runs of {n} robots; got "
                f"{np.shape(positions)}, {np.shape(velocities)} and {len(times)}"
            )
        every = len(runs) == self.runs and list(runs) == self._order
        runs = self._every if every else np.asarray(runs, dtype=np.intp)
        sel = slice(None) if every else runs
        times = np.asarray(times, dtype=float)
        measured = np.stack([positions, velocities], axis=-1)  # (rows, axes, 2)
        started = self._started[sel].copy()  # (a view for every run; _start changes it)
        if not started.all():
            fresh = ~started
            self._start(runs[fresh], times[fresh], measured[np.repeat(fresh, n)])
        go = started & (times > self._time[sel])  # an older or repeated one changes nothing
        if go.all():
            self._advance(runs, sel, times, measured)
        elif go.any():
            part = runs[go]
            self._advance(part, part, times[go], measured[np.repeat(go, n)])
        return self._estimate.copy() if every else self._estimate[_rows(runs, n)]

    def filtered(self, runs: Sequence[int] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The filtered positions ``L`` and velocities ``V`` of the runs ``runs`` (each started),
        ``(m n_robots, 2)`` each, new arrays (:attr:`KalmanWindEstimator.positions` and
        ``.velocities`` of each run, side by side).
        """
        n = self.team_size
        every = len(runs) == self.runs and list(runs) == self._order
        state = self._state if every else self._state[_rows(np.asarray(runs, dtype=np.intp), n)]
        return state[..., 0].copy(), state[..., 1].copy()

    # -- internals ------------------------------------------------------------------------
    def _start(self, runs: np.ndarray, times: np.ndarray, measured: np.ndarray) -> None:
        rows = _rows(runs, self.team_size)
        self._state[rows, :, :2] = measured
        self._state[rows, :, 2] = 0.0
        self._cov[:, rows] = 0.0
        self._cov[0, rows] = self._variance[rows, 0]
        self._cov[3, rows] = self._variance[rows, 1]
        # W is unknown until the second sample starts it (_two_point), which sets P anew
        self._estimate[rows] = 0.0
        self._time[runs] = self._origin[runs] = times
        self._ring_start[runs] = self._ring_count[runs] = self._first[runs] = 0
        self._first_sample[rows] = measured
        self._chain_sample[1, rows] = measured
        self._chain_time[runs, 1] = times
        self._chain_length[runs] = 1
        self._started[runs] = self._pending[runs] = True

    def _advance(
        self, runs: np.ndarray, sel: slice | np.ndarray, t: np.ndarray, measured: np.ndarray
    ) -> None:
        """The prediction to ``t``, the noise estimate and the update of the runs ``runs``
        (each started, ``t`` later than its filter's time; ``sel`` selects them in the
        per-run arrays: ``runs`` or, for every run in order, all).
        """
        n = self.team_size
        rows = slice(None) if isinstance(sel, slice) else _rows(runs, n)
        h = t - self._time[sel]
        self._last_step[sel] = h
        held, single = self._predict(runs, sel, rows, t)
        if self.config.noise_window > 0:
            self._estimate_noise(runs, sel, rows, t, h, measured, held, single)
        pending = self._pending[sel].copy()  # (_two_point changes it)
        if not pending.any():
            self._correct(sel, rows, measured)
        else:
            starting = np.repeat(pending, n)
            self._two_point(runs[pending], h[pending], measured[starting])
            if not pending.all():
                rest = runs[~pending]
                self._correct(rest, _rows(rest, n), measured[~starting])
        self._estimate[rows] = self._state[rows, :, 2]

    def _held(
        self, runs: np.ndarray, sel: slice | np.ndarray, origin: np.ndarray, now: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The index of the control period that contains each ``now`` and its input
        ``(rows, 2)`` (zero before the first :meth:`hold`).
        """
        index = np.floor((now - origin) / self.control_period + 1e-6).astype(np.int64)
        count = self._ring_count[sel]
        held = np.minimum(np.maximum(index - self._first[sel], 0), np.maximum(count - 1, 0))
        inputs = self._ring[runs, (self._ring_start[sel] + held) % self._ring.shape[1]]
        if not count.all():
            inputs[count == 0] = 0.0
        return index, inputs.reshape(-1, 2)

    def _predict(
        self, runs: np.ndarray, sel: slice | np.ndarray, rows: slice | np.ndarray, t: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Step the states and covariances of ``runs`` to ``t`` (inputs held); returns the
        input held over the step ``(rows, 2)`` and whether it was one input, ``(m,)``.
        """
        if len(runs) == 1:
            return self._predict_one(int(runs[0]), rows, float(t[0]))
        n, period = self.team_size, self.control_period
        eps = 1e-9 * period
        origin = self._origin[sel]
        now = self._time[sel]
        limit = t - eps
        active = now < limit
        x, P = self._state[rows], self._cov[:, rows]  # views for every run, else copies
        gain = self.input_gain[rows]
        first = used = None
        while active.any():
            index, u = self._held(runs, sel, origin, now)
            end = np.minimum(t, origin + (index + 1) * period)
            redo = end <= now + eps  # rounding at a period's boundary
            if redo.any():
                end = np.where(redo, np.minimum(t, now + period), end)
            if active.all():
                self._step(x, P, np.repeat(end - now, n), gain * u)
            else:
                on = np.repeat(active, n)
                xs, Ps = x[on], P[:, on]
                self._step(xs, Ps, np.repeat((end - now)[active], n), gain[on] * u[on])
                x[on], P[:, on] = xs, Ps
            if first is None:
                first, used = u, active.astype(np.int64)
            else:  # the runs whose first step this is (a run that was at t already)
                new = np.repeat(active & (used == 0), n)
                first[new] = u[new]
                used += active
            now = np.where(active, end, now)
            active = now < limit
        if not isinstance(rows, slice):
            self._state[rows], self._cov[:, rows] = x, P
        self._time[sel] = t
        index = np.floor((t - origin) / period + 1e-6).astype(np.int64)
        count = self._ring_count[sel]
        drop = np.minimum(np.maximum(index - self._first[sel], 0), np.maximum(count - 1, 0))
        if drop.any():  # the inputs of periods before the filter's time are not needed again
            self._ring_start[sel] = (self._ring_start[sel] + drop) % self._ring.shape[1]
            self._ring_count[sel] = count - drop
            self._first[sel] += drop
        if first is None:
            return np.zeros((len(runs) * n, 2)), np.zeros(len(runs), dtype=bool)
        return first, used == 1

    def _predict_one(
        self, run: int, rows: slice | np.ndarray, t: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_predict` of one run, its clock in Python floats (the same IEEE operations,
        so the same steps and inputs; the states and covariances stepped by :meth:`_step`
        as for many runs).
        """
        n, period = self.team_size, self.control_period
        eps = 1e-9 * period
        origin, now = float(self._origin[run]), float(self._time[run])
        start, count, first = (
            int(v[run]) for v in (self._ring_start, self._ring_count, self._first)
        )
        depth = self._ring.shape[1]
        x, P = self._state[rows], self._cov[:, rows]
        gain = self.input_gain[rows]
        held = None
        steps = 0
        while now < t - eps:
            index = math.floor((now - origin) / period + 1e-6)
            if count:
                k = min(max(index - first, 0), count - 1)
                u = self._ring[run, (start + k) % depth]
            else:
                u = np.zeros((n, 2))
            end = min(t, origin + (index + 1) * period)
            if end <= now + eps:  # rounding at a period's boundary
                end = min(t, now + period)
            self._step(x, P, np.full(n, end - now), gain * u)
            held = u if held is None else held
            steps += 1
            now = end
        if not isinstance(rows, slice):
            self._state[rows], self._cov[:, rows] = x, P
        self._time[run] = t
        index = math.floor((t - origin) / period + 1e-6)
        drop = min(max(index - first, 0), max(count - 1, 0))
        if drop:  # the inputs of periods before the filter's time are not needed again
            self._ring_start[run] = (start + drop) % depth
            self._ring_count[run] = count - drop
            self._first[run] = first + drop
        if held is None:
            return np.zeros((n, 2)), np.zeros(1, dtype=bool)
        return held.copy(), np.array([steps == 1])

    def _step(self, x: np.ndarray, P: np.ndarray, h: np.ndarray, acc: np.ndarray) -> None:
        """One step ``h`` ``(rows,)`` of eq. 1 with the accelerations ``acc`` ``(rows, 2)``
        held, in place: ``x = F x + G U``, ``P = F P F^T + Q`` (module notes).
        """
        hh = h[:, None]
        x[..., 0] += hh * (x[..., 1] + x[..., 2]) + 0.5 * hh * hh * acc
        x[..., 1] += hh * acc
        qa, qw = self._qa, self._qw
        a, b, c, d, e, f = P
        h2 = h * h
        along = b + h * (d + e)  # (F P)_01 = P01 + h (P11 + P12)
        across = c + h * (e + f)  # (F P)_02
        P[0] = a + h * (b + c) + h * (along + across) + (qa + qw) * (h2 * h) / 3
        P[1] = along + qa * h2 / 2
        P[2] = across + qw * h2 / 2
        P[3] = d + qa * h
        P[5] = f + qw * h

    def _estimate_noise(
        self,
        runs: np.ndarray,
        sel: slice | np.ndarray,
        rows: slice | np.ndarray,
        t: np.ndarray,
        h: np.ndarray,
        measured: np.ndarray,
        held: np.ndarray,
        single: np.ndarray,
    ) -> None:
        """The sensors' noise from the input-corrected second differences of the samples.

        Over two equal steps ``h`` with inputs ``U_a`` then ``U_b`` eq. 1 gives exactly
        ``L_k - 2 L_{k-1} + L_{k-2} = B_s h^2 (U_a + U_b) / 2`` and
        ``V_k - 2 V_{k-1} + V_{k-2} = B_s h (U_b - U_a)``; white sensor noise adds ``6 sigma^2``
        to their mean squares, a constant wind and a constant missing acceleration nothing.
        A run whose step held several inputs (a lost observation) starts its chain again.
        """
        n, period = self.team_size, self.control_period
        length = self._chain_length[sel]
        older, newer = self._chain_time[sel, 0], self._chain_time[sel, 1]
        chain, inputs = self._chain_sample, self._chain_input
        ready = single & (length >= 2)
        if ready.any():
            ready &= ~(np.abs((t - newer) - (newer - older)) > 1e-6 * h)
        if ready.any():
            if ready.all():
                sub, y, ub, hh, done = rows, measured, held, h, sel
            else:
                on = np.repeat(ready, n)
                sub = np.arange(len(runs) * n)[on] if isinstance(rows, slice) else rows[on]
                y, ub, hh, done = measured[on], held[on], h[ready], runs[ready]
            hh = np.repeat(hh, n)[:, None]
            ua = inputs[sub]
            gain = self.input_gain[sub]
            second = y - 2 * chain[1, sub] + chain[0, sub]  # (rows, axes, 2)
            second[..., 0] -= gain * hh * hh * (ua + ub) / 2
            second[..., 1] -= gain * hh * (ub - ua)
            self._samples[done] += 1
            blend = np.maximum(1.0 / self._samples[done], period / (self._window + period))
            squares = second * second
            mean = (squares[:, 0] + squares[:, 1]) / 2  # over the axes
            # winsorised at GATE standard deviations of the noise in use: a jump (a robot
            # stopped dead) is not noise, while a noisier sensor still raises the estimate
            # geometrically
            sample = np.minimum(mean / 6, GATE**2 * self._variance[sub])
            matched = self._matched[sub]
            matched += np.repeat(blend, n)[:, None] * (sample - matched)
            if not isinstance(sub, slice):
                self._matched[sub] = matched
            self._variance[sub] = np.maximum(matched, self._floor)
        # the chain: the newer sample becomes the older, this one the newer
        chain[0, rows] = chain[1, rows]
        chain[1, rows] = measured
        inputs[rows] = held
        self._chain_time[sel, 0] = newer
        self._chain_time[sel, 1] = t
        self._chain_length[sel] = np.where(single, np.minimum(length + 1, 2), 1)

    def _two_point(self, runs: np.ndarray, h: np.ndarray, measured: np.ndarray) -> None:
        """The state from the first two samples (two-point differencing, a diffuse prior on
        ``W``): ``W = (L_1 - L_0) / h - (V_0 + V_1) / 2``, exact for a constant wind and a
        held input, with the covariance of its sensor noise.
        """
        n = self.team_size
        rows = _rows(runs, n)
        first = self._first_sample[rows]
        hh = np.repeat(h, n)
        wind = (measured[..., 0] - first[..., 0]) / hh[:, None] - 0.5 * (
            measured[..., 1] + first[..., 1]
        )
        self._state[rows] = np.concatenate([measured, wind[..., None]], axis=-1)
        var_l, var_v = self._variance[rows, 0], self._variance[rows, 1]
        P = np.zeros((6, len(rows)))
        P[0], P[3] = var_l, var_v
        P[5] = 2 * var_l / hh**2 + var_v / 2 + self.config.wind_drift**2 * hh / 3
        P[2] = var_l / hh
        P[4] = -var_v / 2
        self._cov[:, rows] = P
        self._pending[runs] = False

    def _correct(
        self, sel: slice | np.ndarray, rows: slice | np.ndarray, measured: np.ndarray
    ) -> None:
        """The measurement update with ``y = (L, V)`` per robot and axis (module notes)."""
        x = self._state[rows]  # a view for every run, else a copy
        P = self._cov[:, rows]
        var_l, var_v = self._variance[rows, 0], self._variance[rows, 1]
        innovation = measured - x[..., :2]  # (rows, axes, 2)
        nu_l, nu_v = innovation[..., 0], innovation[..., 1]  # (rows, axes)
        jump = (nu_v * nu_v).max(axis=1)  # the velocity's, worst axis
        jumped = jump > GATE**2 * (P[3] + var_v)
        if jumped.any():  # a velocity jump at the start of the step, moving L with it
            if isinstance(rows, slice):
                P = P.copy()
            h = np.repeat(self._last_step[sel], self.team_size)[jumped]
            big = jump[jumped]
            P[0, jumped] += big * (h * h)
            P[1, jumped] += big * h
            P[3, jumped] += big
            self._jumps[rows] += jumped
        a, b, c, d, e, f = P
        s_l, s_v = a + var_l, d + var_v  # S = P_HH + R
        det = s_l * s_v - b * b
        k_ll = (a * s_v - b * b) / det  # K = P H^T S^-1, row L
        k_lv = b * var_l / det
        k_vl = b * var_v / det  # row V
        k_vv = (d * s_l - b * b) / det
        k_wl = (c * s_v - e * b) / det  # row W
        k_wv = (e * s_l - c * b) / det
        x[..., 0] += k_ll[:, None] * nu_l + k_lv[:, None] * nu_v
        x[..., 1] += k_vl[:, None] * nu_l + k_vv[:, None] * nu_v
        x[..., 2] += k_wl[:, None] * nu_l + k_wv[:, None] * nu_v
        if not isinstance(rows, slice):
            self._state[rows] = x
        # the posterior (I - K H) P: P_HH = K_H R, P_WH = K_W R, P_WW = P_WW - K_W P_HW
        self._cov[:, rows] = (
            k_ll * var_l,
            k_lv * var_v,
            k_wl * var_l,
            k_vv * var_v,
            k_wv * var_v,
            f - (k_wl * c + k_wv * e),
        )


class KalmanWindEstimator:
    """Each robot's medium velocity ``W`` from sensed ``L``, ``V`` and its own inputs (eq. 1).

    The model and the noise estimate are in the module notes. Implements the interface of
    :class:`mtepp.estimation.wind.WindEstimator` (``update``, ``hold``, ``reset``,
    ``estimate``). One run's filter: a :class:`KalmanWindBank` of one run, or one run of a
    larger bank after :meth:`KalmanWindBank.join` (its estimates are the same either way).

    Parameters
    ----------
    input_gain : (n_robots, 2) array
        ``B_s`` per robot and axis.
    control_period : float
        Seconds between the controller's calls (the step of :meth:`hold`'s clock).
    config : KalmanWindConfig, optional

    Attributes
    ----------
    estimate : (n_robots, 2) array or None
        ``W_hat``, m/s (``None`` before the first observation, zero after it).
    state : (n_robots, 2, 3) array or None
        ``(L, V, W)`` per robot and axis.
    covariance : (n_robots, 3, 3) array or None
        The filter's error covariance of ``(L, V, W)``, shared by both axes.
    positions, velocities : (n_robots, 2) array or None
        The filtered ``L`` and ``V`` at the time of the last observation folded in (``None``
        before the first): the sensed ones at the first sample, after that the filter's
        estimate (on clean sensors the sensed ones to the noise floors' precision).
    noise : (n_robots, 2) array
        The sensor noise standard deviations in use, ``(sigma_L, sigma_V)`` per robot.
    jumps : (n_robots,) int array
        Observations whose sensed velocity was a jump (module notes).

    Each attribute is a copy: changing it does not change the filter.
    """

    def __init__(
        self,
        input_gain: np.ndarray,
        *,
        control_period: float,
        config: KalmanWindConfig | None = None,
    ) -> None:
        gain = np.asarray(input_gain, dtype=float)
        if gain.ndim != 2 or gain.shape[1] != 2 or not np.all(np.isfinite(gain) & (gain > 0)):
            raise KalmanWindError(
                f"input_gain must be a positive (n_robots, 2) array (B_s); got shape {gain.shape}"
            )
        self.input_gain = gain
        self._bank = KalmanWindBank(gain[None], control_period=control_period, config=config)
        self._run = 0
        self.control_period = self._bank.control_period
        self.config = self._bank.config

    def reset(self) -> None:
        """Forget all observations and inputs."""
        self._bank.reset(self._run)

    def _rows(self) -> slice:
        n = len(self.input_gain)
        return slice(self._run * n, (self._run + 1) * n)

    @property
    def estimate(self) -> np.ndarray | None:
        """``W_hat`` per robot, m/s, ``(n_robots, 2)`` (``None`` before the first update)."""
        if not self._bank.started(self._run):
            return None
        return self._bank._estimate[self._rows()].copy()

    @property
    def state(self) -> np.ndarray | None:
        """``(L, V, W)`` per robot and axis, ``(n_robots, 2, 3)``."""
        if not self._bank.started(self._run):
            return None
        return self._bank._state[self._rows()].copy()

    @property
    def covariance(self) -> np.ndarray | None:
        """The error covariance of ``(L, V, W)`` per robot, ``(n_robots, 3, 3)``."""
        if not self._bank.started(self._run):
            return None
        a, b, c, d, e, f = self._bank._cov[:, self._rows()]
        return np.stack(
            [np.stack([a, b, c], -1), np.stack([b, d, e], -1), np.stack([c, e, f], -1)], 1
        )

    @property
    def noise(self) -> np.ndarray:
        """``(sigma_L, sigma_V)`` per robot, ``(n_robots, 2)``."""
        return np.sqrt(self._bank._variance[self._rows()])

    @property
    def jumps(self) -> np.ndarray:
        """Observations whose sensed velocity was a jump, per robot, ``(n_robots,)``."""
        return self._bank._jumps[self._rows()].copy()

    @property
    def positions(self) -> np.ndarray | None:
        """Filtered positions ``L``, m, ``(n_robots, 2)`` (``None`` before the first update)."""
        if not self._bank.started(self._run):
            return None
        return self._bank._state[self._rows(), :, 0].copy()

    @property
    def velocities(self) -> np.ndarray | None:
        """Filtered own velocities ``V``, m/s, ``(n_robots, 2)`` (``None`` before the first
        update).
        """
        if not self._bank.started(self._run):
            return None
        return self._bank._state[self._rows(), :, 1].copy()

    def hold(self, inputs: np.ndarray) -> None:
        """Record the input the controller applies from now until its next call.

        Parameters
        ----------
        inputs : (n_robots, 2) array
            ``U``, as applied (after any saturation); call once per control period, after
            :meth:`update`.
        """
        inputs = np.asarray(inputs, dtype=float)
        if inputs.shape != self.input_gain.shape:
            raise KalmanWindError(
                f"inputs must have shape {self.input_gain.shape}; got {inputs.shape}"
            )
        self._bank.hold(self._run, inputs)

    def update(self, observation: Observation) -> np.ndarray:
        """Fold in one observation; return ``W_hat``, ``(n_robots, 2)``.

        Parameters
        ----------
        observation : Observation
            Its time stamp, sensed positions and velocities are used.
        """
        positions = np.asarray(observation.positions, dtype=float)
        velocities = np.asarray(observation.velocities, dtype=float)
        if positions.shape != self.input_gain.shape or velocities.shape != positions.shape:
            raise KalmanWindError(
                f"positions and velocities must have shape {self.input_gain.shape}; got "
                f"{positions.shape} and {velocities.shape}"
            )
        return self._bank.update([self._run], [float(observation.time)], positions, velocities)

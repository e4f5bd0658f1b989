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
``H = (I_2, 0)`` (Joseph form). The two axes share ``F``, ``Q``, ``H`` and the noise levels, so
one ``3 x 3`` covariance per robot serves both; everything is an array over robots.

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

from dataclasses import dataclass

import numpy as np

from mtepp.interface import Observation

__all__ = ["GATE", "KalmanWindConfig", "KalmanWindError", "KalmanWindEstimator"]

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


def _transition(h: float) -> np.ndarray:
    return np.array([[1.0, h, h], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])


def _process_noise(h: float, config: KalmanWindConfig) -> np.ndarray:
    qa, qw = config.acceleration_noise**2, config.wind_drift**2
    return np.array(
        [
            [(qa + qw) * h**3 / 3, qa * h**2 / 2, qw * h**2 / 2],
            [qa * h**2 / 2, qa * h, 0.0],
            [qw * h**2 / 2, 0.0, qw * h],
        ]
    )


class KalmanWindEstimator:
    """Each robot's medium velocity ``W`` from sensed ``L``, ``V`` and its own inputs (eq. 1).

    The model and the noise estimate are in the module notes. Implements the interface of
    :class:`mtepp.estimation.wind.WindEstimator` (``update``, ``hold``, ``reset``,
    ``estimate``).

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
        if not (np.isfinite(control_period) and control_period > 0):
            raise KalmanWindError(
                f"control_period must be a positive number of seconds; got {control_period!r}"
            )
        self.input_gain = gain
        self.control_period = float(control_period)
        self.config = config or KalmanWindConfig()
        self._floor = np.array([self.config.position_noise, self.config.velocity_noise]) ** 2
        self.reset()

    def reset(self) -> None:
        """Forget all observations and inputs."""
        n = len(self.input_gain)
        self.estimate: np.ndarray | None = None
        self.state: np.ndarray | None = None
        self.covariance: np.ndarray | None = None
        self._variance = np.tile(self._floor, (n, 1))  # (n, 2): R's diagonal
        self._matched = np.zeros((n, 2))  # the averaged noise variances, (sigma_L^2, sigma_V^2)
        self._chain: list[tuple[float, np.ndarray, np.ndarray | None]] = []  # the last samples
        self._start_pending = False  # the second sample starts W (two-point differencing)
        self._samples = 0
        self._last_step = self.control_period
        self.jumps = np.zeros(n, dtype=int)
        self._time: float | None = None  # the time of the filter's state
        self._origin: float | None = None  # the controller's clock: the first observation
        self._inputs: list[np.ndarray] = []  # held inputs, one per call of hold()
        self._first = 0  # the control period of self._inputs[0]

    @property
    def noise(self) -> np.ndarray:
        """``(sigma_L, sigma_V)`` per robot, ``(n_robots, 2)``."""
        return np.sqrt(self._variance)

    @property
    def positions(self) -> np.ndarray | None:
        """Filtered positions ``L``, m, ``(n_robots, 2)`` (``None`` before the first update)."""
        return None if self.state is None else self.state[..., 0].copy()

    @property
    def velocities(self) -> np.ndarray | None:
        """Filtered own velocities ``V``, m/s, ``(n_robots, 2)`` (``None`` before the first
        update).
        """
        return None if self.state is None else self.state[..., 1].copy()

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
        self._inputs.append(inputs.copy())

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
        t = float(observation.time)
        measured = np.stack([positions, velocities], axis=-1)  # (n, axes, 2)
        if self.state is None:
            self._start(t, measured)
            return self.estimate
        if t <= self._time:
            return self.estimate
        h = t - self._time
        self._last_step = h
        first = self._chain[0][1] if self._start_pending else None
        held = self._predict(t)
        self._estimate_noise(t, h, measured, held)
        if first is not None:
            self._two_point(h, first, measured)
        else:
            self._correct(measured)
        self.estimate = self.state[..., 2].copy()
        return self.estimate

    # -- internals ------------------------------------------------------------------------
    def _start(self, t: float, measured: np.ndarray) -> None:
        n = len(measured)
        self.state = np.concatenate([measured, np.zeros((n, 2, 1))], axis=-1)
        self.covariance = np.zeros((n, 3, 3))
        self.covariance[:, 0, 0] = self._variance[:, 0]
        self.covariance[:, 1, 1] = self._variance[:, 1]
        # W is unknown until the second sample starts it (_two_point), which sets P anew
        self.estimate = np.zeros((n, 2))
        self._time = self._origin = t
        self._inputs, self._first = [], 0
        self._chain = [(t, measured, None)]
        self._start_pending = True

    def _two_point(self, h: float, first: np.ndarray, measured: np.ndarray) -> None:
        """The state from the first two samples (two-point differencing, a diffuse prior on
        ``W``): ``W = (L_1 - L_0) / h - (V_0 + V_1) / 2``, exact for a constant wind and a
        held input, with the covariance of its sensor noise.
        """
        n = len(measured)
        wind = (measured[..., 0] - first[..., 0]) / h - 0.5 * (measured[..., 1] + first[..., 1])
        self.state = np.concatenate([measured, wind[..., None]], axis=-1)
        var_l, var_v = self._variance[:, 0], self._variance[:, 1]
        P = np.zeros((n, 3, 3))
        P[:, 0, 0], P[:, 1, 1] = var_l, var_v
        P[:, 2, 2] = 2 * var_l / h**2 + var_v / 2 + self.config.wind_drift**2 * h / 3
        P[:, 0, 2] = P[:, 2, 0] = var_l / h
        P[:, 1, 2] = P[:, 2, 1] = -var_v / 2
        self.covariance = P
        self._start_pending = False

    def _held(self, t: float) -> tuple[int, np.ndarray]:
        """The index of the control period that contains ``t`` and its input."""
        index = int(np.floor((t - self._origin) / self.control_period + 1e-6))
        if not self._inputs:
            return index, np.zeros_like(self.input_gain)
        held = min(max(index - self._first, 0), len(self._inputs) - 1)
        return index, self._inputs[held]

    def _predict(self, t: float) -> np.ndarray | None:
        """Step the state and covariance from the filter's time to ``t`` (inputs held).

        Returns the input held over the step when it was one input, else ``None``.
        """
        x, P = self.state, self.covariance
        now = self._time
        used = []
        while now < t - 1e-9 * self.control_period:
            index, u = self._held(now)
            end = min(t, self._origin + (index + 1) * self.control_period)
            if end <= now + 1e-9 * self.control_period:  # rounding at a period's boundary
                end = min(t, now + self.control_period)
            h = end - now
            F = _transition(h)
            acc = self.input_gain * u
            x = x.copy()
            x[..., 0] += h * (x[..., 1] + x[..., 2]) + 0.5 * h * h * acc
            x[..., 1] += h * acc
            P = F @ P @ F.T + _process_noise(h, self.config)
            used.append(u)
            now = end
        self.state, self.covariance, self._time = x, P, t
        index, _ = self._held(t)
        drop = min(max(index - self._first, 0), max(len(self._inputs) - 1, 0))
        if drop:  # the inputs of periods before the filter's time are not needed again
            del self._inputs[:drop]
            self._first += drop
        return used[0] if len(used) == 1 else None

    def _estimate_noise(
        self, t: float, h: float, measured: np.ndarray, held: np.ndarray | None
    ) -> None:
        """The sensors' noise from the input-corrected second differences of the samples.

        Over two equal steps ``h`` with inputs ``U_a`` then ``U_b`` eq. 1 gives exactly
        ``L_k - 2 L_{k-1} + L_{k-2} = B_s h^2 (U_a + U_b) / 2`` and
        ``V_k - 2 V_{k-1} + V_{k-2} = B_s h (U_b - U_a)``; white sensor noise adds ``6 sigma^2``
        to their mean squares, a constant wind and a constant missing acceleration nothing.
        """
        window = self.config.noise_window
        if window <= 0:
            return
        chain = self._chain
        if held is None:  # several inputs (a lost observation): start the differences again
            self._chain = [(t, measured, None)]
            return
        chain.append((t, measured, held))
        if len(chain) < 3:
            return
        del chain[:-3]
        (t0, y0, _), (t1, y1, ua), (t2, y2, ub) = chain
        if abs((t2 - t1) - (t1 - t0)) > 1e-6 * h:
            return
        gain = self.input_gain
        second = y2 - 2 * y1 + y0  # (n, axes, 2)
        second[..., 0] -= gain * h * h * (ua + ub) / 2
        second[..., 1] -= gain * h * (ub - ua)
        self._samples += 1
        blend = max(1.0 / self._samples, self.control_period / (window + self.control_period))
        # winsorised at GATE standard deviations of the noise in use: a jump (a robot stopped
        # dead) is not noise, while a noisier sensor still raises the estimate geometrically
        sample = np.minimum(np.mean(second**2, axis=1) / 6, GATE**2 * self._variance)
        self._matched += blend * (sample - self._matched)
        self._variance = np.maximum(self._matched, self._floor)

    def _correct(self, measured: np.ndarray) -> None:
        """The measurement update with ``y = (L, V)`` per robot and axis, ``(n, 2, 2)``."""
        x, P = self.state, self.covariance
        innovation = measured - x[..., :2]  # (n, axes, 2)
        jump = np.max(innovation[..., 1] ** 2, axis=1)  # (n,): the velocity's, worst axis
        jumped = jump > GATE**2 * (P[:, 1, 1] + self._variance[:, 1])
        if np.any(jumped):  # a velocity jump at the start of the step, moving L with it
            h = self._last_step
            P = P.copy()
            P[jumped] += jump[jumped, None, None] * np.array(
                [[h * h, h, 0.0], [h, 1.0, 0.0], [0.0, 0.0, 0.0]]
            )
        self.jumps += jumped
        R = np.zeros((len(x), 2, 2))
        R[:, 0, 0], R[:, 1, 1] = self._variance[:, 0], self._variance[:, 1]
        S = P[:, :2, :2] + R
        gain = np.linalg.solve(S, P[:, :2, :]).transpose(0, 2, 1)  # K = P H^T S^-1, (n, 3, 2)
        self.state = x + np.einsum("nij,naj->nai", gain, innovation)
        keep = np.eye(3)[None] - np.concatenate([gain, np.zeros((len(x), 3, 1))], axis=2)
        self.covariance = keep @ P @ keep.transpose(0, 2, 1) + gain @ R @ gain.transpose(0, 2, 1)

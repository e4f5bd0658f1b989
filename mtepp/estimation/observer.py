"""A disturbance observer: the unmodelled acceleration of each robot from what it senses.

The learner's model of a robot is the wind-free double integrator of the ground frame,
``de/dt = g, dg/dt = B_s U`` (eq. 1 after :class:`mtepp.pd.WindEstimator`). A world can add
an acceleration the model does not have, ``dg/dt = B_s U + d`` (the harness's ``force``
coupling: a drag ``d = drag_rate (W - dL/dt)``, state dependent). Between two observations
``dt`` apart with the input ``U_{k-1}`` held, the sensed velocities give the average of ``d``
over the period exactly,

.. math::

    \\hat d_k^{raw} = \\frac{V_k - V_{k-1}}{dt} - B_s U_{k-1},

and a first-order low-pass with time constant ``time_constant`` gives :math:`\\hat d`. The
controller cancels it in the input, ``U = phi_{U_M}(U_policy - \\hat d / B_s)``, so that the
robot again behaves as the double integrator its value was learned for.

What the velocity sensor reads does not matter as long as ``dV/dt`` is the model's
``dg/dt`` up to ``d``: in the ``current`` coupling ``V`` is the own velocity and
``dV/dt = B_s U`` exactly (so ``\\hat d = 0`` up to rounding); in ``force`` the sensor reads the
velocity over ground. The wind is never read. Which input the learner records, and the
measured effect, are in ``docs/observer.md``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mtepp.geometry import row_norms

__all__ = ["DisturbanceObserver", "DisturbanceObserverConfig", "DisturbanceObserverError"]


class DisturbanceObserverError(ValueError):
    """A disturbance-observer setting or input is out of range or inconsistent."""


@dataclass(frozen=True)
class DisturbanceObserverConfig:
    """Settings of :class:`DisturbanceObserver`.

    Parameters
    ----------
    time_constant : float
        Seconds, the first-order low-pass on the raw estimate (``0``: no filtering).
    max_acceleration : float
        m/s^2, the estimate is clipped per axis to ``[-max_acceleration, max_acceleration]``
        (a guard against a sensor glitch; ``inf`` disables it).
    """

    time_constant: float = 0.2
    max_acceleration: float = np.inf

    def __post_init__(self) -> None:
        if not (np.isfinite(self.time_constant) and self.time_constant >= 0):
            raise DisturbanceObserverError(
                f"DisturbanceObserverConfig.time_constant must be a number >= 0 (seconds); got "
                f"{self.time_constant}"
            )
        if not (self.max_acceleration > 0):
            raise DisturbanceObserverError(
                f"DisturbanceObserverConfig.max_acceleration must be positive (m/s^2, inf for "
                f"no clip); got {self.max_acceleration}"
            )


class DisturbanceObserver:
    """Estimates each robot's unmodelled acceleration ``d`` in ``dV/dt = B_s U + d``.

    Parameters
    ----------
    input_gain : (n_robots, 2) array
        ``B_s`` per robot and axis (:attr:`mtepp.problem.TeamProblem.input_gain`).
    config : DisturbanceObserverConfig, optional

    Attributes
    ----------
    estimate : (n_robots, 2) array
        :math:`\\hat d`, m/s^2 (zero before two observations).
    last_sample : (n_robots, 2) array or None
        The raw estimate of the period that just ended (``None`` before two observations).
    samples : int
        Raw samples folded in so far.
    mean_abs : float
        Mean over the samples and robots of ``|\\hat d_i|`` (Euclidean norm), m/s^2.
    """

    def __init__(
        self, input_gain: np.ndarray, *, config: DisturbanceObserverConfig | None = None
    ) -> None:
        gain = np.asarray(input_gain, dtype=float)
        if gain.ndim != 2 or gain.shape[1] != 2 or not np.all(gain > 0):
            raise DisturbanceObserverError(
                f"input_gain must be a positive (n_robots, 2) array; got shape {gain.shape}"
            )
        self.input_gain = gain
        self.config = config or DisturbanceObserverConfig()
        self.reset()

    def reset(self) -> None:
        """Forget all samples."""
        self.estimate = np.zeros_like(self.input_gain)
        self.last_sample: np.ndarray | None = None
        self.samples = 0
        self._sum_abs = 0.0
        self._last: tuple[float, np.ndarray] | None = None

    @property
    def mean_abs(self) -> float:
        """Mean over the samples and robots of the estimate's norm, m/s^2."""
        return self._sum_abs / self.samples if self.samples else 0.0

    def update(self, time: float, velocities: np.ndarray, applied: np.ndarray | None) -> np.ndarray:
        """Fold in one observation; return :math:`\\hat d`, ``(n_robots, 2)``.

        Parameters
        ----------
        time : float
            Seconds.
        velocities : (n_robots, 2) array
            The sensed velocities ``V_k``.
        applied : (n_robots, 2) array or None
            The input held since the previous observation (after any saturation: what the
            world applied); ``None`` at the first observation.
        """
        velocities = np.asarray(velocities, dtype=float)
        if velocities.shape != self.input_gain.shape:
            raise DisturbanceObserverError(
                f"velocities must have shape {self.input_gain.shape}; got {velocities.shape}"
            )
        last, self._last = self._last, (float(time), velocities.copy())
        if last is None or applied is None or time <= last[0]:
            return self.estimate
        dt = float(time) - last[0]
        raw = (velocities - last[1]) / dt - self.input_gain * np.asarray(applied, dtype=float)
        cap = self.config.max_acceleration
        raw = np.clip(raw, -cap, cap)
        if self.samples == 0:  # start from the first sample, not from zero
            self.estimate = raw
        else:
            blend = dt / (dt + self.config.time_constant)
            self.estimate = self.estimate + blend * (raw - self.estimate)
        self.last_sample = raw
        self.samples += 1
        self._sum_abs += float(np.mean(row_norms(self.estimate)))
        return self.estimate

    @staticmethod
    def update_together(
        observers: Sequence[DisturbanceObserver],
        times: Sequence[float],
        velocities: np.ndarray,
        applied: Sequence[np.ndarray | None],
    ) -> bool:
        """:meth:`update` of several observers of equal teams and settings at once (the runs of
        a Monte Carlo batch), element by element over their robots: each ends as its own
        :meth:`update` leaves it, to the bit. Returns ``False`` (and changes nothing) for
        observers it cannot take together (other team sizes or settings).

        Parameters
        ----------
        observers : sequence of DisturbanceObserver
        times : (m,) floats
        velocities : (m n_robots, 2) array
            Each observer's sensed velocities, in the order of ``observers``.
        applied : sequence of (n_robots, 2) arrays or None
        """
        first = observers[0]
        n = len(first.input_gain)
        if any(o.config != first.config or o.input_gain.shape != (n, 2) for o in observers):
            return False
        velocities = np.asarray(velocities, dtype=float)
        if velocities.shape != (len(observers) * n, 2):
            return False
        times = [float(t) for t in times]
        sample = [
            o._last is not None and u is not None and t > o._last[0]
            for o, t, u in zip(observers, times, applied)
        ]
        taken = [b for b, ok in enumerate(sample) if ok]
        if taken:
            rows = np.concatenate([np.arange(b * n, (b + 1) * n) for b in taken])
            group = [observers[b] for b in taken]
            dt = np.array([times[b] - observers[b]._last[0] for b in taken])
            dt_rows = np.repeat(dt, n)[:, None]
            before = np.concatenate([o._last[1] for o in group])
            held = np.concatenate([np.asarray(applied[b], dtype=float) for b in taken])
            gain = np.tile(first.input_gain, (len(taken), 1))
            raw = (velocities[rows] - before) / dt_rows - gain * held
            cap = first.config.max_acceleration
            raw = np.clip(raw, -cap, cap)
            estimate = np.concatenate([o.estimate for o in group])
            blend = np.repeat(dt / (dt + first.config.time_constant), n)[:, None]
            starting = np.repeat([o.samples == 0 for o in group], n)
            estimate = np.where(starting[:, None], raw, estimate + blend * (raw - estimate))
            norms = row_norms(estimate).reshape(len(taken), n)
            means = np.mean(norms, axis=1).tolist()
            for k, o in enumerate(group):
                o.estimate = estimate[k * n : (k + 1) * n]
                o.last_sample = raw[k * n : (k + 1) * n]
                o.samples += 1
                o._sum_abs += means[k]
        for b, o in enumerate(observers):
            o._last = (times[b], velocities[b * n : (b + 1) * n].copy())
        return True

    def compensate(self, inputs: np.ndarray, bound: np.ndarray) -> np.ndarray:
        """``phi(inputs - d_hat / B_s)``, clipped to ``bound`` per axis, ``(n_robots, 2)``.

        The inputs are already inside the box ``|U| <= U_M``; the compensation is clipped to it
        too (``phi`` of eq. 6 is the identity inside the box, so a clip is the same map there).
        """
        return np.clip(inputs - self.estimate / self.input_gain, -bound, bound)

    def model_inputs(self, applied: np.ndarray) -> np.ndarray:
        """The input the double-integrator model saw over the period that just ended,
        ``U_{k-1} + d_raw_k / B_s = (V_k - V_{k-1}) / (B_s dt)``, ``(n_robots, 2)``.

        Call after :meth:`update` with the same ``applied``. This is the input for which the
        model's ``dg/dt = B_s U`` reproduces the sensed velocity change over the period exactly
        (with or without saturation of the compensation, and with no lag of the low-pass);
        without a disturbance it is ``applied`` to rounding. Before two observations it is
        ``applied``.
        """
        applied = np.asarray(applied, dtype=float)
        if self.last_sample is None:
            return applied
        return applied + self.last_sample / self.input_gain

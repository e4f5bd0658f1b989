"""One robot's share of the IRL controller: its learner, the probing signal, the ground frame.

:class:`_RobotLearner` holds a robot's time-to-go basis (:mod:`mtepp.irl.basis`), its policies
(the initial admissible PD and eq. 15/20 from the weights), its view of the team's replay buffer
(:class:`mtepp.irl.intervals.ReplayBuffer`; the basis features of its stored intervals kept from
fit to fit) and weight table (:class:`_WeightTable`), and the off-policy policy iteration on them
(:func:`mtepp.irl.policy_iteration.policy_iteration`, eqs. 16-19), with the online acceptance tests
(policy change, local stability of the goal). :class:`_Probe` is the probing signal ``n(t)`` added
inside ``phi``; :func:`_ground_frame` gives the learner's coordinates ``z = (L - L_f, V + w_hat)``
from what it senses (the wind estimate along a rollout is
:func:`mtepp.estimation.wind.wind_track`). These are the internals of
:class:`mtepp.irl.controller.IRLController` (and of its subclass
:class:`mtepp.irl.team.TeamIRLController`), not a public API.
"""

from __future__ import annotations

import numpy as np

from mtepp.estimation.observer import DisturbanceObserver
from mtepp.interface import Rollout
from mtepp.irl.basis import TimeToGoBasis
from mtepp.irl.config import IRLConfig
from mtepp.irl.intervals import ReplayBuffer
from mtepp.irl.policy_iteration import (
    IntervalData,
    PolicyIterationConfig,
    PolicyIterationResult,
    SaturatedPolicyMap,
    _Prepared,
    evaluate_policy,
    policy_iteration,
    prepare,
)
from mtepp.problem import TeamProblem
from mtepp.shapes import saturation

__all__: list[str] = []  # package internals of mtepp.irl.controller


class _Probe:
    """A sum of ``sines`` sinusoids per axis with random frequencies in ``band`` (Hz) and random
    phases, scaled by ``amplitude / sqrt(sines / 2)`` (unit RMS per sinusoid pair).
    """

    def __init__(
        self,
        amplitude: float,
        rng: np.random.Generator,
        n_robots: int,
        *,
        sines: int = 6,
        band: tuple[float, float] = (0.3, 3.0),
    ) -> None:
        self.amplitude = amplitude
        self.freq = rng.uniform(band[0], band[1], size=(sines, n_robots, 2))
        self.phase = rng.uniform(0.0, 2 * np.pi, size=(sines, n_robots, 2))
        self._norm = np.sqrt(sines / 2)

    def __call__(self, t: float) -> np.ndarray:
        if self.amplitude == 0:
            return np.zeros(self.freq.shape[1:])
        waves = np.sin(2 * np.pi * self.freq * t + self.phase).sum(axis=0)
        return self.amplitude * waves / self._norm


class _WeightTable:
    """Every robot's deployed weights as one ``(n_robots, n_features)`` array, which robots
    have any (``has``; ``False``: the PD prior acts) and each robot's time to go at its current
    state (``time_to_go``, s; read by the stability check). The input law reads the table whole.
    """

    def __init__(self, n_robots: int, n_features: int) -> None:
        self.values = np.zeros((n_robots, n_features))
        self.has = np.zeros(n_robots, dtype=bool)
        self.time_to_go = np.full(n_robots, np.inf)


class _RobotLearner:
    """One robot's basis, policy, replay buffer and policy-iteration state.

    The weights live in the team's :class:`_WeightTable` and the intervals in its
    :class:`mtepp.irl.intervals.ReplayBuffer` (row ``index``); a learner built alone gets its own.
    """

    def __init__(
        self,
        problem: TeamProblem,
        index: int,
        config: IRLConfig,
        *,
        table: _WeightTable | None = None,
        buffer: ReplayBuffer | None = None,
    ) -> None:
        self.config = config
        self.index = index
        gain = problem.input_gain[index]
        self.bound = problem.input_bound[index]
        self.weight = problem.input_weight[index]
        self.goal = problem.goals[index]
        self.basis = TimeToGoBasis(
            family=config.family,
            tau_floor=config.tau_floor,
            rho=problem.rho,
            energy_weight=float(np.mean(self.weight / gain**2)),
            cross_coefficient=config.cross_coefficient,
        )
        self.input_matrix = np.vstack([np.zeros((2, 2)), np.diag(gain)])
        self.policy_map = SaturatedPolicyMap(self.bound, self.weight)
        self.pi_config = PolicyIterationConfig(
            ridge=config.ridge,
            tolerance=config.tolerance,
            max_iterations=config.max_iterations,
            prior_ridge=config.prior_ridge,
        )
        n = problem.n_robots
        self._table = table or _WeightTable(n, self.basis.n_features)
        self._buffer = buffer or ReplayBuffer(n, config.interval_steps)
        self.prior: np.ndarray | None = None  # the prior's weights (None: the PD)
        self.last: PolicyIterationResult | None = None
        self.verdict = "accepted"
        self._prepared: tuple[object, int, _Prepared] | None = None  # (basis, count, features)
        self._data: IntervalData | None = None

    @property
    def weights(self) -> np.ndarray | None:
        """The deployed weights ``(n_features,)`` (a copy), or ``None`` for the PD prior."""
        i = self.index
        return self._table.values[i].copy() if self._table.has[i] else None

    @weights.setter
    def weights(self, value: np.ndarray | None) -> None:
        i = self.index
        self._table.has[i] = value is not None
        if value is not None:
            self._table.values[i] = value

    @property
    def time_to_go_now(self) -> float:
        """The time to go at the robot's current state, s (``inf`` before the first)."""
        return float(self._table.time_to_go[self.index])

    @time_to_go_now.setter
    def time_to_go_now(self, value: float) -> None:
        self._table.time_to_go[self.index] = value

    @property
    def states(self) -> np.ndarray:
        """The stored intervals' states, ``(n_intervals, m + 1, 4)``."""
        return self._buffer.states(self.index)

    @property
    def inputs(self) -> np.ndarray:
        """The stored intervals' model inputs, ``(n_intervals, m, 2)``."""
        return self._buffer.inputs(self.index)

    @property
    def costs(self) -> np.ndarray:
        """The stored intervals' ``int q dt``, ``(n_intervals,)``."""
        return self._buffer.costs(self.index)

    def set_prior(self, weights: np.ndarray | None) -> None:
        """Start from (and deploy) the policy of eq. 20 with ``weights`` (``None``: the PD)."""
        self.prior = None if weights is None else np.asarray(weights, dtype=float).copy()
        self.weights = None if weights is None else self.prior.copy()

    # -- policies --------------------------------------------------------------------
    def pd_argument(self, z: np.ndarray) -> np.ndarray:
        kp, kd = self.config.initial_gains
        return -(kp * z[:, :2] + kd * z[:, 2:])

    def initial_policy(self, z: np.ndarray) -> np.ndarray:
        """The admissible PD on the ground frame, ``(N, 4) -> (N, 2)``."""
        return saturation(self.pd_argument(z), self.bound)

    def argument(self, z: np.ndarray, weights: np.ndarray | None) -> np.ndarray:
        """The argument of ``phi`` in eq. 15/20 (or of the PD), ``(N, 2)``."""
        if weights is None:
            return self.pd_argument(z)
        _, grad = self.basis.evaluate(z)
        b_grad = np.einsum("nkd,du,k->nu", grad, self.input_matrix, weights)
        return -0.5 * b_grad / self.weight

    def policy_change(self, old: np.ndarray, new: np.ndarray) -> float:
        """Relative change of the argument of ``phi`` in eq. 20 over the stored states.

        ``max |xi_new - xi_old| / max(max |xi_old|, U_M)``, with ``xi = 1/2 R^-1 B^T dV/dX``;
        measured before the saturation, which would hide changes where ``|U| = U_M``.
        """
        z = self.states[:, 0]
        xi_old, xi_new = self.argument(z, old), self.argument(z, new)
        scale = max(float(np.max(np.abs(xi_old))), float(np.max(self.bound)))
        return float(np.max(np.abs(xi_new - xi_old)) / scale)

    def locally_stable(self, weights: np.ndarray) -> bool:
        """Whether eq. 20 with ``weights`` stabilises the goal of ``de/dt = g, dg/dt = B_s U``.

        Near the goal ``V ~ const + tau_0 v^T M v`` (``v = (e/tau_0^2, g/tau_0)``,
        :meth:`~mtepp.irl.basis.TimeToGoBasis.local_form`), so to first order
        ``U = -R^-1 B_s (M_ge e / tau_0^2 + M_gg g / tau_0)``; the test is that the linear
        closed loop has all eigenvalues in the open left half plane.
        """
        form = self.basis.local_form(weights)
        tau0 = self.basis.tau_floor
        b_s = np.diag(self.input_matrix[2:])
        acceleration = (b_s**2 / self.weight)[:, None]  # dg/dt = -B_s R^-1 B_s (...)
        kp = acceleration * form[2:, :2] / tau0**2
        kd = acceleration * form[2:, 2:] / tau0
        closed = np.block([[np.zeros((2, 2)), np.eye(2)], [-kp, -kd]])
        return bool(np.max(np.linalg.eigvals(closed).real) < 0)

    # -- data ------------------------------------------------------------------------
    def data(self) -> IntervalData:
        """The stored intervals as eq. 16's data (built once per number of intervals)."""
        n = int(self._buffer.count[self.index])
        if self._data is None or self._data.n_intervals != n:
            self._data = IntervalData(
                self.states, self.inputs, self.costs, step=self.config.control_period
            )
        return self._data

    def pending_states(self) -> np.ndarray:
        """The stored states whose features are not kept yet, ``(n_new * (m + 1), 4)``."""
        data = self.data()
        cached = self._prepared
        start = cached[1] if cached is not None and cached[0] is self.basis else 0
        return data.states[start:].reshape(-1, 4)

    def _features(
        self, data: IntervalData, *, new: tuple[np.ndarray, np.ndarray] | None = None
    ) -> _Prepared:
        """The basis on the stored states, kept from fit to fit: only intervals stored since
        the last fit are evaluated (the basis reads each state alone, so the features do not
        depend on the batch), all of them again when the basis changed. ``new``: the basis's
        ``(psi, grad)`` on :meth:`pending_states`, if the team evaluated them.
        """
        cached = self._prepared
        n = data.n_intervals
        kept = cached is not None and cached[0] is self.basis and cached[1] <= n
        if kept and cached[1] == n:
            return cached[2]
        start = cached[1] if kept else 0
        fresh = prepare(
            self.basis,
            self.input_matrix,
            IntervalData(
                data.states[start:], data.inputs[start:], data.state_cost[start:], data.step
            ),
            features=new,
        )
        if start:
            old = cached[2]
            fresh = _Prepared(
                dpsi=np.concatenate([old.dpsi, fresh.dpsi]),
                b_grad=np.concatenate([old.b_grad, fresh.b_grad]),
                psi_start=np.concatenate([old.psi_start, fresh.psi_start]),
            )
        self._prepared = (self.basis, n, fresh)
        return fresh

    def keep_features(self, new: tuple[np.ndarray, np.ndarray]) -> None:
        """Keep the basis's ``(psi, grad)`` on :meth:`pending_states` (evaluated by the team)."""
        self._features(self.data(), new=new)

    def fit(self) -> PolicyIterationResult:
        """Policy iteration on every stored interval, from the deployed weights (eqs. 17-20)."""
        data = self.data()
        self.last = policy_iteration(
            self.basis,
            self.input_matrix,
            self.policy_map,
            data,
            initial_weights=self.weights,
            initial_policy=self.initial_policy,
            config=self.pi_config,
            prior_weights=self.prior,
            prepared=self._features(data),
        )
        return self.last

    def predicted_costs(
        self,
        old: np.ndarray | None,
        new: np.ndarray,
        states: np.ndarray,
        *,
        features: np.ndarray | None = None,
    ) -> tuple[float, float]:
        """The cost to go each policy is predicted to have, from the data.

        Each policy (eq. 20 from ``old``, or the initial PD for ``None``; eq. 20 from ``new``)
        is evaluated off-policy on every stored interval (eq. 19 as policy evaluation,
        :func:`mtepp.irl.policy_iteration.evaluate_policy`, with the plain ``ridge`` only: a pull
        toward the prior would bias both values toward the same weights and hide their difference),
        and its value is averaged over ``states`` ``(N, 4)`` (``features``: their basis features
        ``(N, n_features)`` if known). Returns ``(old, new)``.
        """
        data = self.data()
        prepared = self._features(data)
        psi = self.basis.evaluate(states)[0] if features is None else features
        values = []
        for weights in (old, new):
            v, _ = evaluate_policy(
                self.basis,
                self.input_matrix,
                self.policy_map,
                data,
                weights=weights,
                initial_policy=self.initial_policy if weights is None else None,
                ridge=self.config.ridge,
                prepared=prepared,
            )
            values.append(float(np.mean(psi @ v)))
        return values[0], values[1]

    def vet(
        self,
        result: PolicyIterationResult,
        now: np.ndarray,
        *,
        now_features: np.ndarray | None = None,
    ) -> tuple[np.ndarray | None, str]:
        """The weights to deploy from a fit (``None``: keep the deployed policy) and why.

        In order: finite; relative eq.-19 residual below ``max_residual``; locally stable
        once the time to go is below ``stability_horizon``; shortened to the ``trust_region``;
        not predicted to cost more than the deployed policy (``cost_acceptance``, over ``now``
        ``(4,)`` and the states of the last ``cost_window`` seconds; ``now_features``: the
        basis at ``now``, ``(n_features,)``, if known).
        """
        cfg = self.config
        w = np.asarray(result.weights, dtype=float)
        if not np.all(np.isfinite(w)):
            return None, "non-finite weights"
        if result.residual > cfg.max_residual:
            return None, f"residual {result.residual:.3f} > {cfg.max_residual:g}"
        near = self.time_to_go_now < cfg.stability_horizon
        if near and not self.locally_stable(w):
            return None, "not locally stable at the goal"
        if cfg.trust_region > 0 and self.weights is not None:
            change = self.policy_change(self.weights, w)
            if change > cfg.trust_region:
                w = self.weights + (cfg.trust_region / change) * (w - self.weights)
                if near and not self.locally_stable(w):
                    return None, "shortened step not locally stable at the goal"
        if cfg.cost_acceptance:
            keep = max(1, int(round(cfg.cost_window / cfg.interval)))
            now = np.asarray(now, dtype=float)[None]
            states = np.vstack([self.states[-keep:, 0], now])
            # the stored states' features are the fit's (a state's features do not depend on
            # the batch it is evaluated in)
            stored = self._features(self.data()).psi_start[-keep:]
            here = self.basis.evaluate(now)[0] if now_features is None else now_features[None]
            features = np.vstack([stored, here])
            old, new = self.predicted_costs(self.weights, w, states, features=features)
            if not (np.isfinite(new) and new > 0):  # a cost to go is positive
                return None, f"predicted cost {new:.3f} not positive (evaluation unreliable)"
            if new > old + cfg.cost_tolerance * abs(old):
                return None, f"predicted cost {new:.3f} > deployed {old:.3f}"
        return w, "accepted"


def _ground_frame(
    positions: np.ndarray, velocities: np.ndarray, wind: np.ndarray, goals: np.ndarray
) -> np.ndarray:
    """``z = (L - L_f, V + w_hat)`` per robot, ``(..., n_robots, 4)``."""
    return np.concatenate([positions - goals, velocities + wind], axis=-1)


def _disturbance_track(rollout: Rollout, observer: DisturbanceObserver) -> np.ndarray:
    """The inputs the double-integrator model saw along a rollout, ``(n_steps, n_robots, 2)``.

    ``U_k + d_raw_{k+1} / B_s``
    (:meth:`mtepp.estimation.observer.DisturbanceObserver.model_inputs`).
    """
    observer.reset()
    observer.update(float(rollout.times[0]), rollout.velocities[0], None)
    out = np.empty_like(rollout.inputs)
    for k in range(len(rollout.inputs)):
        observer.update(float(rollout.times[k + 1]), rollout.velocities[k + 1], rollout.inputs[k])
        out[k] = observer.model_inputs(rollout.inputs[k])
    return out

"""Policy iteration by integral reinforcement learning (eqs. 16-20), off-policy.

The data are intervals of length ``T_s`` recorded from the system while some behaviour input
``u`` (the current policy plus probing noise) was applied; each interval holds ``m`` sub-steps
with the input held on each. For a target policy ``mu`` and ``V = w^T psi``, eq. 16 along the
behaviour gives (the drift ``A X + E W`` is never needed)

.. math::

    w^T\\Big[\\psi(x_t) - \\psi(x_{t+T_s})
        + \\int_t^{t+T_s} \\nabla\\psi(x)\\, B\\,(u - \\mu(x))\\,d\\tau\\Big]
    = \\int_t^{t+T_s} \\big(q(x) + \\Phi(\\mu(x))\\big)\\,d\\tau ,

the off-policy form of eq. 19 (for ``u = mu`` it is eq. 19 itself). ``int q`` is the
input-independent part of the integrated running cost (what the harness hands over minus the
known ``Phi`` of the held input); the other integrals are trapezoidal over the sub-steps, so
the equation holds to ``O(step^2)``. Policy evaluation solves it for ``w`` by ridge least
squares with column scaling; policy improvement is eq. 20,
``mu(x) = -phi(1/2 R^-1 B^T dpsi/dx^T w)``. The same data serve every iteration (replay).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from mtepp.errors import check_flags
from mtepp.irl.basis import Basis
from mtepp.irl.policy_maps import LearnerError, LinearPolicyMap, SaturatedPolicyMap

__all__ = [
    "IntervalData",
    "LearnerError",
    "LinearPolicyMap",
    "PolicyIterationConfig",
    "PolicyIterationResult",
    "SaturatedPolicyMap",
    "evaluate_policy",
    "policy_iteration",
    "prepare",
]


@dataclass(frozen=True, eq=False)
class IntervalData:
    """IRL intervals (eq. 16), each of ``m`` sub-steps with the input held.

    Parameters
    ----------
    states : (n_intervals, m + 1, dim) array
        States at the sub-step boundaries, in the basis's coordinates.
    inputs : (n_intervals, m, n_u) array
        The behaviour input held on each sub-step.
    state_cost : (n_intervals,) array
        ``int q(x) dt`` over each interval (the running cost without ``Phi``).
    step : float
        Sub-step duration in seconds (``T_s = m * step``).
    """

    states: np.ndarray
    inputs: np.ndarray
    state_cost: np.ndarray
    step: float

    def __post_init__(self) -> None:
        states = np.asarray(self.states, dtype=float)
        inputs = np.asarray(self.inputs, dtype=float)
        cost = np.asarray(self.state_cost, dtype=float)
        if states.ndim != 3 or inputs.ndim != 3:
            raise LearnerError(
                f"states must be (n_intervals, m + 1, dim) and inputs (n_intervals, m, n_u); "
                f"got {states.shape} and {inputs.shape}"
            )
        if states.shape[0] != inputs.shape[0] or states.shape[1] != inputs.shape[1] + 1:
            raise LearnerError(
                f"states {states.shape} and inputs {inputs.shape} disagree: need the same "
                f"number of intervals and one more state than inputs per interval"
            )
        if cost.shape != (states.shape[0],):
            raise LearnerError(f"state_cost must have shape ({states.shape[0]},); got {cost.shape}")
        if not self.step > 0:
            raise LearnerError(f"step must be a positive number of seconds; got {self.step}")
        if not (
            np.all(np.isfinite(states))
            and np.all(np.isfinite(inputs))
            and np.all(np.isfinite(cost))
        ):
            raise LearnerError("interval data must be finite (drop intervals with nan/inf)")
        object.__setattr__(self, "states", states)
        object.__setattr__(self, "inputs", inputs)
        object.__setattr__(self, "state_cost", cost)

    @property
    def n_intervals(self) -> int:
        """Number of intervals."""
        return self.states.shape[0]


@dataclass(frozen=True)
class PolicyIterationConfig:
    """Settings of policy iteration.

    Parameters
    ----------
    ridge : float
        Ridge weight on the column-scaled least squares (times the number of intervals).
    tolerance : float
        Stop when ``|w_{j+1} - w_j| / |w_j|`` is below it (the paper's 1e-3).
    max_iterations : int
    damping : float
        ``w <- (1 - damping) w + damping w_new``; 1 is plain policy iteration.
    adaptive_damping : bool
        Halve the damping (down to 1/8) whenever the weight change fails to shrink by 10%
        (from the third iteration on): approximate policy iteration can cycle between two
        weight vectors, and the damped map converges to a point between them.
    prior_ridge : float
        Weight (on the same column-scaled scale as ``ridge``, times the number of intervals) of
        a ridge pulling every evaluation toward ``prior_weights`` of :func:`policy_iteration`:
        a Gaussian prior on the weights centred on the prior's value instead of zero. Ignored
        without prior weights.
    """

    ridge: float = 1e-6
    tolerance: float = 1e-3
    max_iterations: int = 30
    damping: float = 1.0
    adaptive_damping: bool = True
    prior_ridge: float = 0.0

    def __post_init__(self) -> None:
        check_flags(self, LearnerError)
        if not self.ridge >= 0:
            raise LearnerError(f"ridge must be >= 0; got {self.ridge}")
        if not (np.isfinite(self.prior_ridge) and self.prior_ridge >= 0):
            raise LearnerError(f"prior_ridge must be >= 0; got {self.prior_ridge}")
        if not self.tolerance > 0:
            raise LearnerError(f"tolerance must be positive; got {self.tolerance}")
        if int(self.max_iterations) != self.max_iterations or self.max_iterations < 1:
            raise LearnerError(
                f"max_iterations must be a positive integer; got {self.max_iterations}"
            )
        if not 0 < self.damping <= 1:
            raise LearnerError(f"damping must be in (0, 1]; got {self.damping}")


@dataclass(frozen=True, eq=False)
class PolicyIterationResult:
    """Outcome of policy iteration; non-convergence is a result, not an exception.

    Attributes
    ----------
    weights : (n_features,) array
        The last weights (finite), or the starting weights if every solve failed.
    converged : bool
    iterations : int
    weight_change : float
        Relative change of the last iteration (``inf`` if only one evaluation ran).
    residual : float
        ``|A w - b| / |b|`` of the last evaluation (eq. 19's relative fit error).
    reason : str
    history : list of (weight_change, residual)
    """

    weights: np.ndarray
    converged: bool
    iterations: int
    weight_change: float
    residual: float
    reason: str
    history: list[tuple[float, float]] = field(default_factory=list)


@dataclass(frozen=True, eq=False)
class _Prepared:
    dpsi: np.ndarray  # (n, k) psi(x_t) - psi(x_{t+T})
    b_grad: np.ndarray  # (n, m+1, k, n_u) B^T dpsi/dx at every sub-step boundary
    psi_start: np.ndarray  # (n, k) psi(x_t)
    # the rows of eq. 19 by the weights they were built for: a policy iteration warm-started at
    # the deployed weights and the evaluation of those weights on the same data share them
    rows: dict = field(default_factory=dict, compare=False)


def prepare(
    basis: Basis,
    input_matrix: np.ndarray,
    data: IntervalData,
    *,
    features: tuple[np.ndarray, np.ndarray] | None = None,
) -> _Prepared:
    """The basis and ``B^T dpsi/dx`` on every stored state: what every evaluation of the same
    data reads (pass it as ``prepared=`` to :func:`evaluate_policy` and
    :func:`policy_iteration` to compute it once). ``features``: ``basis.evaluate`` of the
    states ``(n * (m + 1), dim)`` if already computed.
    """
    n, m1, dim = data.states.shape
    if dim != basis.dim:
        raise LearnerError(f"data states have dim {dim} but the basis reads {basis.dim}")
    b = np.asarray(input_matrix, dtype=float)
    if b.shape != (dim, data.inputs.shape[2]):
        raise LearnerError(
            f"input_matrix must have shape ({dim}, {data.inputs.shape[2]}); got {b.shape}"
        )
    psi, grad = basis.evaluate(data.states.reshape(n * m1, dim)) if features is None else features
    k = psi.shape[1]
    psi = psi.reshape(n, m1, k)
    b_grad = np.einsum("skd,du->sku", grad, b).reshape(n, m1, k, b.shape[1])
    return _Prepared(dpsi=psi[:, 0] - psi[:, -1], b_grad=b_grad, psi_start=psi[:, 0])


def _rows(
    prep: _Prepared,
    data: IntervalData,
    policy_map,
    weights: np.ndarray | None,
    initial_policy: Callable[[np.ndarray], np.ndarray] | None,
) -> tuple[np.ndarray, np.ndarray]:
    """Left side ``A (n, k)`` and right side ``b (n,)`` of the off-policy eq. 19 (kept in
    ``prep`` by the weights; the caller must not modify them).
    """
    key = None if weights is None else np.asarray(weights, dtype=float).tobytes()
    if key is not None and key in prep.rows:
        return prep.rows[key]
    a, b = _build_rows(prep, data, policy_map, weights, initial_policy)
    if key is not None:
        prep.rows[key] = (a, b)
    return a, b


def _build_rows(
    prep: _Prepared,
    data: IntervalData,
    policy_map,
    weights: np.ndarray | None,
    initial_policy: Callable[[np.ndarray], np.ndarray] | None,
) -> tuple[np.ndarray, np.ndarray]:
    n, m1, _k, n_u = prep.b_grad.shape
    if weights is None:
        if initial_policy is None:
            raise LearnerError("give either weights or an initial_policy to evaluate")
        mu = initial_policy(data.states.reshape(n * m1, -1)).reshape(n, m1, n_u)
    else:
        mu = policy_map.inputs(np.einsum("nsku,k->nsu", prep.b_grad, weights).reshape(-1, n_u))
        mu = mu.reshape(n, m1, n_u)
    cost_mu = policy_map.cost(mu.reshape(-1, n_u)).reshape(n, m1)
    h = data.step
    a = prep.dpsi
    b = data.state_cost
    # the trapezoid over the sub-steps: step s adds its two ends (s and s + 1), in that order
    ends = np.repeat(np.arange(m1), 2)[1:-1]
    steps = np.repeat(np.arange(m1 - 1), 2)
    terms = (
        0.5
        * h
        * np.einsum("njku,nju->jnk", prep.b_grad[:, ends], data.inputs[:, steps] - mu[:, ends])
    )
    # a + terms[0] + terms[1] + ... in that order: a reduction over the outer axis of a
    # C-ordered array adds its slices one after the other (tests/test_policy_iteration.py
    # checks it against the loop)
    terms[0] += a
    halves = np.ascontiguousarray((0.5 * h * cost_mu[:, ends]).T)
    halves[0] += b
    return np.add.reduce(terms, axis=0), np.add.reduce(halves, axis=0)


def _solve(
    a: np.ndarray,
    b: np.ndarray,
    ridge: float,
    *,
    prior: np.ndarray | None = None,
    prior_ridge: float = 0.0,
) -> tuple[np.ndarray, float]:
    """Column-scaled ridge least squares ``min |A w - b|^2 + n (ridge |s w|^2
    + prior_ridge |s (w - prior)|^2)``, ``s`` the column scales; and the relative residual.
    """
    scale = np.sqrt(np.mean(a**2, axis=0))
    scale = np.where(scale > 0, scale, 1.0)
    a_s = a / scale
    n = a.shape[0]
    pull = prior_ridge if prior is not None else 0.0
    gram = a_s.T @ a_s + (ridge + pull) * n * np.eye(a.shape[1])
    rhs = a_s.T @ b
    if pull:
        rhs = rhs + pull * n * (np.asarray(prior, dtype=float) * scale)
    w = np.linalg.lstsq(gram, rhs, rcond=None)[0] / scale
    residual = float(np.linalg.norm(a @ w - b) / max(np.linalg.norm(b), 1e-300))
    return w, residual


def evaluate_policy(
    basis: Basis,
    input_matrix: np.ndarray,
    policy_map: SaturatedPolicyMap | LinearPolicyMap,
    data: IntervalData,
    *,
    weights: np.ndarray | None = None,
    initial_policy: Callable[[np.ndarray], np.ndarray] | None = None,
    ridge: float = 1e-6,
    prior_weights: np.ndarray | None = None,
    prior_ridge: float = 0.0,
    prepared: _Prepared | None = None,
) -> tuple[np.ndarray, float]:
    """Policy evaluation (eq. 17 via the off-policy eq. 19).

    Parameters
    ----------
    basis : Basis
    input_matrix : (dim, n_u) array
        ``B`` in the basis's coordinates.
    policy_map : SaturatedPolicyMap or LinearPolicyMap
    data : IntervalData
    weights : (n_features,) array, optional
        Evaluate the policy of eq. 20 built from these weights ...
    initial_policy : callable, optional
        ... or this policy, ``(N, dim) states -> (N, n_u) inputs``.
    ridge : float
    prior_weights : (n_features,) array, optional
        Centre of the ``prior_ridge`` pull (see :class:`PolicyIterationConfig`).
    prior_ridge : float
    prepared : optional
        :func:`prepare` of the same basis, ``input_matrix`` and data (computed if ``None``).

    Returns
    -------
    weights : (n_features,) array
    residual : float
        Relative least-squares residual.
    """
    prep = prepared if prepared is not None else prepare(basis, input_matrix, data)
    a, b = _rows(prep, data, policy_map, weights, initial_policy)
    return _solve(a, b, ridge, prior=prior_weights, prior_ridge=prior_ridge)


def policy_iteration(
    basis: Basis,
    input_matrix: np.ndarray,
    policy_map: SaturatedPolicyMap | LinearPolicyMap,
    data: IntervalData,
    *,
    initial_weights: np.ndarray | None = None,
    initial_policy: Callable[[np.ndarray], np.ndarray] | None = None,
    config: PolicyIterationConfig | None = None,
    prior_weights: np.ndarray | None = None,
    prepared: _Prepared | None = None,
) -> PolicyIterationResult:
    """Policy iteration (eqs. 17-20) on one batch of interval data.

    Starts from ``initial_weights`` (the policy of eq. 20) or, if ``None``, from
    ``initial_policy`` (an admissible policy not derived from a value, e.g. a PD). Stops when
    the relative weight change is below ``config.tolerance``. With ``prior_weights`` and
    ``config.prior_ridge > 0`` every evaluation is pulled toward the prior's weights.

    Returns
    -------
    PolicyIterationResult
        ``converged=False`` with a reason when the iteration limit is hit or a solve is not
        finite; never raises for numerical trouble.
    """
    config = config or PolicyIterationConfig()
    if initial_weights is None and initial_policy is None:
        raise LearnerError("policy_iteration needs initial_weights or an initial_policy")
    prep = prepared if prepared is not None else prepare(basis, input_matrix, data)
    w = None if initial_weights is None else np.asarray(initial_weights, dtype=float)
    if w is not None and w.shape != (basis.n_features,):
        raise LearnerError(f"initial_weights must have shape ({basis.n_features},); got {w.shape}")
    history: list[tuple[float, float]] = []
    change, residual = np.inf, np.inf
    damping = config.damping
    for it in range(1, config.max_iterations + 1):
        a, b = _rows(prep, data, policy_map, w, initial_policy)
        with np.errstate(all="ignore"):
            w_new, residual = _solve(
                a, b, config.ridge, prior=prior_weights, prior_ridge=config.prior_ridge
            )
        if not np.all(np.isfinite(w_new)):
            fallback = w if w is not None else np.zeros(basis.n_features)
            return PolicyIterationResult(
                fallback,
                False,
                it,
                change,
                residual,
                "policy evaluation gave non-finite weights",
                history,
            )
        if w is not None:
            if (
                config.adaptive_damping
                and len(history) >= 2
                and history[-1][0] > 0.9 * history[-2][0]
            ):
                damping = max(damping / 2, 0.125)
            w_new = (1 - damping) * w + damping * w_new
            change = float(np.linalg.norm(w_new - w) / max(np.linalg.norm(w), 1e-300))
        history.append((change, residual))
        w = w_new
        if change < config.tolerance:
            return PolicyIterationResult(
                w,
                True,
                it,
                change,
                residual,
                f"weight change {change:.2e} < {config.tolerance:g}",
                history,
            )
    final = w if w is not None else np.zeros(basis.n_features)
    return PolicyIterationResult(
        final,
        False,
        config.max_iterations,
        change,
        residual,
        f"no convergence in {config.max_iterations} iterations (last weight change {change:.2e})",
        history,
    )

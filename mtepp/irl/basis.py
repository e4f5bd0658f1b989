"""Value-function bases ``V(X) = w^T psi(X)`` (section III-B, eq. 19) and their gradients.

Two bases, both linear in the weights as the paper's VFA is:

* :class:`TimeToGoBasis`, the learner's basis for one robot. It is written in the robot's
  *ground frame* ``z = (e, g)`` with the goal error ``e = L - L_f`` and the velocity over ground
  ``g = V + w_hat`` (``w_hat`` is the wind estimated from the robot's own sensed states). In
  those coordinates eq. 1 is a wind-free double integrator ``de/dt = g, dg/dt = B_s U``, so the
  value is shaped around the double integrator's time to go ``tau(e, g)``:

  .. math::

      \\psi_k(e, g) = \\tilde\\tau\\, m_k\\!\\left(\\frac{e}{\\tilde\\tau^2},
      \\frac{g}{\\tilde\\tau}\\right), \\qquad \\tilde\\tau = \\sqrt{\\tau^2 + \\tau_0^2},

  with ``m_k`` a few even monomials of the scaled coordinates and ``tau_0`` a floor that turns
  the features into a quadratic form (an LQR-like local model) within a few metres of the
  goal. ``tau`` is the unique positive root of

  .. math::

      \\rho \\tau^4 - c_E\\,(4|g|^2 \\tau^2 + \\kappa\\, e\\cdot g\\, \\tau + 36 |e|^2) = 0 .

  With ``kappa = 24`` this root is the optimal arrival time of the unconstrained
  ``int (rho + c_E |a|^2) dt`` problem, whose value ``rho tau + c_E (12|e|^2/tau^3 +
  12 e.g/tau^2 + 4|g|^2/tau)`` then lies in the span of ``family="iso2"``. With ``kappa = 24``
  the largest root jumps when the robot closes in fast (two local optima of the arrival
  time). Below ``kappa ~ 22.64`` the quartic has a single positive root for every state (the
  worst case is ``e.g = -|e||g|``), so the default ``kappa = 20`` keeps the features smooth
  while staying close to the exact shape; the learned weights absorb the difference (the
  ablation in ``docs/learner.md`` shows 16 and 0 are worse).
* :class:`QuadraticBasis`, all monomials ``x_i x_j`` (``i <= j``): the linear-quadratic test
  case, where the value ``x^T P x`` is exact.

Both return ``psi (N, n_features)`` and ``dpsi/dx (N, n_features, dim)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np

from mtepp.irl.quartic import _bracket, _quartic_root, _quartic_roots

__all__ = ["Basis", "BasisError", "QuadraticBasis", "TimeToGoBasis"]

Family = Literal["iso2", "iso4", "axis2"]
# a monomial: coefficient, powers of (xi_x, xi_y, eta_x, eta_y)
_Monomial = tuple[float, tuple[int, int, int, int]]


_OTHERS = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])


class BasisError(ValueError):
    """A basis parameter or an input array is invalid."""


class Basis(Protocol):
    """What the policy-iteration machinery needs from a basis."""

    @property
    def n_features(self) -> int:
        """Number of weights."""
        ...

    @property
    def dim(self) -> int:
        """Dimension of the state the basis reads."""
        ...

    def evaluate(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``psi (N, n_features)`` and ``dpsi/dx (N, n_features, dim)`` at ``states (N, dim)``."""
        ...


def _product(f: list[_Monomial], g: list[_Monomial]) -> list[_Monomial]:
    out: dict[tuple[int, int, int, int], float] = {}
    for c1, p1 in f:
        for c2, p2 in g:
            p = (p1[0] + p2[0], p1[1] + p2[1], p1[2] + p2[2], p1[3] + p2[3])
            out[p] = out.get(p, 0.0) + c1 * c2
    return [(c, p) for p, c in out.items()]


def _family(family: str) -> tuple[tuple[str, ...], list[list[_Monomial]]]:
    """Names and monomial expansions of the scaled polynomials ``m_k(xi, eta)``."""
    one = [(1.0, (0, 0, 0, 0))]
    xi2 = [(1.0, (2, 0, 0, 0)), (1.0, (0, 2, 0, 0))]
    xieta = [(1.0, (1, 0, 1, 0)), (1.0, (0, 1, 0, 1))]
    eta2 = [(1.0, (0, 0, 2, 0)), (1.0, (0, 0, 0, 2))]
    if family == "iso2":
        return ("1", "|xi|^2", "xi.eta", "|eta|^2"), [one, xi2, xieta, eta2]
    if family == "iso4":
        names = (
            "1",
            "|xi|^2",
            "xi.eta",
            "|eta|^2",
            "|xi|^4",
            "|xi|^2 xi.eta",
            "|xi|^2|eta|^2",
            "(xi.eta)^2",
            "xi.eta|eta|^2",
            "|eta|^4",
        )
        quartic = [
            _product(xi2, xi2),
            _product(xi2, xieta),
            _product(xi2, eta2),
            _product(xieta, xieta),
            _product(xieta, eta2),
            _product(eta2, eta2),
        ]
        return names, [one, xi2, xieta, eta2, *quartic]
    if family == "axis2":
        labels = ("xi_x", "xi_y", "eta_x", "eta_y")
        names, feats = ["1"], [one]
        for i in range(4):
            for j in range(i, 4):
                p = [0, 0, 0, 0]
                p[i] += 1
                p[j] += 1
                names.append(f"{labels[i]}*{labels[j]}")
                feats.append([(1.0, (p[0], p[1], p[2], p[3]))])
        return tuple(names), feats
    raise BasisError(f"family must be 'iso2', 'iso4' or 'axis2'; got {family!r}")


def _check_states(states: np.ndarray, dim: int) -> np.ndarray:
    states = np.asarray(states, dtype=float)
    if states.ndim != 2 or states.shape[1] != dim:
        raise BasisError(f"states must have shape (N, {dim}); got {states.shape}")
    return states


@dataclass(frozen=True)
class TimeToGoBasis:
    """Time-to-go-shaped features of one robot's ground-frame state ``z = (e_x, e_y, g_x, g_y)``.

    Parameters
    ----------
    family : {"iso2", "iso4", "axis2"}
        The polynomials ``m_k`` of the scaled coordinates ``xi = e / tau~^2``,
        ``eta = g / tau~``: ``"iso2"`` = ``1, |xi|^2, xi.eta, |eta|^2`` (4 features, rotation
        invariant); ``"iso4"`` adds the six isotropic quartics (10); ``"axis2"`` = ``1`` and all
        15 quadratic monomials of ``(xi_x, xi_y, eta_x, eta_y)`` (16).
    tau_floor : float
        ``tau_0`` in seconds; near the goal the features become a quadratic form in ``(e, g)``.
    energy_weight : float
        ``c_E``, the weight of the squared acceleration that shapes ``tau`` (``R / B_s^2``).
    rho : float
        Weight of time (eq. 3).
    cross_coefficient : float
        ``kappa`` in the quartic for ``tau`` (24 is the exact optimum; a unique positive root
        needs ``kappa < 22.64``; this class accepts ``[0, 20]``).
    """

    family: Family = "iso2"
    tau_floor: float = 1.0
    energy_weight: float = 0.8292
    rho: float = 1.0
    cross_coefficient: float = 20.0
    names: tuple[str, ...] = field(init=False, repr=False)
    _features: list[list[_Monomial]] = field(init=False, repr=False, compare=False)
    _monomials: np.ndarray = field(init=False, repr=False, compare=False)
    _coefficients: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.tau_floor) and self.tau_floor > 0):
            raise BasisError(
                f"tau_floor must be a positive number of seconds; got {self.tau_floor}"
            )
        for name in ("energy_weight", "rho"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise BasisError(f"{name} must be positive; got {value}")
        if not 0 <= self.cross_coefficient <= 20:
            raise BasisError(
                f"cross_coefficient must be in [0, 20] so that tau has a single positive root; "
                f"got {self.cross_coefficient} (24 is exact but makes tau jump)"
            )
        names, feats = _family(self.family)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "_features", feats)
        monomials = sorted({p for feature in feats for _, p in feature})
        where = {p: j for j, p in enumerate(monomials)}
        coefficients = np.zeros((len(monomials), len(feats)))
        for k, feature in enumerate(feats):
            for coef, p in feature:
                coefficients[where[p], k] += coef
        object.__setattr__(self, "_monomials", np.array(monomials, dtype=float).reshape(-1, 4))
        object.__setattr__(self, "_coefficients", coefficients)

    @property
    def n_features(self) -> int:
        """Number of weights."""
        return len(self._features)

    @property
    def dim(self) -> int:
        """The basis reads ``(e_x, e_y, g_x, g_y)``."""
        return 4

    def time_to_go(
        self, errors: np.ndarray, ground_velocities: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``tau``, ``dtau/de`` and ``dtau/dg``.

        Parameters
        ----------
        errors, ground_velocities : (N, 2) arrays

        Returns
        -------
        tau : (N,) array
        dtau_de, dtau_dg : (N, 2) arrays
            By implicit differentiation of the quartic; zero at the goal (``tau = 0``).
        """
        e, g = errors, ground_velocities
        c = self.energy_weight / self.rho
        a2 = 4 * c * np.sum(g * g, axis=-1)
        a1 = self.cross_coefficient * c * np.sum(e * g, axis=-1)
        a0 = 36 * c * np.sum(e * e, axis=-1)
        if a0.shape[0] <= 8:  # the per-step path of a controller: plain floats are faster
            hi = _bracket(a2, a1, a0)
            t = np.array(
                [
                    _quartic_root(p, q, r, b)
                    for p, q, r, b in zip(*(a.tolist() for a in (a2, a1, a0, hi)))
                ]
            )
        else:
            t = _quartic_roots(a2, a1, a0)
        slope = 4 * t**3 - 2 * a2 * t - a1
        ok = slope > 1e-300
        inv = np.where(ok, 1.0 / np.where(ok, slope, 1.0), 0.0)[:, None]
        dtau_de = c * (self.cross_coefficient * t[:, None] * g + 72 * e) * inv
        dtau_dg = c * (8 * t[:, None] ** 2 * g + self.cross_coefficient * t[:, None] * e) * inv
        return t, dtau_de, dtau_dg

    def evaluate(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Features and their gradients.

        Parameters
        ----------
        states : (N, 4) array
            ``(e_x, e_y, g_x, g_y)``.

        Returns
        -------
        psi : (N, n_features) array
        grad : (N, n_features, 4) array
            ``dpsi/d(e, g)``; the policy (eq. 20) reads the ``g`` part.

        Each state's row depends on that state alone (not on the others of the batch), to the
        bit.
        """
        _, psi, grad = self.evaluate_with_time(states)
        return psi, grad

    def evaluate_with_time(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`evaluate` and the time to go ``tau`` ``(N,)`` it computed on the way."""
        states = _check_states(states, 4)
        e, g = states[:, :2], states[:, 2:]
        tau, dtau_de, dtau_dg = self.time_to_go(e, g)
        tt = np.sqrt(tau**2 + self.tau_floor**2)
        ratio = (tau / tt)[:, None]
        dtt_de, dtt_dg = ratio * dtau_de, ratio * dtau_dg
        v = np.concatenate([e / tt[:, None] ** 2, g / tt[:, None]], axis=1)  # (xi, eta)
        n_states = states.shape[0]
        exps, coefs = self._monomials, self._coefficients  # (n_mono, 4), (n_mono, n_features)
        pw = v[:, None, :] ** exps[None]  # (N, n_mono, 4)
        mono = np.prod(pw, axis=2)
        lower = np.where(exps > 0, v[:, None, :] ** np.maximum(exps - 1, 0)[None], 0.0)
        others = np.prod(pw[:, :, _OTHERS], axis=3)  # (N, n_mono, 4): product over d' != d
        dmono = exps[None] * lower * others
        m = mono @ coefs
        dm = np.einsum("njd,jk->nkd", dmono, coefs)
        xi, eta = v[:, :2], v[:, 2:]
        m_xi, m_eta = dm[:, :, :2], dm[:, :, 2:]
        # d(tt m(e/tt^2, g/tt)) = m dtt + m_xi.(de/tt - 2 xi dtt) + tt m_eta.(dg/tt - eta dtt/tt)
        scale = m - 2 * np.einsum("nkd,nd->nk", m_xi, xi) - np.einsum("nkd,nd->nk", m_eta, eta)
        grad = np.empty((n_states, self.n_features, 4))
        grad[:, :, :2] = m_xi / tt[:, None, None] + scale[:, :, None] * dtt_de[:, None, :]
        grad[:, :, 2:] = m_eta + scale[:, :, None] * dtt_dg[:, None, :]
        return tau, tt[:, None] * m, grad

    def local_form(self, weights: np.ndarray) -> np.ndarray:
        """The quadratic part of ``sum_k w_k m_k`` in ``(xi_x, xi_y, eta_x, eta_y)``, ``(4, 4)``.

        Near the goal ``tau~ ~ tau_0`` and ``V ~ const + tau_0 v^T M v`` with
        ``v = (e / tau_0^2, g / tau_0)``: a positive definite ``M`` makes the learned value a
        local Lyapunov function about the goal (the premise of Theorem 1's argument).
        """
        w = np.asarray(weights, dtype=float)
        if w.shape != (self.n_features,):
            raise BasisError(f"weights must have shape ({self.n_features},); got {w.shape}")
        form = np.zeros((4, 4))
        for k, feature in enumerate(self._features):
            for coef, p in feature:
                if sum(p) != 2:
                    continue
                idx = [d for d in range(4) for _ in range(p[d])]
                i, j = idx
                form[i, j] += 0.5 * coef * w[k]
                form[j, i] += 0.5 * coef * w[k]
        return form

    def nominal_weights(self) -> np.ndarray:
        """Weights of ``rho tau + c_E (12|e|^2/tau^3 + 12 e.g/tau^2 + 4|g|^2/tau)``.

        The value of the unconstrained time-energy double integrator (exact for
        ``cross_coefficient = 24`` and no floor). From ``B_s``, ``P`` and ``rho`` only (never
        the wind): the learner's default prior (``IRLConfig.initial_policy = "nominal"``) and
        the centre of its ridge (``IRLConfig.prior_ridge``).
        """
        w = np.zeros(self.n_features)
        c = self.energy_weight
        if self.family in ("iso2", "iso4"):
            w[:4] = (self.rho, 12 * c, 12 * c, 4 * c)
        else:
            index = {name: k for k, name in enumerate(self.names)}
            w[0] = self.rho
            for a in ("x", "y"):
                w[index[f"xi_{a}*xi_{a}"]] = 12 * c
                w[index[f"xi_{a}*eta_{a}"]] = 12 * c
                w[index[f"eta_{a}*eta_{a}"]] = 4 * c
        return w


@dataclass(frozen=True)
class QuadraticBasis:
    """All quadratic monomials ``x_i x_j`` (``i <= j``) of a ``dim``-dimensional state.

    ``V = w^T psi = x^T P x`` exactly for symmetric ``P``; :meth:`to_matrix` recovers ``P``.
    """

    dim: int

    def __post_init__(self) -> None:
        if int(self.dim) != self.dim or self.dim < 1:
            raise BasisError(f"dim must be a positive integer; got {self.dim}")

    @property
    def n_features(self) -> int:
        """``dim (dim + 1) / 2``."""
        return self.dim * (self.dim + 1) // 2

    def _pairs(self) -> tuple[np.ndarray, np.ndarray]:
        return np.triu_indices(self.dim)

    def evaluate(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``psi (N, n_features)`` and ``dpsi/dx (N, n_features, dim)``."""
        x = _check_states(states, self.dim)
        i, j = self._pairs()
        psi = x[:, i] * x[:, j]
        grad = np.zeros((x.shape[0], len(i), self.dim))
        k = np.arange(len(i))
        grad[:, k, i] += x[:, j]
        grad[:, k, j] += x[:, i]
        return psi, grad

    def to_matrix(self, weights: np.ndarray) -> np.ndarray:
        """Symmetric ``P`` with ``w^T psi(x) = x^T P x``, ``(dim, dim)``."""
        i, j = self._pairs()
        p = np.zeros((self.dim, self.dim))
        w = np.asarray(weights, dtype=float)
        p[i, j] += np.where(i == j, w, w / 2)
        p[j, i] += np.where(i == j, 0.0, w / 2)
        return p

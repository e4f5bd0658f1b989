"""The shape functions of the paper's cost terms (eqs. 5-10), below both the problem and the cost.

* eq. 6, the saturation ``phi(xi) = U_M tanh(xi / U_M)`` (:func:`saturation`);
* eqs. 5 and 7, the non-quadratic input functional ``l(u)`` (:func:`input_cost_shape`,
  :func:`input_cost`) and eq. 8's least-squares weight ``R`` (:func:`fit_input_weight`);
* eqs. 9 and 10, the Gaussian repulsor ``f_R(d)`` and its ``(c, sigma)``
  (:func:`repulsor`, :func:`repulsor_parameters`).

Eqs. 8 and 10 are misprinted in the paper (see ``DESIGN.md``); ``form="paper"`` keeps the printed
forms.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from mtepp.errors import ProblemError

__all__ = [
    "Form",
    "fit_input_weight",
    "input_cost",
    "input_cost_shape",
    "repulsor",
    "repulsor_parameters",
    "repulsor_reach",
    "saturation",
]

Form = Literal["corrected", "paper"]


def saturation(xi: np.ndarray, input_bound: np.ndarray) -> np.ndarray:
    """``phi(xi) = U_M tanh(xi / U_M)``, the bounded odd function of eq. 6."""
    return input_bound * np.tanh(xi / input_bound)


def input_cost_shape(s: np.ndarray) -> np.ndarray:
    """``l(u) / U_M^2`` of eq. 7 as a function of ``s = u / U_M``.

    ``l(u) = 2 U_M u atanh(u/U_M) + U_M^2 ln(1 - u^2/U_M^2)
    = U_M^2 [(1+s) ln(1+s) + (1-s) ln(1-s)]``, finite (``2 ln 2``) at ``|s| = 1`` and
    infinite beyond.
    """
    s = np.asarray(s, dtype=float)
    return np.where(np.abs(s) > 1, np.inf, _x_log_x(1 + s) + _x_log_x(1 - s))


def _x_log_x(x: np.ndarray) -> np.ndarray:
    """``x ln x`` with its limit 0 at ``x = 0`` (nan for ``x < 0``: masked by the caller)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(x == 0, 0.0, x * np.log(x))


_SQUARE_FIT = 0.4797517963021557
"""``int_{-1}^{1} s^2 l(s) ds`` (``l`` = :func:`input_cost_shape`), by adaptive quadrature
(``scipy.integrate.quad``; a test recomputes it)."""
_SHAPE_NORM = 0.5786224886041147
"""``int_{-1}^{1} l(s)^2 ds``, likewise."""


def input_cost(inputs: np.ndarray, input_bound: np.ndarray, input_weight: np.ndarray) -> np.ndarray:
    """``Phi(U)`` of eqs. 5-7 per robot.

    Parameters
    ----------
    inputs : (..., n_robots, 2) array
    input_bound, input_weight : (n_robots, 2) arrays
        ``U_M`` and the diagonal of ``R``.

    Returns
    -------
    (..., n_robots) array
        ``sum over axes of R * l(u)``.
    """
    shape = input_cost_shape(np.asarray(inputs) / input_bound)
    return np.sum(input_weight * input_bound**2 * shape, axis=-1)


def fit_input_weight(energy_weight: np.ndarray, *, form: Form = "corrected") -> np.ndarray:
    """``R`` so that ``R l(u)`` fits ``P u^2`` in least squares over ``|u| <= U_M`` (eq. 8).

    The least-squares optimum is ``R = P int u^2 l du / int l^2 du`` and does not depend on
    ``U_M``; it gives ``R = 0.829`` for ``P = 1``, the paper's 0.83. The printed eq. 8 has an
    extra factor 2 in the denominator (``form="paper"``, giving 0.415).
    """
    numerator, denominator = _SQUARE_FIT, _SHAPE_NORM
    if form == "paper":
        denominator *= 2
    elif form != "corrected":
        raise ProblemError(f"form must be 'corrected' or 'paper'; got {form!r}")
    return np.asarray(energy_weight, dtype=float) * numerator / denominator


def repulsor_parameters(
    *, safety_distance: float, delta: float, kappa: tuple[float, float], form: Form = "corrected"
) -> tuple[float, float]:
    """Steepness ``c`` and range ``sigma`` of the repulsor so that eq. 9 holds.

    Solving ``f_R(r_s) = kappa_1`` and ``f_R(r_s + Delta) = kappa_2`` gives

    .. math::

        c = \\frac{\\ln(\\log_{\\kappa_1} \\kappa_2)}{2 \\ln(1 + \\Delta / r_s)}, \\qquad
        \\sigma = \\exp\\Big(\\ln r_s - \\frac{\\ln(-2 \\ln \\kappa_1)}{2c}\\Big).

    The printed eq. 10 has ``Delta / kappa_2`` for ``Delta / r_s`` (``form="paper"``). With
    ``kappa = (0.95, 0.2)``, ``r_s = 30``, ``Delta = 1`` the corrected form gives the paper's
    ``c = 52.5``, ``sigma = 30.66``.
    """
    kappa_1, kappa_2 = kappa
    if not 0 < kappa_2 < kappa_1 < 1:
        raise ProblemError(f"kappa must satisfy 0 < kappa_2 < kappa_1 < 1; got {kappa}")
    if form == "corrected":
        ratio = delta / safety_distance
    elif form == "paper":
        ratio = delta / kappa_2
    else:
        raise ProblemError(f"form must be 'corrected' or 'paper'; got {form!r}")
    c = np.log(np.log(kappa_2) / np.log(kappa_1)) / (2 * np.log1p(ratio))
    sigma = np.exp(np.log(safety_distance) - np.log(-2 * np.log(kappa_1)) / (2 * c))
    return float(c), float(sigma)


def repulsor(distance: np.ndarray, c: float, sigma: float) -> np.ndarray:
    """Gaussian repulsor of eq. 9 (section III-A.3).

    .. math::

        f_R(d) = \\exp\\big(-\\tfrac12 (d^2 / \\sigma^2)^c\\big) \\text{ for } d > 0,
        \\qquad f_R(d) = 1 \\text{ for } d \\le 0.

    ``d`` is the surface distance of a pair; ``d <= 0`` means the robots' surfaces touch or
    overlap, where the repulsor takes its maximum 1 (the formula gives ``1`` at ``d = 0``; for
    ``d < 0`` a non-integer power of the negative ratio would be NaN). The value is continuous
    at 0 and its derivative, ``-c (d/sigma)^(2c) f_R(d) / d`` for ``d > 0``, tends to 0 there
    for ``c > 1/2`` (the paper's ``c = 52.5``): finite everywhere.

    Parameters
    ----------
    distance : array
        Surface distances ``d`` (m), any shape.
    c, sigma : float
        Steepness and range (:func:`repulsor_parameters`).

    Returns
    -------
    array
        ``f_R(d)`` in ``[0, 1]``, the shape of ``distance``.
    """
    ratio = np.maximum(np.asarray(distance, dtype=float), 0.0) / sigma
    with np.errstate(over="ignore"):  # far pairs: ratio**(2c) = inf, f_R = 0 exactly
        return np.exp(-0.5 * ratio ** (2 * c))


_EXP_UNDERFLOW = 746.0
"""``exp(-x)`` is exactly 0.0 in double precision for ``x >= 746``."""


def repulsor_reach(c: float, sigma: float) -> float:
    """The surface distance beyond which :func:`repulsor` is exactly ``0.0`` in double
    precision (eq. 9): ``sigma (2 * 746)^(1 / (2c))``, where ``exp(-(d/sigma)^(2c) / 2)``
    underflows. Pairs farther apart add nothing to eq. 11's sum, so it may skip them.
    """
    return float(sigma * (2 * _EXP_UNDERFLOW) ** (1 / (2 * c)))

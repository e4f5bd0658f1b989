"""Team accounting of time (eq. 4 as printed): ``rho`` shared among the robots.

For the team cost ``rho max_i T_i + sum_i E_i`` the optimum has every robot arrive at the common
``T`` and, by the envelope theorem, ``rho = sum_i lambda_i`` with ``lambda_i = -dE_i/dT``. With the
basis's time-to-go quartic (:mod:`mtepp.irl.basis`) as the model of each robot,
``lambda_i(T) = c_E (4|g_i|^2 T^2 + kappa e_i.g_i T + 36|e_i|^2) / T^4``; ``T`` solves
``sum_i lambda_i(T) = rho`` by bisection. Each robot then learns with time weight ``lambda_i``.
"""

from __future__ import annotations

import numpy as np

from mtepp.problem import TeamProblem

__all__ = ["time_shares"]


def time_shares(
    problem: TeamProblem,
    errors: np.ndarray,
    ground: np.ndarray,
    cross_coefficient: float,
    *,
    bracket: tuple[float, float] = (1e-2, 1e4),
    bisections: int = 200,
    floor: float = 1e-3,
) -> tuple[np.ndarray, float]:
    """Each robot's share of ``rho`` and the common arrival time ``T``.

    Parameters
    ----------
    problem : TeamProblem
    errors, ground : (n_robots, 2) arrays
        ``e_i = L_i - L_if`` and the ground velocities ``g_i``.
    cross_coefficient : float
        ``kappa`` of the quartic.
    bracket : (float, float)
        Seconds, the bisection's initial ``[T_lo, T_hi]`` (bisected geometrically).
    bisections : int
        Bisection steps.
    floor : float
        ``lambda_i >= floor * rho``: every robot keeps some weight of time.

    Returns
    -------
    shares : (n_robots,) array
        ``lambda_i / sum_j lambda_j`` (sum 1).
    team_time : float
        ``T``, seconds.
    """
    c_e = float(np.mean(problem.input_weight / problem.input_gain**2))
    kappa = cross_coefficient

    def lam(t: float) -> np.ndarray:
        quad = (
            4 * np.sum(ground**2, axis=1) * t**2
            + kappa * np.sum(errors * ground, axis=1) * t
            + 36 * np.sum(errors**2, axis=1)
        )
        return np.maximum(c_e * quad / t**4, floor * problem.rho)

    lo, hi = bracket
    for _ in range(bisections):
        mid = np.sqrt(lo * hi)
        lo, hi = (mid, hi) if lam(mid).sum() > problem.rho else (lo, mid)
    shares = lam(hi) / problem.rho
    return shares / shares.sum(), float(hi)

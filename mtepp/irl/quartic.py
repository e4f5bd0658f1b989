"""The time to go of the basis (:mod:`mtepp.irl.basis`): the positive root of a quartic.

``tau`` solves ``t^4 - a2 t^2 - a1 t - a0 = 0`` (``a0, a2 >= 0``), by bracketed Newton from the
root of the quartic without its cross term. Two paths with the same arithmetic, step by step:
:func:`_quartic_roots` for many states (numpy) and :func:`_quartic_root` for one (plain floats,
faster for a handful of robots); both read the bracket of :func:`_bracket`, so they agree to the
bit, and each state stops at its own convergence, so a root never depends on the other states of
its batch.
"""

from __future__ import annotations

import math

import numpy as np

__all__: list[str] = []  # internals of mtepp.irl.basis


def _bracket(a2: np.ndarray, a1: np.ndarray, a0: np.ndarray) -> np.ndarray:
    """Fujiwara's bound on the quartic's positive root (the bracket's upper end), vectorised; both
    root paths read it, so that they agree to the bit.
    """
    return 2 * np.maximum(np.maximum(np.sqrt(a2), np.abs(a1) ** (1 / 3)), (a0 / 2) ** 0.25) + 1e-300


def _quartic_roots(a2: np.ndarray, a1: np.ndarray, a0: np.ndarray) -> np.ndarray:
    """Unique positive root of ``t^4 - a2 t^2 - a1 t - a0`` (``a0, a2 >= 0``), vectorised.

    Bracketed Newton: ``h(0) = -a0 <= 0`` and ``h > 0`` beyond Fujiwara's bound; the start is
    the closed-form root of ``t^4 = a2 t^2 + a0`` (the quartic without its cross term). Each
    state stops at its own convergence, with the arithmetic of :func:`_quartic_root` step by
    step, so a root does not depend on the other states of the batch and equals the scalar
    path's.
    """
    a2, a1, a0 = (np.asarray(a, dtype=float).ravel() for a in (a2, a1, a0))
    out = np.empty_like(a0)
    ids = np.arange(a0.size)
    lo = np.zeros_like(a0)
    hi = _bracket(a2, a1, a0)
    t = np.sqrt(0.5 * (a2 + np.sqrt(a2 * a2 + 4 * a0)))
    for _ in range(100):
        t2 = t * t
        h = t2 * t2 - a2 * t2 - a1 * t - a0
        lo = np.where(h <= 0, t, lo)
        hi = np.where(h >= 0, t, hi)
        slope = 4 * t2 * t - 2 * a2 * t - a1
        flat = slope == 0
        with np.errstate(divide="ignore", invalid="ignore"):
            t_new = np.where(flat, 0.5 * (lo + hi), t - h / np.where(flat, 1.0, slope))
        outside = ~((lo <= t_new) & (t_new <= hi))
        t_new = np.where(outside, 0.5 * (lo + hi), t_new)
        done = np.abs(t_new - t) <= 1e-12 * (1.0 + t)
        out[ids[done]] = t_new[done]
        keep = ~done
        if not np.any(keep):
            return out
        ids, t, lo, hi = ids[keep], t_new[keep], lo[keep], hi[keep]
        a2, a1, a0 = a2[keep], a1[keep], a0[keep]
    out[ids] = t
    return out


def _quartic_root(a2: float, a1: float, a0: float, hi: float) -> float:
    """:func:`_quartic_roots` for one state, in plain floats (``hi`` from :func:`_bracket`)."""
    lo = 0.0
    t = math.sqrt(0.5 * (a2 + math.sqrt(a2 * a2 + 4 * a0)))
    for _ in range(100):
        t2 = t * t
        h = t2 * t2 - a2 * t2 - a1 * t - a0
        if h <= 0:
            lo = t
        if h >= 0:
            hi = t
        slope = 4 * t2 * t - 2 * a2 * t - a1
        t_new = t - h / slope if slope != 0 else 0.5 * (lo + hi)
        if not lo <= t_new <= hi:
            t_new = 0.5 * (lo + hi)
        if abs(t_new - t) <= 1e-12 * (1.0 + t):
            return t_new
        t = t_new
    return t

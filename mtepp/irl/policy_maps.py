"""The policy maps of policy improvement (eq. 15/20) and their input costs (eqs. 5-7).

:class:`SaturatedPolicyMap` is the paper's bounded policy ``-phi(1/2 R^-1 B^T dV/dx)`` with the
cost ``Phi``; :class:`LinearPolicyMap` is the unbounded linear-quadratic case (the test against
the Riccati solution).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mtepp.shapes import input_cost, saturation

__all__ = ["LearnerError", "LinearPolicyMap", "SaturatedPolicyMap"]


class LearnerError(ValueError):
    """Invalid learner data or settings."""


@dataclass(frozen=True)
class SaturatedPolicyMap:
    """The bounded policy of eq. 15 and its cost ``Phi`` (eqs. 5-7).

    Parameters
    ----------
    input_bound : (n_u,) array
        ``U_M``.
    input_weight : (n_u,) array
        Diagonal of ``R``.
    """

    input_bound: np.ndarray
    input_weight: np.ndarray

    def __post_init__(self) -> None:
        for name in ("input_bound", "input_weight"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.ndim != 1 or not np.all(value > 0):
                raise LearnerError(f"{name} must be a 1-D array of positive numbers; got {value}")
            object.__setattr__(self, name, value)

    def inputs(self, b_grad: np.ndarray) -> np.ndarray:
        """``-phi(1/2 R^-1 B^T dV/dx)`` from ``B^T dV/dx (N, n_u)`` (eq. 15/20)."""
        return -saturation(0.5 * b_grad / self.input_weight, self.input_bound)

    def cost(self, inputs: np.ndarray) -> np.ndarray:
        """``Phi(u) (N,)``."""
        return input_cost(inputs, self.input_bound, self.input_weight)


@dataclass(frozen=True)
class LinearPolicyMap:
    """The unbounded linear-quadratic case: ``mu = -1/2 R^-1 B^T dV/dx``, cost ``u^T R u``."""

    input_weight: np.ndarray

    def __post_init__(self) -> None:
        r = np.atleast_2d(np.asarray(self.input_weight, dtype=float))
        if r.shape[0] != r.shape[1] or np.any(np.linalg.eigvalsh((r + r.T) / 2) <= 0):
            raise LearnerError(
                f"input_weight must be a symmetric positive definite matrix; got {r.tolist()}"
            )
        object.__setattr__(self, "input_weight", r)

    def inputs(self, b_grad: np.ndarray) -> np.ndarray:
        """``-1/2 R^-1 B^T dV/dx``."""
        return -0.5 * np.linalg.solve(self.input_weight, b_grad.T).T

    def cost(self, inputs: np.ndarray) -> np.ndarray:
        """``u^T R u``."""
        return np.einsum("ni,ij,nj->n", inputs, self.input_weight, inputs)

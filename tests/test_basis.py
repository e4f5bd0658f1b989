"""The value-function bases: gradients, the time to go, and the span of the nominal value."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from mtepp.irl.basis import BasisError, QuadraticBasis, TimeToGoBasis

FAMILIES = ("iso2", "iso4", "axis2")


def _states(rng: np.random.Generator, n: int = 60) -> np.ndarray:
    """Far-field, mid-field and near-goal ground-frame states (never exactly at the goal)."""
    scale_e = np.exp(rng.uniform(np.log(0.05), np.log(250), size=(n, 1)))
    scale_g = np.exp(rng.uniform(np.log(0.01), np.log(10), size=(n, 1)))
    return np.concatenate(
        [rng.normal(size=(n, 2)) * scale_e, rng.normal(size=(n, 2)) * scale_g], axis=1
    )


@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.parametrize("tau_floor", [0.5, 2.0])
def test_gradients_match_finite_differences(family: str, tau_floor: float) -> None:
    basis = TimeToGoBasis(family=family, tau_floor=tau_floor)
    z = _states(np.random.default_rng(0))
    psi, grad = basis.evaluate(z)
    assert psi.shape == (len(z), basis.n_features)
    assert grad.shape == (len(z), basis.n_features, 4)
    for d in range(4):
        h = 1e-6 * np.maximum(1.0, np.abs(z[:, d]))
        zp, zm = z.copy(), z.copy()
        zp[:, d] += h
        zm[:, d] -= h
        fd = (basis.evaluate(zp)[0] - basis.evaluate(zm)[0]) / (2 * h[:, None])
        scale = np.abs(grad[:, :, d]).max(axis=0) + 1e-8
        assert np.max(np.abs(fd - grad[:, :, d]) / scale) < 1e-5, (family, d)


def test_quadratic_basis_gradient_and_matrix() -> None:
    rng = np.random.default_rng(1)
    basis = QuadraticBasis(3)
    x = rng.normal(size=(20, 3))
    w = rng.normal(size=basis.n_features)
    psi, grad = basis.evaluate(x)
    p = basis.to_matrix(w)
    np.testing.assert_allclose(psi @ w, np.einsum("ni,ij,nj->n", x, p, x), rtol=1e-12)
    np.testing.assert_allclose(np.einsum("nkd,k->nd", grad, w), 2 * x @ p, rtol=1e-12)


def test_time_to_go_is_the_unique_positive_root() -> None:
    basis = TimeToGoBasis()
    rng = np.random.default_rng(2)
    z = _states(rng, 300)
    tau, _, _ = basis.time_to_go(z[:, :2], z[:, 2:])
    c = basis.energy_weight / basis.rho
    for k in range(len(z)):
        e, g = z[k, :2], z[k, 2:]
        roots = np.roots(
            [1, 0, -4 * c * g @ g, -basis.cross_coefficient * c * e @ g, -36 * c * e @ e]
        )
        positive = roots[(np.abs(roots.imag) < 1e-7 * np.abs(roots)) & (roots.real > 0)].real
        assert len(positive) == 1
        assert abs(positive[0] - tau[k]) < 1e-9 * positive[0]
    # the batch path and the per-state path agree
    single = np.array(
        [basis.time_to_go(z[k : k + 1, :2], z[k : k + 1, 2:])[0][0] for k in range(20)]
    )
    np.testing.assert_allclose(single, tau[:20], rtol=1e-12)


def test_time_to_go_is_homogeneous() -> None:
    """``tau(s^2 e, s g) = s tau(e, g)``: the double integrator's time scaling."""
    basis = TimeToGoBasis()
    z = _states(np.random.default_rng(3), 50)
    tau, _, _ = basis.time_to_go(z[:, :2], z[:, 2:])
    scaled, _, _ = basis.time_to_go(9 * z[:, :2], 3 * z[:, 2:])
    np.testing.assert_allclose(scaled, 3 * tau, rtol=1e-10)


def test_nominal_weights_span_the_unconstrained_optimum() -> None:
    """With the exact cross term and a negligible floor, iso2 holds V* of int(rho + c|a|^2)."""
    c = 0.8292
    rng = np.random.default_rng(4)
    for k in range(10):
        e = rng.normal(size=2) * 100
        g = rng.normal(size=2) * 2
        if e @ g < 0:  # the exact quartic has one root when the robot does not close in
            g = -g
        exact = TimeToGoBasis(tau_floor=1e-6, cross_coefficient=20.0)
        # the exact cross term 24 is refused by the guard (tau jumps when closing in); with
        # e.g >= 0 it still has a single positive root, so set it directly for this check
        object.__setattr__(exact, "cross_coefficient", 24.0)
        z = np.concatenate([e, g])[None]
        value = float(exact.evaluate(z)[0][0] @ exact.nominal_weights())

        def total(t: float, e=e, g=g) -> float:
            return t + c * (12 * e @ e / t**3 + 12 * e @ g / t**2 + 4 * g @ g / t)

        best = minimize_scalar(
            total, bounds=(0.1, 500), method="bounded", options={"xatol": 1e-10}
        ).fun
        assert abs(value - best) < 1e-6 * best, k


@pytest.mark.parametrize(
    "kwargs",
    [{"family": "cubic"}, {"tau_floor": 0.0}, {"cross_coefficient": 24.0}, {"energy_weight": -1.0}],
)
def test_invalid_settings_raise_basis_error(kwargs: dict) -> None:
    with pytest.raises(BasisError):
        TimeToGoBasis(**kwargs)


def test_wrong_state_shape_names_the_shape() -> None:
    with pytest.raises(BasisError, match=r"\(N, 4\)"):
        TimeToGoBasis().evaluate(np.zeros((3, 2)))


def test_local_form_of_the_nominal_value() -> None:
    basis = TimeToGoBasis()
    w = basis.nominal_weights()
    form = basis.local_form(w)
    c = basis.energy_weight
    expected = np.block(
        [[12 * c * np.eye(2), 6 * c * np.eye(2)], [6 * c * np.eye(2), 4 * c * np.eye(2)]]
    )
    np.testing.assert_allclose(form, expected)


def test_single_root_up_to_the_accepted_cross_coefficient() -> None:
    """The worst case e.g = -|e||g|: one positive root for kappa = 20, three for 24."""
    c = 0.8292

    def n_positive(kappa: float, g: float) -> int:
        roots = np.roots([1, 0, -4 * c * g**2, kappa * c * g, -36 * c])
        return int(np.sum((np.abs(roots.imag) < 1e-9 * np.abs(roots)) & (roots.real > 0)))

    speeds = np.geomspace(1e-2, 1e2, 2000)
    assert max(n_positive(20.0, g) for g in speeds) == 1
    assert max(n_positive(24.0, g) for g in speeds) == 3

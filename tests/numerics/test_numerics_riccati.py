"""One verified Riccati solver (numerics.factorization.solve_filter_riccati) and the lint rule that keeps
every Riccati solve going through it."""

from __future__ import annotations

import re

import numpy as np
import pytest
from package_scan import package_lines

from fdi_cli.errors import NumericsError
from fdi_cli.numerics.factorization import filter_riccati, solve_filter_riccati

DIRECT = re.compile(r"\b(solve_continuous_are|solve_discrete_are|care|dare)\s*\(|import\s.*\b(solve_continuous_are|"
                    r"solve_discrete_are)\b|control\.(care|dare)\b")


def test_no_riccati_solve_outside_the_verified_wrapper():
    found = [f"{rel}:{i}: {line.strip()}" for rel, i, line in package_lines(skip=("numerics/factorization.py",))
             if DIRECT.search(line.split("#")[0])]
    assert found == [], "solve Riccati equations with fdi_cli.numerics.factorization.solve_filter_riccati"


@pytest.mark.parametrize("discrete", [False, True])
def test_weights_form_equals_factor_form_and_verifies(discrete):
    rng = np.random.default_rng(3)
    A = rng.normal(size=(4, 4)) * (0.3 if discrete else 1.0)
    C, E, F = rng.normal(size=(2, 4)), rng.normal(size=(4, 3)), rng.normal(size=(2, 3))
    a = filter_riccati(A, C, E, F, discrete)
    b = solve_filter_riccati(A, C, E @ E.T, F @ F.T, E @ F.T, discrete)
    assert np.allclose(a.P, b.P) and np.allclose(a.L, b.L) and b.residual < 1e-10 and b.stability_margin > 0
    P = b.P
    if discrete:
        H = C @ P @ C.T + F @ F.T
        res = A @ P @ A.T - P + E @ E.T - (A @ P @ C.T + E @ F.T) @ np.linalg.solve(H, C @ P @ A.T + F @ E.T)
    else:
        res = A @ P + P @ A.T + E @ E.T - (P @ C.T + E @ F.T) @ np.linalg.solve(F @ F.T, C @ P + F @ E.T)
    assert np.linalg.norm(res) < 1e-8 * max(1.0, np.linalg.norm(P))


def test_undetectable_pair_is_refused():
    A = np.diag([1.0, -1.0])
    C = np.array([[0.0, 1.0]])
    with pytest.raises(NumericsError, match="stabilising"):
        solve_filter_riccati(A, C, np.eye(2), np.eye(1), None, False)


def test_singular_innovation_covariance_is_a_numerics_error():
    """Discrete time, no process noise (P = 0) and R of rank 1 < m: H = C P Cᵀ + R is singular; once a raw
    LinAlgError from inverting H (found on a user plant by tests/test_user_invariance.py, fid-optimal-h2)."""
    rng = np.random.default_rng(0)
    A = 0.5 * np.linalg.qr(rng.standard_normal((4, 4)))[0]
    with pytest.raises(NumericsError, match="innovation covariance"):
        solve_filter_riccati(A, rng.standard_normal((3, 4)), np.zeros((4, 4)), np.diag([1.0, 0.0, 0.0]), None, True)


@pytest.mark.parametrize("discrete", [False, True])
def test_output_units_do_not_make_a_weight_singular(discrete):
    """y → S y with S = diag(1e-3, 1e3, 1): R → S R S spans 1e12 but is as definite as before; the gain is
    L S⁻¹ (the same filter). The first singularity test of C P Cᵀ + R (λ_min/λ_max) refused this."""
    rng = np.random.default_rng(5)
    A = rng.normal(size=(4, 4)) * (0.3 if discrete else 1.0)
    C, E, F = rng.normal(size=(3, 4)), rng.normal(size=(4, 3)), 0.3 * rng.normal(size=(3, 3))
    S = np.array([1e-3, 1e3, 1.0])
    a = solve_filter_riccati(A, C, E @ E.T, F @ F.T, E @ F.T, discrete)
    b = solve_filter_riccati(A, S[:, None] * C, E @ E.T, (S[:, None] * F) @ (S[:, None] * F).T,
                             E @ (S[:, None] * F).T, discrete)
    np.testing.assert_allclose(b.L * S[None, :], a.L, rtol=1e-6, atol=1e-9 * np.abs(a.L).max())


def test_normalising_factor_of_a_weight_in_other_units():
    """V H Vᵀ = I for H = S H₀ S with S = diag(1e-4, 1e4, 1) (λ_min/λ_max ≈ 1e-17: refused as singular before
    the unit-diagonal scaling); the symmetric H^{−1/2} when the diagonal is constant."""
    from fdi_cli.numerics.factorization import inv_sqrt_psd

    rng = np.random.default_rng(2)
    M = rng.normal(size=(3, 3))
    H0 = M @ M.T + 0.5 * np.eye(3)
    S = np.array([1e-4, 1e4, 1.0])
    H = S[:, None] * H0 * S[None, :]
    V = inv_sqrt_psd(H)
    np.testing.assert_allclose(V @ H @ V.T, np.eye(3), atol=1e-10)
    W = inv_sqrt_psd(2.0 * np.eye(3) + 0.1)
    np.testing.assert_allclose(W, W.T, atol=1e-15)
    np.testing.assert_allclose(W @ W @ (2.0 * np.eye(3) + 0.1), np.eye(3), atol=1e-12)
    with pytest.raises(NumericsError, match="not positive definite"):
        inv_sqrt_psd(np.diag([1.0, 0.0]))

"""A certified γ must make its LMI hold strictly (analysis.brl.strict_input_weight): a solution that verifies only
within the relative tolerance lmi_verify_rtol can certify a γ below the true norm (a closed-loop discrete case of
the model-set audit certified ‖d → r‖∞ ≤ 1.000046 for a generator whose composed gain is 1.0161)."""

from __future__ import annotations

import numpy as np
import pytest

from fdi_cli.analysis.brl import brl_blocks, strict_input_weight
from fdi_cli.errors import NumericsError
from fdi_cli.numerics.lmi import verify_definite
from fdi_cli.numerics.norms import hinf_norm
from fdi_cli.numerics.statespace import SS


def _system(seed=0, n=4):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A *= 0.9 / max(abs(np.linalg.eigvals(A)))
    return SS(A, rng.standard_normal((n, 2)), rng.standard_normal((2, n)), 0.1 * rng.standard_normal((2, 2)), 1.0)


def _lyapunov_P(s: SS, weight: float = 2.0) -> np.ndarray:
    """P = Aᵀ P A + weight·CᵀC + I: a Lyapunov matrix with room for the output term of the BRL."""
    from scipy.linalg import solve_discrete_lyapunov

    return solve_discrete_lyapunov(s.A.T, weight * s.C.T @ s.C + np.eye(s.n))


def _smallest_g(M0, J) -> float:
    """The smallest g with λ_max(M0 − gJ) < 0, by bisection on the eigenvalues (independent of the Schur form)."""
    lo, hi = 0.0, 1.0
    while np.linalg.eigvalsh(M0 - hi * J)[-1] >= 0:
        lo, hi = hi, 2 * hi
    for _ in range(200):
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if np.linalg.eigvalsh(M0 - mid * J)[-1] < 0 else (mid, hi)
    return hi


def _M0(s: SS, P):
    return np.block(brl_blocks(P, P @ s.A, P @ s.B, s.C, s.D, 0.0, True, squared=True))


def test_a_point_within_the_tolerance_is_raised_until_the_lmi_holds_strictly():
    """For a fixed Lyapunov matrix P the BRL holds strictly for g > g* only; at g = g* (1 − 1e-9) the matrix has a
    positive eigenvalue and still passes verify_definite. strict_input_weight raises g to g* (found here by
    bisection), and the γ it certifies is ≥ the H∞ norm (Lemma 7.9)."""
    s = _system()
    P = _lyapunov_P(s)
    M0 = _M0(s, P)
    w = slice(2 * s.n, 2 * s.n + s.B.shape[1])
    J = np.zeros(M0.shape[0])
    J[w] = 1.0
    J = np.diag(J)
    gstar = _smallest_g(M0, J)
    g = gstar * (1 - 1e-9)
    assert np.linalg.eigvalsh(M0 - g * J)[-1] > 0  # not a proof of anything
    assert -1e-7 < verify_definite(M0 - g * J, "BRL", -1) < 0  # yet it "verifies"
    g2 = strict_input_weight(M0, w, g)
    assert np.linalg.eigvalsh(M0 - g2 * J)[-1] < 0
    assert gstar * (1 - 1e-9) <= g2 <= gstar * (1 + 1e-6)
    assert np.sqrt(g2) >= hinf_norm(s)
    assert strict_input_weight(M0, w, 4 * gstar) == 4 * gstar  # a strict point is kept


def test_a_lyapunov_matrix_that_fails_certifies_nothing():
    s = _system(1)
    P = _lyapunov_P(s, 0.0) * 1e-3  # too small for the output term: Aᵀ P A − P + CᵀC ⊀ 0
    w = slice(2 * s.n, 2 * s.n + s.B.shape[1])
    with pytest.raises(NumericsError, match="certifies no bound"):
        strict_input_weight(_M0(s, P), w, 1.0)


def test_the_gamma_form_is_raised_on_both_blocks_where_gamma_enters():
    """Lemma 8.2's γ-form (8.6): γ enters as −γI on the input and the output blocks; the index set of both (read off
    M(0) − M(1), as robust_polytopic._common_p_lmi does) is raised to the strict γ*, found by bisection."""
    s = _system(2)
    P = _lyapunov_P(s, 4.0)
    M0, M1 = (np.block(brl_blocks(P, P @ s.A, P @ s.B, s.C, s.D, g, True, squared=False)) for g in (0.0, 1.0))
    idx = np.flatnonzero(np.diag(M0 - M1) > 0.5)
    assert idx.size == s.B.shape[1] + s.C.shape[0]
    J = np.diag((np.diag(M0 - M1) > 0.5).astype(float))
    gstar = _smallest_g(M0, J)
    g2 = strict_input_weight(M0, idx, gstar * (1 - 1e-9))
    assert np.linalg.eigvalsh(M0 - g2 * J)[-1] < 0
    assert gstar * (1 - 1e-9) <= g2 <= gstar * (1 + 1e-6)
    assert g2 >= hinf_norm(s)  # Lemma 7.9 in the γ-form: γ itself bounds the norm

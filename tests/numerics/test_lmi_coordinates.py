"""The output-aware LMI coordinates (fdi_cli.numerics.lmi.brl_coordinates, system_coordinates)."""

from __future__ import annotations

import numpy as np

from fdi_cli.numerics.lmi import brl_coordinates, system_coordinates
from fdi_cli.numerics.statespace import SS


def _nearly_unobservable(rng):
    """4 states; the output sees state 1 only, states 2–4 drive it at 1e-4 and are driven by the input at 10."""
    A = np.diag([-1.0, -2.0, -0.5, -3.0]) + np.triu(0.3 * rng.standard_normal((4, 4)), 1)
    A[0, 1:] = 1e-4
    B = np.vstack([np.zeros((1, 2)), 10 * rng.standard_normal((3, 2))])
    C = np.array([[1.0, 0.0, 0.0, 0.0]])
    return SS(A, B, C, np.zeros((1, 2)))


def test_lemma_8_2_in_the_output_aware_coordinates_is_tight_and_well_conditioned():
    """Lemma 8.2 (one vertex: the BRL) solved in the coordinates of brl_coordinates at the exact H∞ norm returns γ
    within 1e-4 (relative) of the norm computed independently (Hamiltonian bisection), and T stays well
    conditioned (κ(T) ≤ 1/√brl_coordinates_reg · 10)."""
    from fdi_cli.analysis.robust_polytopic import robust_hinf_polytopic
    from fdi_cli.numerics.norms import hinf_norm

    s = _nearly_unobservable(np.random.default_rng(0))
    g = hinf_norm(s)
    T = brl_coordinates([s.A], [s.C], False, g)
    assert T is not None and np.linalg.cond(T) <= 1e3
    r = robust_hinf_polytopic([s], solvers=("IPM", "CLARABEL"))
    assert abs(r["gamma_lmi"] - g) <= 1e-4 * g
    assert np.min(np.linalg.eigvalsh((r["P"] + r["P"].T) / 2)) > 0


def test_unstable_centre_or_zero_output_falls_back():
    s = _nearly_unobservable(np.random.default_rng(1))
    assert brl_coordinates([-s.A], [s.C], False, 1.0) is None
    assert brl_coordinates([s.A], [0 * s.C], False, 1.0) is None
    T, out = system_coordinates([s], True, None)  # no gain level: the Lyapunov coordinates
    assert np.allclose(np.linalg.inv(T) @ s.A @ T, out[0].A)
    T, out = system_coordinates([s], False, 1.0)
    assert np.array_equal(T, np.eye(4))


def test_brl_coordinates_are_not_rescaled():
    """T maps the regularised gramian X of brl_coordinates to I (Tᵀ X T = I, not a multiple: at |det T| = 1 the
    Lyapunov matrix would sit near the geometric mean of X's eigenvalues, 1e-5 on the bench's error system, close to
    the LMIs' strictness margin). X is recomputed here from its definition."""
    from scipy.linalg import solve_continuous_lyapunov

    from fdi_cli.numerics.balancing import balance
    from fdi_cli.numerics.defaults import defaults

    s = _nearly_unobservable(np.random.default_rng(2))
    g = 3.0
    T = brl_coordinates([s.A], [s.C], False, g)
    t = balance(np.abs(s.A))[3]
    Ab, Cb = s.A * t[None, :] / t[:, None], s.C * t[None, :]
    Wo = solve_continuous_lyapunov(Ab.T, -Cb.T @ Cb) / g
    Xl = solve_continuous_lyapunov(Ab.T, -np.eye(4))
    X = Wo + defaults["brl_coordinates_reg"] * np.linalg.eigvalsh(Wo)[-1] * Xl / np.linalg.eigvalsh(Xl)[-1]
    Tb = np.linalg.inv(np.diag(t)) @ T  # T in the balanced coordinates
    assert np.allclose(Tb.T @ X @ Tb, np.eye(4), rtol=0, atol=1e-8)

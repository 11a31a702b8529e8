"""numerics.affine: the affine expressions of the LMIs evaluate like numpy, and an LMI solved through them (each
solver called directly) matches the same LMI solved through cvxpy and the H∞ norm it certifies."""

from __future__ import annotations

import numpy as np
import pytest

from fdi_cli.analysis.brl import I, bmat, brl_blocks, neg_def
from fdi_cli.numerics import affine as af


def _at(expr, values):
    for v, x in values.items():
        v.load(x)
    return expr.value


def test_expressions_evaluate_like_numpy():
    rng = np.random.default_rng(0)
    P, Y, g = af.Variable((3, 3), symmetric=True), af.Variable((3, 2)), af.Variable()
    A, C, K = rng.standard_normal((3, 3)), rng.standard_normal((2, 3)), rng.standard_normal((2, 4))
    xP, xY, xg = rng.standard_normal(P.size), rng.standard_normal(Y.size), rng.standard_normal(1)
    vals = {P: xP, Y: xY, g: xg}
    Pn = _at(P, vals)
    Yn, gn = Y.value, g.value
    assert np.allclose(Pn, Pn.T)
    expr = bmat([[P @ A + A.T @ P - Y @ C, Y @ K[:, :2]], [(Y @ K[:, :2]).T, -g * np.eye(2)]])
    ref = np.block([[Pn @ A + A.T @ Pn - Yn @ C, Yn @ K[:, :2]], [(Yn @ K[:, :2]).T, -gn * np.eye(2)]])
    assert np.allclose(expr.value, ref, rtol=1e-12, atol=1e-12)
    uneven = bmat([[P, np.zeros((3, 2))], [np.zeros((2, 1)), Y.T[:, :2], 2.0 * np.ones((2, 2))]])
    assert np.allclose(uneven.value, np.block([[Pn, np.zeros((3, 2))],
                                               [np.zeros((2, 1)), Yn.T[:, :2], 2.0 * np.ones((2, 2))]]))
    assert af.trace(P).value == pytest.approx(np.trace(Pn), rel=1e-12)


@pytest.mark.parametrize("solver", ["IPM", "CLARABEL", "SCS"])
def test_brl_through_the_direct_solvers_matches_cvxpy_and_the_norm(solver):
    import cvxpy as cp

    from fdi_cli.numerics.lmi import solve
    from fdi_cli.numerics.norms import hinf_norm
    from fdi_cli.numerics.statespace import SS

    rng = np.random.default_rng(1)
    n = 5
    A = rng.standard_normal((n, n))
    A -= (np.max(np.linalg.eigvals(A).real) + 1) * np.eye(n)
    B, C, D = rng.standard_normal((n, 2)), rng.standard_normal((3, n)), np.zeros((3, 2))
    out = {}
    for lib in (af, cp):
        P, g = lib.Variable((n, n), symmetric=True), lib.Variable()
        cons = [P >> 1e-8 * I(n), neg_def(bmat(brl_blocks(P, P @ A, P @ B, C, D, g, False, squared=False)), 1e-8)]
        out[lib] = solve(lib.Minimize(g), cons, solvers=[solver if lib is af or solver != "SCS" else "CLARABEL"]).value
    norm = hinf_norm(SS(A, B, C, D))
    rtol = 1e-4 if solver == "SCS" else 1e-6
    assert out[af] == pytest.approx(norm, rel=rtol) and out[af] == pytest.approx(out[cp], rel=rtol)

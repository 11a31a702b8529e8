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

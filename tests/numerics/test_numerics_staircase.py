"""Observability indices from the orthogonal staircase (fdi_cli.numerics.staircase.observability_staircase)
against plants whose indices are known by construction."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_plant

from fdi_cli.errors import NumericsError
from fdi_cli.numerics.parity import observability_indices
from fdi_cli.numerics.staircase import observability_staircase


def brunovsky_plant(chains, seed):
    """(A, C) with observability indices ``chains``: one integrator chain per output (observer
    Brunovsky form), then an output injection A + L C, a random similarity and a random output
    transformation (all three leave the indices unchanged). A is made stable-ish by the injection."""
    rng = np.random.default_rng(seed)
    n, m = sum(chains), len(chains)
    A0, C0 = np.zeros((n, n)), np.zeros((m, n))
    k = 0
    for i, c in enumerate(chains):
        C0[i, k] = 1.0
        A0[k:k + c - 1, k + 1:k + c] = np.eye(c - 1)
        k += c
    L = rng.standard_normal((n, m))
    A1 = A0 + L @ C0 - 0.5 * np.eye(n)  # a multiple of I is an output-independent shift: indices unchanged
    T = np.linalg.qr(rng.standard_normal((n, n)))[0] @ np.diag(rng.uniform(0.5, 2.0, n))
    A = np.linalg.solve(T, A1 @ T)
    C = rng.standard_normal((m, m)) @ C0 @ T
    return A, C


def expected(chains):
    rho = [sum(c > j for c in chains) for j in range(max(chains) + 1)]
    m = len(chains)
    return min(chains), max(chains), rho if rho[-1] == 0 else rho + [0], m


@pytest.mark.parametrize("chains", [[3], [2, 2, 1], [4, 1, 1], [20, 20, 20, 15, 15, 10], [40, 35, 35, 30, 30, 30]])
def test_indices_equal_the_brunovsky_chains(chains):
    A, C = brunovsky_plant(chains, seed=len(chains) + sum(chains))
    smin, smax, rho, _ = expected(chains)
    assert observability_staircase(A, C) == (smin, smax, rho)
    assert sum(observability_staircase(A, C)[2]) == A.shape[0]


def test_an_unobservable_part_is_not_counted():
    A, C = brunovsky_plant([3, 2], seed=1)
    n = A.shape[0]
    rng = np.random.default_rng(2)
    Au = np.block([[A, np.zeros((n, 2))], [rng.standard_normal((2, n)), np.diag([1.0, -3.0])]])
    Cu = np.hstack([C, np.zeros((2, 2))])
    Q = np.linalg.qr(rng.standard_normal((n + 2, n + 2)))[0]
    assert observability_staircase(Q.T @ Au @ Q, Cu @ Q) == (2, 3, [2, 2, 1, 0])


def test_agrees_with_the_parity_profile_where_that_is_sound():
    rng = np.random.default_rng(5)
    for n, m in [(3, 1), (5, 2), (10, 3), (6, 6), (12, 4)]:
        A, C = rng.standard_normal((n, n)), rng.standard_normal((m, n))
        assert observability_staircase(A, C) == observability_indices(A, C)


def test_large_random_plants_where_the_parity_profile_breaks():
    """The n = 100 random plant of bench/realsize.py: powers of A lose the rank profile of H_o,j (the
    parity route raises); the staircase gives the generic indices of a random observable pair
    (ρ_j = m while Σρ < n), which sum to n."""
    p = random_plant(np.random.default_rng(2116), n=100, m=6, ku=25, kd=2, kf=4, fault_kinds=["actuator"])
    A, C = p.A, p.C
    with pytest.raises(NumericsError):
        observability_indices(A, C)
    assert observability_staircase(A, C) == (16, 17, [6] * 16 + [4, 0])

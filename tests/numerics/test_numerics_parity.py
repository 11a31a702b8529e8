"""Parity matrices, observability indices and time scaling (Ding 2008 Sec. 5.6, 6.2.3; digest §0, Ex 6.3)."""
import numpy as np
import pytest

from fdi_cli.numerics.linalg import rank_info
from fdi_cli.numerics.parity import (
    markov_toeplitz,
    observability_indices,
    observability_matrix,
    parity_rank_test,
    parity_space,
    time_scale,
)

EHSA_A = np.array([[-884.67, 0, -3.06e5, 0, 0], [0, -3.6244e4, 0, 12.19e-4, -26.28], [1, 0, 0, 0, 0],
                   [0, -3.29e10, 5.02e12, 0, 0], [0, 1, 0, 0, 0]])
EHSA_B = np.array([[3.3973e4], [0], [0], [0], [0]])
EHSA_C = np.array([[0, 0, 0, 1, 0], [0, 0, 0, 0, 1.0]])
EHSA_Ed = np.array([[0], [-1 / 7], [0], [0], [0]])
EHSA_Ef = np.hstack([EHSA_B, np.zeros((5, 2))])
EHSA_Ff = np.hstack([np.zeros((2, 1)), np.eye(2)])
LIP_A = np.array([[0, 0, -1.95, 0], [0, 0, 0, 1.0], [0, -0.12864, -1.9148, -0.0082], [0, 21.4745, 26.31, -0.1362]])
LIP_C = np.eye(4)[:3]


def test_observability_matrix_blocks():
    rng = np.random.default_rng(0)
    A, C = rng.standard_normal((4, 4)), rng.standard_normal((2, 4))
    H = observability_matrix(A, C, 3)
    assert H.shape == (8, 4)
    np.testing.assert_allclose(H[6:8], C @ np.linalg.matrix_power(A, 3))


def test_markov_toeplitz_structure():
    rng = np.random.default_rng(1)
    A, B, C, D = (rng.standard_normal(s) for s in ((3, 3), (3, 2), (2, 3), (2, 2)))
    H = markov_toeplitz(A, B, C, D, 2)
    assert H.shape == (6, 6)
    blk = lambda i, j: H[2 * i:2 * i + 2, 2 * j:2 * j + 2]  # noqa: E731
    np.testing.assert_allclose(blk(0, 0), D)
    np.testing.assert_allclose(blk(2, 2), D)
    np.testing.assert_allclose(blk(1, 0), C @ B)
    np.testing.assert_allclose(blk(2, 0), C @ A @ B)
    np.testing.assert_allclose(blk(0, 1), 0)


def test_parity_relation_holds_on_a_simulated_trajectory():
    """y_s(k) = H_o x(k-s) + H_u u_s(k) for a discrete system (digest §0)."""
    rng = np.random.default_rng(2)
    A = rng.standard_normal((3, 3)) * 0.4
    B, C, D = rng.standard_normal((3, 1)), rng.standard_normal((2, 3)), rng.standard_normal((2, 1))
    s = 3
    x = rng.standard_normal(3)
    x0 = x.copy()
    us, ys = [], []
    for _ in range(s + 1):
        u = rng.standard_normal(1)
        ys.append(C @ x + D @ u)
        us.append(u)
        x = A @ x + B @ u
    lhs = np.concatenate(ys)
    rhs = observability_matrix(A, C, s) @ x0 + markov_toeplitz(A, B, C, D, s) @ np.concatenate(us)
    np.testing.assert_allclose(lhs, rhs, atol=1e-12)


def test_observability_indices_lip100_and_ehsa():
    assert observability_indices(LIP_A, LIP_C) == (1, 2, [3, 1, 0])
    smin, smax, rho = observability_indices(EHSA_A, EHSA_C)
    assert (smin, smax) == (2, 3)
    assert sum(rho) == 5


def test_ehsa_parity_rank_table_example_6_3():
    """Ding 2008 Ex 6.3 (digest: exactly these numbers with scaling; wrong without)."""
    table = {2: (6, 6), 3: (8, 7), 4: (10, 8)}
    for s, (rfod, rod) in table.items():
        t = parity_rank_test(EHSA_A, EHSA_C, EHSA_Ed, np.zeros((2, 1)), EHSA_Ef, EHSA_Ff, s)
        assert (t["rank_fod"], t["rank_od"]) == (rfod, rod), s
        assert t["solvable"] == (rfod > rod)
    # the pitfall: unscaled SVD ranks are wrong
    Ho = observability_matrix(EHSA_A, EHSA_C, 4)
    Hd = markov_toeplitz(EHSA_A, EHSA_Ed, EHSA_C, np.zeros((2, 1)), 4)
    assert rank_info(np.hstack([Ho, Hd]), 1e-8).rank != 8


@pytest.mark.parametrize("s", [3, 4])
def test_ehsa_decoupled_parity_vectors_map_back(s):
    V, info = parity_space(EHSA_A, EHSA_C, s, EHSA_Ed, np.zeros((2, 1)))
    assert V.shape[0] == (s + 1) * 2 - info.rank
    Ho = observability_matrix(EHSA_A, EHSA_C, s)
    Hd = markov_toeplitz(EHSA_A, EHSA_Ed, EHSA_C, np.zeros((2, 1)), s)
    for v in V:  # elementwise relative residual (columns differ by many decades)
        for M in (Ho, Hd):
            den = np.abs(v) @ np.abs(M)
            ok = den > 1e-8 * den.max()
            assert np.max(np.abs(v @ M)[ok] / den[ok]) < 1e-6


def test_time_scale_mapping():
    rng = np.random.default_rng(5)
    A = rng.standard_normal((4, 4)) * 1e4
    C = rng.standard_normal((2, 4))
    alpha, (Ah, Ch), sc = time_scale(A, C=C, balance=False)
    assert alpha == pytest.approx(np.max(np.abs(np.linalg.eigvals(A))))
    s = 3
    from fdi_cli.numerics.linalg import left_null_space

    Vh = left_null_space(observability_matrix(Ah, Ch, s))
    V = sc.unscale_parity(Vh, s)
    Ho = observability_matrix(A, C, s)
    assert np.abs(V @ Ho).max() < 1e-9 * (np.abs(V) @ np.abs(Ho)).max()


@pytest.mark.parametrize("seed", range(15))
def test_observability_indices_random(seed):
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(2, 9)), int(rng.integers(1, 4))
    A, C = rng.standard_normal((n, n)), rng.standard_normal((m, n))
    smin, smax, rho = observability_indices(A, C)
    assert sum(rho) == n  # generic: observable
    assert rho[0] == min(m, n)
    assert smin == next(j for j in range(n + 1) if rank_info(observability_matrix(A, C, j)).rank < m * (j + 1))

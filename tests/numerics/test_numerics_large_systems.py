"""The large-system routes of the frequency response (complex Schur form, SS.freqresp) and of the H∞
norm (ab13dd on the minimal realisation, hinf_norm) against the dense routes they replace at size."""

from __future__ import annotations

import numpy as np
import pytest

from fdi_cli.numerics.hinf_batch import hinf_norms
from fdi_cli.numerics.linalg import VALUES_ONLY_MIN_DIM, rank_info
from fdi_cli.numerics.norms import HINF_MINIMAL_ORDER, hinf_norm
from fdi_cli.numerics.statespace import SCHUR_RESOLVENT_ORDER, SS, schur_resolvent


@pytest.mark.parametrize("n,k,m", [(SCHUR_RESOLVENT_ORDER, 1, 6), (120, 3, 2)])
def test_schur_resolvent_equals_the_dense_solve(n, k, m):
    rng = np.random.default_rng(n)
    A = rng.standard_normal((n, n)) / np.sqrt(n) - np.eye(n)
    B, C = rng.standard_normal((n, k)), rng.standard_normal((m, n))
    p = 1j * np.logspace(-3, 3, 50)
    dense = C @ np.linalg.solve(p[:, None, None] * np.eye(n) - A, np.broadcast_to(B, (p.size, n, k)))
    assert np.abs(schur_resolvent(A, B, C, p) - dense).max() <= 1e-10 * np.abs(dense).max()
    assert np.abs(SS(A, B, C, np.zeros((m, k))).freqresp(p) - dense).max() <= 1e-10 * np.abs(dense).max()


def test_hinf_norm_of_a_non_minimal_realisation_at_size():
    """Order 30 + 40 uncontrollable + nothing unobservable: hinf_norm (reduced first, order ≥
    HINF_MINIMAL_ORDER) equals the batched Hamiltonian iteration on the minimal part to 1e-8 relative."""
    rng = np.random.default_rng(4)
    for _ in range(3):
        n = 30
        A = rng.standard_normal((n, n)) / np.sqrt(n) - 1.1 * np.eye(n)
        B, C = rng.standard_normal((n, 2)), rng.standard_normal((3, n))
        A2 = np.block([[A, rng.standard_normal((n, 40))], [np.zeros((40, n)), -np.diag(rng.uniform(1, 5, 40))]])
        big = SS(A2, np.vstack([B, np.zeros((40, 2))]), np.hstack([C, rng.standard_normal((3, 40))]), np.zeros((3, 2)))
        assert big.n >= HINF_MINIMAL_ORDER
        ref = hinf_norms(A[None], B[None], C[None], np.zeros((1, 3, 2)))[0]
        assert abs(hinf_norm(big) - ref) <= 1e-8 * ref


def test_rank_info_without_vectors_at_size():
    rng = np.random.default_rng(1)
    n = VALUES_ONLY_MIN_DIM + 10
    M = rng.standard_normal((n, 5)) @ rng.standard_normal((5, n + 3))  # rank 5
    info = rank_info(M, 1e-9)
    assert info.rank == 5 and np.allclose(info.singular_values, np.linalg.svd(M, compute_uv=False))


def test_cached_eigenvalues_and_balancing_are_the_uncached_results():
    """eigenvalues / diagonal_scaling are computed once per matrix content: bit for bit numpy's eigvals and
    scipy's matrix_balance, real when numpy's are real, and a fresh array each call (the cache's copy stays
    intact when a caller writes to the result)."""
    from scipy.linalg import matrix_balance

    from fdi_cli.numerics.balancing import diagonal_scaling
    from fdi_cli.numerics.statespace import eigenvalues

    rng = np.random.default_rng(16)
    A = rng.standard_normal((70, 70)) * np.logspace(-3, 3, 70)[:, None]
    for M in (A, np.asfortranarray(A), np.triu(A)):  # the triangular one has real eigenvalues
        ref = np.linalg.eigvals(M)
        first, again = eigenvalues(M), eigenvalues(M.copy())
        assert first.dtype == ref.dtype and np.array_equal(first, ref) and np.array_equal(again, ref)
        first[:] = 0
        assert np.array_equal(eigenvalues(M), ref)
        t = matrix_balance(M, permute=False, separate=True)[1][0]
        d = diagonal_scaling(M)
        assert np.array_equal(d, t)
        d[:] = 0
        assert np.array_equal(diagonal_scaling(M), t)
    assert eigenvalues(np.zeros((0, 0))).shape == (0,)
    assert np.array_equal(SS(A, np.ones((70, 1)), np.ones((1, 70)), np.zeros((1, 1))).poles(), np.linalg.eigvals(A))


def test_shared_freqresp_is_the_uncached_response():
    """shared_freqresp: bit for bit SS.freqresp, read-only, recomputed when any matrix, the time domain or the
    points change (a cache keyed on content, not on the object)."""
    from fdi_cli.numerics.statespace import shared_freqresp

    rng = np.random.default_rng(5)
    n = 50
    sys = SS(rng.standard_normal((n, n)) / np.sqrt(n) - np.eye(n), rng.standard_normal((n, 3)),
             rng.standard_normal((2, n)), rng.standard_normal((2, 3)))
    p = rng.standard_normal(8) + 1j * rng.uniform(0.1, 3, 8)
    ref = sys.freqresp(p)
    got = shared_freqresp(sys, p)
    assert np.array_equal(got, ref) and not got.flags.writeable
    assert np.array_equal(shared_freqresp(SS(sys.A.copy(), sys.B, sys.C, sys.D), p.copy()), ref)
    other = SS(sys.A, sys.B, 2 * sys.C, sys.D)
    assert np.array_equal(shared_freqresp(other, p), other.freqresp(p))
    assert np.array_equal(shared_freqresp(sys, p[:4]), sys.freqresp(p[:4]))
    sampled = SS(sys.A, sys.B, sys.C, sys.D, 0.1)
    z = np.exp(1j * np.linspace(0.1, 3, 5))
    assert np.array_equal(shared_freqresp(sampled, z), sampled.freqresp(z))


def test_json_of_arrays_equals_the_element_walk():
    """jsonable's whole-array path and finite_json's list path give what the element-wise walk gives: NaN →
    None, ±∞ → null listed under (negative_)infinite by JSON Pointer, ints and bools as they are."""
    from fdi_cli.report.jsonout import finite_json, jsonable

    M = np.arange(6.0).reshape(2, 3)
    assert jsonable(M) == [[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]] and type(jsonable(M)[0][0]) is float
    assert jsonable(np.array([1, 2])) == [1, 2] and jsonable(np.array([True, False])) == [True, False]
    assert jsonable(np.array([1.0, np.nan])) == [1.0, None]
    out = finite_json(jsonable({"A": np.array([[1.0, np.inf], [-np.inf, 2.0]]), "n": [1, True, None, "x"]}))
    assert out == {"A": [[1.0, None], [None, 2.0]], "n": [1, True, None, "x"], "infinite": ["/A/0/1"],
                   "negative_infinite": ["/A/1/0"]}

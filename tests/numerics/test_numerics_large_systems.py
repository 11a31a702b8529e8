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

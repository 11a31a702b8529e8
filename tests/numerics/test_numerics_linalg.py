"""Rank decisions and null spaces (fdi_cli.numerics.linalg)."""
import numpy as np
import pytest

from fdi_cli.numerics.linalg import RankInfo, left_null_space, null_space, rank_info


def test_rank_info_reports_deciding_numbers():
    M = np.diag([3.0, 2.0, 1e-20])
    r = rank_info(M)
    assert isinstance(r, RankInfo)
    assert r.rank == 2
    assert r.kept_min == pytest.approx(2.0)
    assert r.dropped_max == pytest.approx(1e-20)
    assert r.tol == pytest.approx(3 * np.finfo(float).eps * 3.0)
    assert r.to_dict()["rank"] == 2


def test_rank_info_explicit_rtol_and_zero_matrix():
    M = np.diag([1.0, 1e-6])
    assert rank_info(M).rank == 2
    assert rank_info(M, rtol=1e-5).rank == 1
    z = rank_info(np.zeros((3, 4)))
    assert z.rank == 0 and z.kept_min is None
    assert rank_info(np.zeros((0, 3))).rank == 0


@pytest.mark.parametrize("seed", range(20))
def test_null_spaces_of_planted_rank(seed):
    rng = np.random.default_rng(seed)
    p, q = rng.integers(1, 12, 2)
    r = int(rng.integers(0, min(p, q) + 1))
    M = rng.standard_normal((p, r)) @ rng.standard_normal((r, q)) * 10.0 ** rng.uniform(-5, 5)
    assert rank_info(M).rank == r
    N = left_null_space(M)
    V = null_space(M)
    assert N.shape == (p - r, p) and V.shape == (q, q - r)
    scale = max(np.abs(M).max(), 1e-300)
    assert np.abs(N @ M).max(initial=0) <= 1e-12 * scale
    assert np.abs(M @ V).max(initial=0) <= 1e-12 * scale
    np.testing.assert_allclose(N @ N.T, np.eye(p - r), atol=1e-12)
    np.testing.assert_allclose(V.T @ V, np.eye(q - r), atol=1e-12)


def test_complex_left_null_space():
    rng = np.random.default_rng(3)
    M = (rng.standard_normal((5, 2)) + 1j * rng.standard_normal((5, 2))) @ rng.standard_normal((2, 4))
    N = left_null_space(M)
    assert N.shape == (3, 5)
    assert np.abs(N @ M).max() < 1e-12 * np.abs(M).max()

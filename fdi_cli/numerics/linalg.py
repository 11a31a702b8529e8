"""Rank decisions and null spaces with relative, reported tolerances.

Every rank decision in fdi goes through :func:`rank_info`, so the deciding numbers (the smallest
singular value kept, the largest dropped, and the tolerance between them) can be reported next to
any structural verdict.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class RankInfo:
    """Outcome of a numerical rank decision.

    Attributes
    ----------
    rank : int
        Number of singular values above ``tol``.
    tol : float
        Absolute threshold used (``rtol * sigma_max``).
    singular_values : ndarray
        All singular values, descending.
    kept_min : float or None
        Smallest singular value counted in the rank (None if rank 0).
    dropped_max : float or None
        Largest singular value below the threshold (None if full rank).
    rtol : float
        The relative tolerance used.
    """

    rank: int
    tol: float
    singular_values: np.ndarray = field(repr=False)
    kept_min: float | None
    dropped_max: float | None
    rtol: float = 0.0

    @property
    def gap(self) -> float:
        """Ratio kept_min / dropped_max (inf when nothing was dropped, 0 when nothing kept)."""
        if self.dropped_max is None or self.dropped_max == 0.0:
            return float("inf") if self.kept_min is not None else 0.0
        if self.kept_min is None:
            return 0.0
        return float(self.kept_min / self.dropped_max)

    def to_dict(self) -> dict:
        """JSON-serialisable summary (singular values as a list)."""
        return {
            "rank": int(self.rank),
            "tol": float(self.tol),
            "rtol": float(self.rtol),
            "kept_min": None if self.kept_min is None else float(self.kept_min),
            "dropped_max": None if self.dropped_max is None else float(self.dropped_max),
            "singular_values": [float(s) for s in self.singular_values],
        }


def default_rtol(shape: tuple[int, ...]) -> float:
    """The default relative tolerance max(shape) * eps (as numpy.linalg.matrix_rank)."""
    return max(max(shape) if len(shape) else 1, 1) * np.finfo(float).eps


#: smallest dimension from which :func:`rank_info` computes the singular values without the vectors (a third
#: of the cost at the size of a large plant's system matrix; smaller matrices keep the with-vectors route)
VALUES_ONLY_MIN_DIM = 64


def _svd(M: np.ndarray, full: bool, vectors: bool = True):
    M = np.asarray(M)
    if not np.all(np.isfinite(M)):
        from fdi_cli.errors import NumericsError

        raise NumericsError("rank decision on a matrix with non-finite entries (nan/inf)")
    return np.linalg.svd(M, full_matrices=full) if vectors else np.linalg.svd(M, compute_uv=False)


def _decide(sv: np.ndarray, shape, rtol: float | None) -> RankInfo:
    rt = float(default_rtol(shape) if rtol is None else rtol)
    smax = float(sv[0]) if sv.size else 0.0
    tol = float(rt * smax)
    if smax == 0.0:
        r = 0
    else:
        r = int(np.sum(sv > tol))
    kept = float(sv[r - 1]) if r > 0 else None
    dropped = float(sv[r]) if r < sv.size else None
    return RankInfo(rank=r, tol=tol, singular_values=sv, kept_min=kept, dropped_max=dropped, rtol=rt)


def rank_info(M: np.ndarray, rtol: float | None = None) -> RankInfo:
    """Numerical rank of ``M`` with a relative tolerance, and the numbers that decided it.

    Parameters
    ----------
    M : array_like, shape (p, q)
        Real or complex matrix. Empty matrices have rank 0.
    rtol : float, optional
        Relative tolerance: singular values ``<= rtol * sigma_max`` are dropped. Default
        ``max(p, q) * eps``.

    Returns
    -------
    RankInfo
        rank, absolute tolerance, singular values, smallest kept and largest dropped value.

    Notes
    -----
    Rank decisions are only meaningful on well-scaled data; callers scale first (Ding 2008, Ding 2008, Sec. 4.1). A zero matrix has rank 0.
    """
    M = np.atleast_2d(np.asarray(M))
    if M.size == 0:
        return RankInfo(0, 0.0, np.zeros(0), None, None, float(default_rtol(M.shape) if rtol is None else rtol))
    sv = _svd(M, False)[1] if min(M.shape) < VALUES_ONLY_MIN_DIM else _svd(M, False, vectors=False)
    return _decide(sv, M.shape, rtol)


def null_space(M: np.ndarray, rtol: float | None = None) -> np.ndarray:
    """Orthonormal basis of the right null space: columns ``V`` with ``M @ V ≈ 0``.

    Parameters
    ----------
    M : array_like, shape (p, q)
    rtol : float, optional
        Relative tolerance as in :func:`rank_info`.

    Returns
    -------
    ndarray, shape (q, q - rank)
        Orthonormal columns (may have zero columns).
    """
    M = np.atleast_2d(np.asarray(M))
    q = M.shape[1]
    if M.size == 0:
        return np.eye(q, dtype=M.dtype if np.iscomplexobj(M) else float)
    _, sv, Vh = _svd(M, True)
    r = _decide(sv, M.shape, rtol).rank
    return Vh[r:, :].conj().T.copy()


def left_null_space(M: np.ndarray, rtol: float | None = None) -> np.ndarray:
    """Orthonormal basis of the left null space: rows ``N`` with ``N @ M ≈ 0``.

    This is the parity-space / decoupling kernel: e.g. the parity vectors v_s with
    v_s H_{o,s} = 0 (Ding 2008, Sec. 5.6, eq. 5.70), or the rows of the PUIDP solution
    (Ding 2008, Thm 6.2).

    Parameters
    ----------
    M : array_like, shape (p, q)
    rtol : float, optional
        Relative tolerance as in :func:`rank_info`.

    Returns
    -------
    ndarray, shape (p - rank, p)
        Orthonormal rows (k = p - rank may be 0).
    """
    M = np.atleast_2d(np.asarray(M))
    p = M.shape[0]
    if M.size == 0:
        return np.eye(p, dtype=M.dtype if np.iscomplexobj(M) else float)
    U, sv, _ = _svd(M, True)
    r = _decide(sv, M.shape, rtol).rank
    return U[:, r:].conj().T.copy()


def orth(M: np.ndarray, rtol: float | None = None) -> np.ndarray:
    """Orthonormal basis of the range of ``M`` (columns)."""
    M = np.atleast_2d(np.asarray(M))
    if M.size == 0:
        return np.zeros((M.shape[0], 0))
    U, sv, _ = _svd(M, False)
    r = _decide(sv, M.shape, rtol).rank
    return U[:, :r].copy()


def in_span(v: np.ndarray, M: np.ndarray, rtol: float | None = None) -> bool:
    """Whether the columns of ``v`` lie in the range of ``M`` (rank [M v] == rank M)."""
    v = np.atleast_2d(np.asarray(v))
    M = np.atleast_2d(np.asarray(M))
    if v.shape[0] != M.shape[0]:
        v = v.T
    return rank_info(np.hstack([M, v]), rtol).rank == rank_info(M, rtol).rank

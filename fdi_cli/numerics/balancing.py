"""State scalings that leave the transfer matrix unchanged: the one home of fdi's balancing.

* :func:`diagonal_scaling` / :func:`balance` / :func:`balance_ss` / :func:`balance_stack` — the diagonal
  similarity T = diag(t) of ``scipy.linalg.matrix_balance`` (no permutation). The t are powers of 2, so
  T⁻¹AT, T⁻¹B, CT are exact in floating point; used before rank decisions, Riccati and Lyapunov solves,
  frequency responses and the LMIs.
* :func:`system_balance` — the diagonal T balancing the compound matrix [A B; C 0] (SLICOT TB01ID), for
  the structural tests that look at B and C as well.
* :func:`gramian_balance` — internally balanced coordinates (equal, diagonal controllability and
  observability gramians) of a stable system, which make the Lyapunov matrices of the BRL/KYP-type LMIs
  well scaled. The one cut-off, the ``gramian_balance_rtol`` tolerance of :mod:`fdi_cli.numerics.defaults`
  (1e-8): a system whose Hankel singular values satisfy σ_min ≤ gramian_balance_rtol·σ_max is close to
  non-minimal, its balancing transformation would have a condition number above 1/√1e-8 = 10⁴, and it is
  left in the given coordinates.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.statespace import SS


def diagonal_scaling(A) -> np.ndarray:
    """The diagonal t of the similarity T = diag(t) balancing A (powers of 2; ones for an empty or zero A).

    Computed once per matrix content (the channels of one composed system and the norm's verifying sweep
    balance the same A): identical bytes give the identical LAPACK result.
    """
    A = np.ascontiguousarray(np.atleast_2d(np.asarray(A, dtype=float)))
    if A.shape[0] == 0 or not np.any(A):
        return np.ones(A.shape[0])
    return _balancing_diagonal(A.tobytes(), A.shape[0]).copy()


@lru_cache(maxsize=32)
def _balancing_diagonal(key: bytes, n: int) -> np.ndarray:
    from scipy.linalg import matrix_balance

    _, (t, _) = matrix_balance(np.frombuffer(key, dtype=float).reshape(n, n), permute=False, separate=True)
    return np.asarray(t, dtype=float)


def balance(A, B=None, C=None):
    """(T⁻¹AT, T⁻¹B, CT, t) with T = diag(t) from :func:`diagonal_scaling` (B, C may be None)."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0]
    t = diagonal_scaling(A)
    Ab = A * t[None, :] / t[:, None] if n else A
    Bb = None if B is None else np.asarray(B, dtype=float).reshape(n, -1) / t[:, None]
    Cb = None if C is None else np.asarray(C, dtype=float).reshape(-1, n) * t[None, :]
    return Ab, Bb, Cb, t


def balance_ss(sys: SS) -> SS:
    """The system in the coordinates of :func:`balance` (transfer unchanged)."""
    if sys.n == 0 or not np.any(sys.A):
        return sys
    A, B, C, _ = balance(sys.A, sys.B, sys.C)
    return SS(A, B, C, sys.D, sys.ts)


def balance_stack(A, B, C):
    """:func:`balance` of every system of a stack (shapes (S, n, n), (S, n, k), (S, m, n))."""
    t = np.stack([diagonal_scaling(a) for a in A])
    return A * t[:, None, :] / t[:, :, None], B / t[:, :, None], C * t[:, None, :]


def system_balance(A, B, C):
    """(T⁻¹AT, T⁻¹B, CT, t) with the diagonal T balancing [A B; C 0] (SLICOT TB01ID via slycot; the
    scaling of :func:`balance` when TB01ID returns no usable scale)."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0]
    B = np.asarray(B, dtype=float).reshape(n, -1)
    C = np.asarray(C, dtype=float).reshape(-1, n)
    if n == 0 or not (np.any(A) or np.any(B) or np.any(C)):
        return A, B, C, np.ones(n)
    from slycot import tb01id
    from slycot.exceptions import SlycotError

    m, p = max(B.shape[1], 1), max(C.shape[0], 1)
    Bp = B if B.shape[1] else np.zeros((n, 1))
    Cp = C if C.shape[0] else np.zeros((1, n))
    try:
        t = np.asarray(tb01id(n, m, p, 0.0, A.copy(), Bp.copy(), Cp.copy(), job="A")[-1], dtype=float)
    except (SlycotError, ValueError):
        return balance(A, B, C)
    if t.shape != (n,) or not np.all(np.isfinite(t)) or np.any(t <= 0):
        return balance(A, B, C)
    return A * t[None, :] / t[:, None], B / t[:, None], C * t[None, :], t


def psd_factor(M: np.ndarray) -> np.ndarray:
    """A factor F with F Fᵀ = M of a symmetric positive semidefinite M (its eigen-decomposition, negative rounding
    eigenvalues clipped to 0).

    Parameters
    ----------
    M : ndarray
        Symmetric positive semidefinite (n × n); only its symmetric part is used.

    Returns
    -------
    ndarray
        F (n × n).
    """
    w, U = np.linalg.eigh((M + M.T) / 2)
    return U * np.sqrt(np.clip(w, 0.0, None))[None, :]


def gramian_balance(A, B, C, discrete: bool):
    """Internally balanced (A, B, C) of a stable system (module docstring); the given coordinates when
    the system is close to non-minimal (Hankel singular values below ``gramian_balance_rtol`` relative) or a
    gramian cannot be computed."""
    from fdi_cli.numerics.timedomain import TimeDomain

    try:
        domain = TimeDomain.of(discrete)
        P, Q = domain.lyapunov(A, B @ B.T)[0], domain.lyapunov(A.T, C.T @ C)[0]
        R, L = psd_factor(P), psd_factor(Q)
        U, sv, Vt = np.linalg.svd(L.T @ R)
    except (np.linalg.LinAlgError, ValueError):
        return A, B, C
    if not sv.size or not np.all(np.isfinite(sv)) or sv[-1] <= defaults["gramian_balance_rtol"] * sv[0]:
        return A, B, C
    T = R @ Vt.T / np.sqrt(sv)[None, :]
    Ti = (U / np.sqrt(sv)[None, :]).T @ L.T
    if not np.all(np.isfinite(T)) or np.linalg.norm(Ti @ T - np.eye(A.shape[0])) > 1e-6:
        return A, B, C
    return Ti @ A @ T, Ti @ B, C @ T


__all__ = ["balance", "balance_ss", "balance_stack", "diagonal_scaling", "gramian_balance",
           "system_balance"]

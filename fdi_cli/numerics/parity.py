"""Parity-space matrices, observability indices and the scaling that makes them reliable.

Conventions (Ding 2008, Sec. 5.6.1, eqs. 5.84–5.91):

    y_s(k) = H_{o,s} x(k-s) + H_{u,s} u_s(k) + H_{d,s} d_s(k) + H_{f,s} f_s(k),
    H_{o,s} = [C; CA; ...; CA^s],
    H_{u,s}: block lower-triangular Toeplitz, block (i, j) = D (i = j), C A^{i-j-1} B (i > j), 0 (i < j).

Stiff plants (EHSA, |A| ~ 5e12, eigenvalues ~ 3.5e4) give wrong ranks unless the problem is scaled
first (Ex 6.2/6.3): diagonal state balancing T (right-multiplying H_{o,s} by a
regular matrix does not change its left null space), time scaling Â = A/α, Ê = E/α, and column
normalisation. Left null vectors of the scaled problem map back by v_{s,i} = α^{-i} v̂_{s,i}.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fdi_cli.numerics.balancing import diagonal_scaling
from fdi_cli.numerics.defaults import resolve
from fdi_cli.numerics.linalg import RankInfo, left_null_space, rank_info


def _as2d(M, rows: int | None = None, cols: int | None = None) -> np.ndarray:
    M = np.asarray(M, dtype=float)
    if M.ndim == 1:
        M = M.reshape(-1, 1) if rows is not None and M.size == rows else M.reshape(1, -1)
    if M.size == 0:
        M = np.zeros((rows if rows is not None else M.shape[0], cols if cols is not None else (M.shape[1] if M.ndim == 2 else 0)))
    return M


def observability_matrix(A, C, s: int) -> np.ndarray:
    """H_{o,s} = [C; CA; CA^2; ...; CA^s], shape ((s+1)m, n).

    Ding 2008, eq. (5.86).

    Parameters
    ----------
    A : (n, n) array
    C : (m, n) array
    s : int >= 0
        Parity order.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    C = np.atleast_2d(np.asarray(C, dtype=float))
    if s < 0:
        raise ValueError(f"parity order s must be >= 0, got {s}")  # programming error (caller)
    n = A.shape[0]
    C = C.reshape(-1, n) if n else C
    blocks = [C]
    for _ in range(s):
        blocks.append(blocks[-1] @ A)
    return np.vstack(blocks)


def markov_toeplitz(A, B, C, D, s: int) -> np.ndarray:
    """H_{u,s}: the block lower-triangular Toeplitz matrix of Markov parameters.

    Shape ((s+1)m, (s+1)k); block (i, j), i, j = 0..s, is D if i == j, C A^{i-j-1} B if i > j,
    and 0 if i < j (Ding 2008, eq. 5.87). Use (E_d, F_d) or (E_f, F_f) in
    place of (B, D) for H_{d,s}, H_{f,s}.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0]
    C = np.asarray(C, dtype=float).reshape(-1, n)
    m = C.shape[0]
    B = np.asarray(B, dtype=float)
    if B.ndim == 1:
        B = B.reshape(n, -1) if n else B.reshape(0, -1)
    k = B.shape[1] if B.ndim == 2 else 0
    D = np.asarray(D, dtype=float).reshape(m, k)
    if s < 0:
        raise ValueError(f"parity order s must be >= 0, got {s}")  # programming error (caller)
    markov = [D]
    X = B
    for _ in range(s):
        markov.append(C @ X)
        X = A @ X
    H = np.zeros(((s + 1) * m, (s + 1) * k))
    for i in range(s + 1):
        for j in range(i + 1):
            H[i * m:(i + 1) * m, j * k:(j + 1) * k] = markov[i - j]
    return H


# ---------------------------------------------------------------------------------------------
# scaling
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Scaling:
    """A diagonal state scaling T and a time scale α: Â = T^{-1} A T / α, Ê = T^{-1} E / α, Ĉ = C T.

    ``out`` is an optional diagonal output scaling S (Ĉ = S C T, F̂ = S F); left null vectors of the
    scaled parity matrices map back blockwise by v_{s,i} = α^{-i} v̂_{s,i} S.
    """

    alpha: float
    T: np.ndarray  # state scaling (diagonal entries)
    out: np.ndarray  # output scaling (diagonal entries)

    def unscale_parity(self, Vhat: np.ndarray, s: int) -> np.ndarray:
        """Map rows [v̂_0 ... v̂_s] of the scaled problem back: v_{s,i} = α^{-i} v̂_{s,i} S."""
        return unscale_parity_vectors(Vhat, self.alpha, s, self.out)


def time_scale(A, *inputs, C=None, alpha: float | None = None, balance: bool = True,
               output_scaling: bool = False, output_scales=None):
    """Time-scale (and optionally balance) a state-space model for rank and null-space work.

    Ding 2008 Sec. 5.5.3 / 6.2.3 with the scaling that stiff plants need (Ex 6.3):
    for EHSA α ≈ 1e4 (the spectral radius) gives the printed ranks, unscaled data do not.

    Parameters
    ----------
    A : (n, n) array
    *inputs : (n, k) arrays
        Input matrices (B, E_d, E_f, ...), each scaled as T^{-1} E / α.
    C : (m, n) array, optional
        Output matrix, scaled as S C T.
    alpha : float, optional
        Time scale; default: spectral radius of A, or ‖A‖ if that is 0 (nilpotent A), or 1.
    balance : bool
        Apply diagonal similarity balancing (:func:`fdi_cli.numerics.balancing.diagonal_scaling`).
    output_scaling : bool
        Also normalise the rows of C T to unit 2-norm (diagonal S).
    output_scales : array_like, optional
        With ``output_scaling``, the diagonal of S itself (m positive values) instead of the row norms of C T, which
        depend on the state coordinates: e.g. the inverse signal levels of the outputs, which do not.

    Returns
    -------
    alpha : float
    scaled : tuple
        (Â, Ê_1, ..., Ê_k[, Ĉ]) in the order given (Ĉ last if C was given).
    scaling : Scaling
        The transform, with :meth:`Scaling.unscale_parity` for the mapping back
        v_{s,i} = α^{-i} v̂_{s,i} (times S).
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0]
    t = diagonal_scaling(A) if balance else np.ones(n)
    Ab = (A * t[None, :]) / t[:, None] if n else A
    if alpha is None:
        rho = float(np.max(np.abs(np.linalg.eigvals(Ab)))) if n else 0.0
        if not np.isfinite(rho) or rho <= 0.0:
            rho = float(np.linalg.norm(Ab, 2)) if n else 0.0
        alpha = rho if rho > 0.0 else 1.0
    alpha = float(alpha)
    if alpha <= 0 or not np.isfinite(alpha):
        raise ValueError(f"time scale alpha must be positive and finite, got {alpha}")  # programming error (caller)
    scaled = [Ab / alpha]
    for E in inputs:
        E = np.asarray(E, dtype=float).reshape(n, -1) if n else np.zeros((0, np.asarray(E).reshape(0, -1).shape[1]))
        scaled.append(E / t[:, None] / alpha)
    out = np.ones(0)
    if C is not None:
        C = np.asarray(C, dtype=float).reshape(-1, n) if n else np.asarray(C, dtype=float).reshape(-1, 0)
        Cb = C * t[None, :]
        out = np.ones(C.shape[0])
        if output_scaling and output_scales is not None:
            out = np.asarray(output_scales, dtype=float).reshape(C.shape[0])
        elif output_scaling and n:
            nr = np.linalg.norm(Cb, axis=1)
            out = np.where(nr > 0, 1.0 / np.where(nr > 0, nr, 1.0), 1.0)
        scaled.append(Cb * out[:, None])
    return alpha, tuple(scaled), Scaling(alpha=alpha, T=t, out=out)


def unscale_parity_vectors(Vhat: np.ndarray, alpha: float, s: int, out: np.ndarray | None = None) -> np.ndarray:
    """v_{s,i} = α^{-i} v̂_{s,i} (·S), blockwise on rows [v̂_0 ... v̂_s] of width (s+1)m."""
    Vhat = np.atleast_2d(np.asarray(Vhat))
    m = Vhat.shape[1] // (s + 1)
    V = Vhat.copy()
    for i in range(s + 1):
        blk = V[:, i * m:(i + 1) * m] * alpha ** (-i)
        if out is not None and out.size:
            blk = blk * out[None, :]
        V[:, i * m:(i + 1) * m] = blk
    return V


def _normalise_columns(M: np.ndarray) -> np.ndarray:
    if M.size == 0:
        return M
    nc = np.linalg.norm(M, axis=0)
    keep = nc > 0
    return M[:, keep] / nc[keep]


def scaled_parity_matrices(A, C, s: int, blocks=(), alpha: float | None = None, output_scales=None):
    """Scaled H_{o,s} and H_{·,s} for the (E, F) pairs in ``blocks``.

    Returns (Ho_hat, [H_hat...], scaling). The scaled matrices equal
    diag(α^{-i} S) · H · (regular right factor), so ranks and (mapped) left null spaces agree with
    the unscaled ones. ``output_scales``: S (:func:`time_scale`; default the row norms of the balanced C).
    """
    Es = [np.asarray(E, dtype=float).reshape(np.atleast_2d(A).shape[0], -1) for E, _ in blocks]
    alpha, sc, scaling = time_scale(A, *Es, C=C, alpha=alpha, output_scaling=True, output_scales=output_scales)
    Ah, Ch = sc[0], sc[-1]
    Ho = observability_matrix(Ah, Ch, s)
    Hs = []
    for (_E, F), Eh in zip(blocks, sc[1:-1]):
        F = np.asarray(F, dtype=float).reshape(Ch.shape[0], -1)
        Fh = F * scaling.out[:, None]
        Hs.append(markov_toeplitz(Ah, Eh, Ch, Fh, s))
    return Ho, Hs, scaling


def observability_indices(A, C, rtol: float | None = None):
    """Observability indices via the basis-free rank increments.

    ρ_j = rank H_{o,j} − rank H_{o,j−1} (ρ_0 = rank C) is the number of indices σ_i > j;
    σ_min = smallest j with ρ_j < m (the minimum parity order), σ_max = smallest j with ρ_j = 0.
    Ranks are computed on the balanced, time-scaled, row-normalised problem (EHSA needs it).

    Parameters
    ----------
    A : (n, n), C : (m, n) arrays
    rtol : float, optional
        Relative rank tolerance on the scaled matrices (default: the ``rank_rtol`` tolerance of :mod:`fdi_cli.numerics.defaults`; eps-level tolerances are too tight once powers of A are formed).

    Returns
    -------
    sigma_min : int
    sigma_max : int
    rho : list of int
        ρ_0, ρ_1, ..., ρ_{σ_max} (the last one is 0). For an unobservable pair Σρ_j = rank of
        the observability matrix < n.

    Examples
    --------
    LIP100 (C = [I_3 0]) gives (1, 2, [3, 1, 0]); EHSA gives (2, 3, [2, 2, 1, 0]).
    """
    rt = resolve("rank_rtol", rtol)
    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0]
    C = np.asarray(C, dtype=float).reshape(-1, n) if n else np.asarray(C, dtype=float).reshape(-1, 0)
    m = C.shape[0]
    if m == 0:
        return 0, 0, [0]
    if n == 0:
        return 0, 0, [0]
    _, (Ah, Ch), _ = time_scale(A, C=C, output_scaling=True)
    # rank H_o,j(A − cI) = rank H_o,j(A) for every j (block-triangular regular factor); shifting by
    # the mean eigenvalue conditions sampled plants whose eigenvalues cluster near z = 1
    c = float(np.trace(Ah)) / n
    rho = float(np.max(np.abs(np.linalg.eigvals(Ah))))
    if rho > 0 and float(np.max(np.abs(np.linalg.eigvals(Ah - c * np.eye(n))))) < 0.5 * rho:
        Ah = Ah - c * np.eye(n)
    ranks = []
    rho = []
    Ho = Ch
    prev = 0
    for j in range(n + 1):
        if j > 0:
            Ho = np.vstack([Ho, Ho[-m:] @ Ah])
        r = rank_info(_normalise_columns(Ho), rt).rank
        ranks.append(r)
        rho.append(r - prev)
        prev = r
        if rho[-1] == 0:
            break
    # rank increments are non-increasing in exact arithmetic; enforce consistency of the profile
    for j in range(1, len(rho)):
        if rho[j] > rho[j - 1]:
            from fdi_cli.errors import NumericsError

            raise NumericsError(f"observability rank increments not monotone ({rho}); badly scaled (A, C)")
    if rho[-1] != 0:
        rho.append(0)
    sigma_min = next(j for j, r in enumerate(rho) if r < m)
    sigma_max = next(j for j, r in enumerate(rho) if r == 0)
    return int(sigma_min), int(sigma_max), [int(r) for r in rho]


def parity_space(A, C, s: int, Ed=None, Fd=None, rtol: float | None = None, output_scales=None):
    """Basis of the (d-decoupled) parity space P_s = {v_s : v_s [H_{o,s} H_{d,s}] = 0}.

    Ding 2008, eq. (5.89) and (6.11). Computed on the scaled problem and mapped back with
    v_{s,i} = α^{-i} v̂_{s,i} S; rows are a basis (not orthonormal after the mapping), each row
    normalised to unit 2-norm. With ``output_scales`` (S of :func:`time_scale`, e.g. inverse signal levels of the
    outputs, which do not depend on the state coordinates and follow the output units) the rows are left as mapped:
    orthonormal in that metric, so that the basis is the same up to an orthogonal factor however the plant is
    written. Returns (V, RankInfo of the scaled [H_o H_d]).
    """
    rt = resolve("rank_rtol", rtol)
    blocks = [] if Ed is None or np.asarray(Ed).size == 0 else [(Ed, Fd)]
    Ho, Hs, scaling = scaled_parity_matrices(A, C, s, blocks, output_scales=output_scales)
    M = _normalise_columns(np.hstack([Ho] + Hs))
    info = rank_info(M, rt)
    Nh = left_null_space(M, rt) if M.size else np.eye(Ho.shape[0])
    V = scaling.unscale_parity(Nh, s) if Nh.size else Nh
    if V.size and output_scales is None:
        V = V / np.linalg.norm(V, axis=1, keepdims=True)
    return V, info


def parity_rank_test(A, C, Ed, Fd, Ef, Ff, s: int, rtol: float | None = None) -> dict:
    """The parity decoupling test (6.12): rank[H_f H_o H_d] > rank[H_o H_d] at order s.

    Ding 2008, Sec. 6.2.3, eq. (6.12) / Algorithm 6.2, on the scaled problem.

    Returns
    -------
    dict with ``s``, ``rank_fod`` (rank[H_f H_o H_d]), ``rank_od`` (rank[H_o H_d]), ``solvable``,
    and the deciding numbers ``od`` / ``fod`` (RankInfo dicts: smallest kept, largest dropped).
    """
    rt = resolve("rank_rtol", rtol)
    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0]
    blocks = []
    Ed = np.zeros((n, 0)) if Ed is None else np.asarray(Ed, dtype=float).reshape(n, -1)
    Ef = np.asarray(Ef, dtype=float).reshape(n, -1)
    m = np.asarray(C).reshape(-1, n).shape[0] if n else np.asarray(C).shape[0]
    Fd = np.zeros((m, Ed.shape[1])) if Fd is None else Fd
    blocks = [(Ed, Fd), (Ef, Ff)]
    Ho, (Hd, Hf), _ = scaled_parity_matrices(A, C, s, blocks)
    od = rank_info(_normalise_columns(np.hstack([Ho, Hd])), rt)
    fod = rank_info(_normalise_columns(np.hstack([Hf, Ho, Hd])), rt)
    return {"s": int(s), "rank_fod": fod.rank, "rank_od": od.rank, "solvable": fod.rank > od.rank,
            "od": od.to_dict(), "fod": fod.to_dict()}


__all__ = [
    "RankInfo", "Scaling", "markov_toeplitz", "observability_indices",
    "observability_matrix", "parity_rank_test", "parity_space", "scaled_parity_matrices",
    "time_scale", "unscale_parity_vectors",
]

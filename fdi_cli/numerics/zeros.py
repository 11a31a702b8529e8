"""Normal rank of transfer matrices and invariant zeros.

Normal rank (Ding 2008, Sec. 4.1): the rank of G(p) at almost every p. It is
computed on a scaled copy of the realisation (balancing, time scaling p = α p̂, row/column
normalisation) at several random complex points, and cross-checked with the Rosenbrock identity
rank [A − pI, B; C, D] = n + rank G(p) (p not a pole). EHSA gives rank 3 instead of 7 without the
scaling.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fdi_cli.errors import NumericsError
from fdi_cli.numerics.balancing import system_balance
from fdi_cli.numerics.defaults import resolve
from fdi_cli.numerics.linalg import rank_info
from fdi_cli.numerics.statespace import SS, eigenvalues


def _as_abcd(sys):
    if isinstance(sys, SS):
        return sys.A, sys.B, sys.C, sys.D
    A, B, C, D = sys
    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0] if A.size else 0
    D = np.atleast_2d(np.asarray(D, dtype=float))
    if n == 0:
        return np.zeros((0, 0)), np.zeros((0, D.shape[1])), np.zeros((D.shape[0], 0)), D
    B = np.asarray(B, dtype=float).reshape(n, -1)
    C = np.asarray(C, dtype=float).reshape(-1, n)
    return A, B, C, D.reshape(C.shape[0], B.shape[1])


@dataclass(frozen=True)
class ScaledRealisation:
    """Â = T⁻¹AT/α, B̂ = T⁻¹B/α, Ĉ = S C T, D̂ = S D with p = α p̂ (transfer: Ĝ(p̂) = S G(α p̂))."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    alpha: float
    t: np.ndarray
    out: np.ndarray


def scale_realisation(A, B, C, D) -> ScaledRealisation:
    """Balance, time-scale by the spectral radius and normalise output rows."""
    A, B, C, D = _as_abcd((A, B, C, D))
    n = A.shape[0]
    Ab, Bb, Cb, t = system_balance(A, B, C)
    rho = float(np.max(np.abs(eigenvalues(Ab)))) if n else 0.0
    if not np.isfinite(rho) or rho <= 0:
        rho = float(np.linalg.norm(Ab, 2)) if n else 0.0
    alpha = rho if rho > 0 else 1.0
    Ah, Bh = Ab / alpha, Bb / alpha
    # output scaling: each output row of C T (or of D where C T has a zero row) to unit norm
    nr = np.linalg.norm(Cb, axis=1) if n else np.zeros(D.shape[0])
    nd = np.linalg.norm(D, axis=1) if D.size else np.zeros(D.shape[0])
    nr = np.where(nr > 0, nr, nd)
    out = np.where(nr > 0, 1.0 / np.where(nr > 0, nr, 1.0), 1.0)
    return ScaledRealisation(Ah, Bh, Cb * out[:, None], D * out[:, None], alpha, t, out)


def _colnorm(M: np.ndarray) -> np.ndarray:
    if M.size == 0:
        return M
    nc = np.linalg.norm(M, axis=0)
    keep = nc > 0
    return M[:, keep] / nc[keep]


def random_points(k: int, seed: int = 0, discrete: bool = False) -> np.ndarray:
    """k random complex points of magnitude in [0.5, 2] off the real axis (scaled p̂ plane)."""
    rng = np.random.default_rng(seed)
    r = rng.uniform(0.5, 2.0, k)
    th = rng.uniform(0.15, np.pi - 0.15, k) * rng.choice([-1, 1], k)
    return r * np.exp(1j * th)


@dataclass(frozen=True)
class NormalRank:
    """Normal rank with the numbers that decided it (RankInfo-like).

    ``kept_min`` / ``dropped_max`` and ``tol`` refer to the scaled Rosenbrock matrix at the point
    where the rank is attained; ``direct_ranks`` are the ranks of the evaluated G(p̂_k).
    """

    rank: int
    tol: float
    rtol: float
    singular_values: np.ndarray = field(repr=False)
    kept_min: float | None
    dropped_max: float | None
    n: int
    rosenbrock_rank: int
    direct_ranks: tuple[int, ...]
    points: tuple[complex, ...] = field(repr=False)
    alpha: float = 1.0

    def to_dict(self) -> dict:
        return {
            "rank": int(self.rank), "rosenbrock_rank": int(self.rosenbrock_rank), "n": int(self.n),
            "rtol": float(self.rtol), "tol": float(self.tol),
            "kept_min": None if self.kept_min is None else float(self.kept_min),
            "dropped_max": None if self.dropped_max is None else float(self.dropped_max),
            "direct_ranks": [int(r) for r in self.direct_ranks], "alpha": float(self.alpha),
            "points": [[float(p.real), float(p.imag)] for p in self.points],
        }


def normal_rank(sys, rtol: float | None = None, points: int = 5, seed: int = 0) -> NormalRank:
    """Normal rank of G(p) = C(pI − A)⁻¹B + D (continuous or discrete alike).

    Ding 2008, Sec. 4.1 and Thm 6.2 (Rosenbrock system matrix).

    Parameters
    ----------
    sys : SS or tuple (A, B, C, D)
    rtol : float, optional
        Relative tolerance of the SVD rank decisions on the scaled data (default 1e-9).
    points : int
        Number of random complex evaluation points.
    seed : int
        Seed of the evaluation points.

    Returns
    -------
    NormalRank
        rank = max_k rank G(p_k); cross-checked against max_k rank R(p_k) − n with the Rosenbrock
        matrix R(p) = [Â − p̂I, B̂; Ĉ, D̂] (columns normalised). Disagreement raises NumericsError.
    """
    rt = float(resolve("rank_rtol", rtol))
    A, B, C, D = _as_abcd(sys)
    n = A.shape[0]
    sr = scale_realisation(A, B, C, D)
    pts = random_points(points, seed)
    best = None
    ros_ranks, dir_ranks = [], []
    for p in pts:
        if n:
            R = np.block([[sr.A - p * np.eye(n), sr.B], [sr.C, sr.D]])
            info = rank_info(_colnorm(R), rt)
            G = sr.C @ np.linalg.solve(p * np.eye(n) - sr.A, sr.B) + sr.D
        else:
            info = rank_info(_colnorm(sr.D.astype(complex)), rt)
            G = sr.D
        ros_ranks.append(info.rank - n)
        Gn = G.copy()
        if Gn.size:
            nr = np.linalg.norm(Gn, axis=1)
            Gn = Gn[nr > 0] / nr[nr > 0, None] if np.any(nr > 0) else Gn[:0]
        dir_ranks.append(rank_info(_colnorm(Gn), rt).rank if Gn.size else 0)
        if best is None or info.rank > best.rank:
            best = info
    r_ros = max(ros_ranks) if ros_ranks else 0
    r_dir = max(dir_ranks) if dir_ranks else 0
    if r_ros != r_dir:
        raise NumericsError(
            f"normal rank: Rosenbrock rank - n = {r_ros} disagrees with rank G(p) = {r_dir} at random points "
            f"(rtol {rt:g}); the realisation is badly scaled — try a different rtol"
        )
    return NormalRank(rank=r_ros, tol=best.tol, rtol=rt, singular_values=best.singular_values,
                      kept_min=best.kept_min, dropped_max=best.dropped_max, n=n, rosenbrock_rank=r_ros + n,
                      direct_ranks=tuple(dir_ranks), points=tuple(complex(p * sr.alpha) for p in pts),
                      alpha=sr.alpha)


def invariant_zeros(A, B, C, D, rtol: float | None = None) -> np.ndarray:
    """Finite invariant zeros of (A, B, C, D): the finite generalised eigenvalues of the Rosenbrock
    pencil [A − λI, B; C, D] (Ding 2008, Sec. 6.4, Cor. 6.2–6.6), computed on the balanced,
    time-scaled realisation and mapped back (λ = α λ̂).

    Non-square systems use slycot ``ab08nd`` (staircase reduction to a regular pencil); square ones
    fall back to the QZ algorithm if slycot is unavailable. These are zeros of the given realisation
    (decoupling zeros included): call on a minimal realisation for transmission zeros
    (:func:`transmission_zeros`).
    """
    A, B, C, D = _as_abcd((A, B, C, D))
    n = A.shape[0]
    if n == 0:
        return np.zeros(0, dtype=complex)
    sr = scale_realisation(A, B, C, D)
    # undo the output scaling's effect: zeros are invariant under it
    try:
        from slycot import ab08nd

        m, p = B.shape[1], C.shape[0]
        tol = 0.0 if rtol is None else float(rtol)
        out = ab08nd(n, m, p, sr.A, sr.B, sr.C, sr.D, equil="S", tol=tol)
        nu, Af, Bf = out[0], out[8], out[9]
        if nu == 0:
            return np.zeros(0, dtype=complex)
        from scipy.linalg import eigvals

        z = eigvals(Af[:nu, :nu], Bf[:nu, :nu])
    except ImportError:
        if B.shape[1] != C.shape[0]:
            raise NumericsError("invariant zeros of a non-square system need slycot (ab08nd)") from None
        from scipy.linalg import eigvals

        m = B.shape[1]
        M = np.block([[sr.A, sr.B], [sr.C, sr.D]])
        N = np.zeros_like(M)
        N[:n, :n] = np.eye(n)
        z = eigvals(M, N)
    z = z[np.isfinite(z)]
    z = z[np.abs(z) < 1e12]
    return np.sort_complex(z * sr.alpha)


def minimal_realisation(A, B, C, D, tol: float | None = None):
    """A minimal realisation (slycot tb01pd, as ``control.minreal`` calls it) of the scaled system, mapped back.

    Returns (A, B, C, D) in the *scaled* coordinates re-expanded by α (state basis changed).
    """
    A, B, C, D = _as_abcd((A, B, C, D))
    n = A.shape[0]
    if n == 0:
        return A, B, C, D
    sr = scale_realisation(A, B, C, D)
    from slycot import tb01pd  # directly: importing python-control costs seconds

    Bn = np.linalg.norm(sr.B) or 1.0
    Cn = np.linalg.norm(sr.C) or 1.0
    if not np.any(sr.B) or not np.any(sr.C):
        return np.zeros((0, 0)), np.zeros((0, B.shape[1])), np.zeros((C.shape[0], 0)), D
    m, p = sr.B.shape[1], sr.C.shape[0]
    Bw = np.zeros((n, max(m, p)))
    Bw[:, :m] = sr.B / Bn
    Cw = np.zeros((max(m, p), n))
    Cw[:p, :] = sr.C / Cn
    Ar, Br, Cr, nr = tb01pd(n, m, p, np.array(sr.A, dtype=float), Bw, Cw, tol=1e-9 if tol is None else tol)
    Am, Bm, Cm = Ar[:nr, :nr], Br[:nr, :m], Cr[:p, :nr]
    # map back: A = α Â, B = α B̂ (state basis: anything), C with output unscaling
    return Am * sr.alpha, Bm * Bn * sr.alpha, (Cm * Cn) / sr.out[:, None], D


def transmission_zeros(A, B, C, D) -> np.ndarray:
    """Invariant zeros of the minimal realisation (minimal realisation before the zero tests)."""
    Am, Bm, Cm, Dm = minimal_realisation(A, B, C, D)
    if Am.shape[0] == 0:
        return np.zeros(0, dtype=complex)
    return invariant_zeros(Am, Bm, Cm, Dm)


__all__ = ["NormalRank", "invariant_zeros", "minimal_realisation",
           "normal_rank", "random_points", "scale_realisation", "transmission_zeros"]

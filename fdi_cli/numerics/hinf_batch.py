"""H∞ norms of many systems at once: a vectorised Boyd–Balakrishnan / Bruinsma–Steinbuch iteration.

For a stack of S stable systems (A_s, B_s, C_s, D_s) of one size, :func:`hinf_norms` returns
‖C_s(pI − A_s)⁻¹B_s + D_s‖∞ to the relative tolerance ``rtol`` (an upper bound within 2·rtol of the
norm; inf for an unstable system). It is the iteration of
:func:`fdi_cli.numerics.norms.hinf_norm`'s exact fallback, run on all systems together:

1. a lower bound γ from σ_max at ω = 0, at ω = ∞ (‖D‖), on a common log grid and at the pole
   frequencies |λ_i| and |Im λ_i| of each system (where lightly damped peaks are);
2. H(γ') with γ' = γ(1 + 2·rtol) has no imaginary-axis eigenvalue ⇔ γ' exceeds the norm; otherwise
   σ_max at the midpoints of the imaginary-axis intervals raises γ, and the step repeats.

Every step is one batched eigenvalue call on (S, 2n, 2n) Hamiltonians and one batched evaluation of
the transfer matrices, so the cost grows with S like a frequency sweep of a few dozen points, with
the answer of the exact method. Discrete systems are mapped by the bilinear transform, which keeps
the H∞ norm and stability. (Boyd, Balakrishnan & Kabamba 1989; Bruinsma & Steinbuch 1990; the H∞
norm of Ding 2008, Sec. 2.1.)
"""

from __future__ import annotations

import numpy as np

from fdi_cli.errors import NumericsError
from fdi_cli.numerics.balancing import balance_stack
from fdi_cli.numerics.defaults import defaults, resolve
from fdi_cli.numerics.stability import is_stable


def bilinear_matrices(A, B, C, D):
    """Bilinear map z = (1 + s)/(1 − s) of (A, B, C, D), one system or a stack (…, n, n): the continuous-time
    matrices with the same H∞ norm and stability (needs no pole at z = −1)."""
    n = A.shape[-1]
    M = np.linalg.inv(np.eye(n) + A)
    return (A - np.eye(n)) @ M, np.sqrt(2.0) * M @ B, np.sqrt(2.0) * C @ M, D - C @ M @ B


#: Complex entries of the resolvent stack evaluated at once (memory ≈ 16 bytes each).
_CHUNK_ENTRIES = 2_000_000


def _sigma_max(A, B, C, D, w):
    """σ_max(G_s(jω_sk)) for systems s and frequencies w (S, K) → (S, K), in chunks of systems."""
    S, n = A.shape[0], A.shape[-1]
    step = max(1, _CHUNK_ENTRIES // max(1, w.shape[1] * n * max(n, B.shape[2])))
    out = np.empty(w.shape)
    for i in range(0, S, step):
        sl = slice(i, i + step)
        M = 1j * w[sl, :, None, None] * np.eye(n) - A[sl, None]
        Bs = np.broadcast_to(B[sl, None], M.shape[:2] + B.shape[1:]).astype(complex)
        G = C[sl, None] @ np.linalg.solve(M, Bs) + D[sl, None]
        out[sl] = np.linalg.svd(G, compute_uv=False)[..., 0]
    return out


def _lower_bound(A, B, C, D, ev, grid_points: int):
    mags = np.abs(ev)
    finite = mags[mags > 0]
    lo, hi = (finite.min(), finite.max()) if finite.size else (1.0, 1.0)
    grid = np.geomspace(lo / 100, hi * 100, grid_points)
    S = A.shape[0]
    w = np.concatenate([np.zeros((S, 1)), np.broadcast_to(grid, (S, grid.size)), mags, np.abs(ev.imag)], axis=1)
    return np.maximum(_sigma_max(A, B, C, D, w).max(axis=1), np.linalg.norm(D, 2, axis=(1, 2)))


def hinf_norms(A, B, C, D, discrete: bool = False, rtol: float | None = None, maxit: int = 60,
               grid_points: int = 40) -> np.ndarray:
    """H∞ norms of a stack of systems.

    Parameters
    ----------
    A, B, C, D : array_like, shapes (S, n, n), (S, n, k), (S, m, n), (S, m, k)
        B, C, D may also be single matrices shared by all systems.
    discrete : bool
        Discrete-time systems (norm over the unit circle).
    rtol : float
        Relative accuracy (default: the ``hinf_rtol`` tolerance).

    Returns
    -------
    ndarray (S,)
        The norms; ``inf`` for systems with a pole in the closed right half plane (outside the open
        unit disk). Raises :class:`~fdi_cli.errors.NumericsError` if the iteration does not converge.
    """
    rtol = resolve("hinf_rtol", rtol)
    A = np.asarray(A, float)
    S, n = A.shape[0], A.shape[1]
    B, C, D = (np.array(np.broadcast_to(np.asarray(M, float), (S, *np.asarray(M).shape[-2:]))) for M in (B, C, D))
    out = np.full(S, np.inf)
    ev = np.linalg.eigvals(A) if n else np.zeros((S, 0), complex)
    stable = is_stable(ev, discrete)
    if n == 0 or not B.shape[2] or not C.shape[1]:
        return np.where(stable, np.linalg.norm(D, 2, axis=(1, 2)) if D.size else 0.0, np.inf)
    idx = np.nonzero(stable)[0]
    if idx.size == 0:
        return out
    A, B, C, D = A[idx], B[idx], C[idx], D[idx]
    if discrete:
        A, B, C, D = bilinear_matrices(A, B, C, D)
    A, B, C = balance_stack(A, B, C)
    ev = np.linalg.eigvals(A)
    gamma = _lower_bound(A, B, C, D, ev, grid_points)
    zero = ~(np.abs(B).max(axis=(1, 2)) > 0) | ~(np.abs(C).max(axis=(1, 2)) > 0) | (gamma <= 0)
    res = np.where(zero, np.linalg.norm(D, 2, axis=(1, 2)), np.nan)
    active = np.nonzero(~zero)[0]
    m, k = D.shape[1], D.shape[2]
    for _ in range(maxit):
        if active.size == 0:
            break
        a, b, c, d = A[active], B[active], C[active], D[active]
        g = gamma[active] * (1 + 2 * rtol)
        g2 = (g * g)[:, None, None]
        dT = np.swapaxes(d, 1, 2)
        Ri = np.linalg.inv(g2 * np.eye(k) - dT @ d)
        Si = np.linalg.inv(g2 * np.eye(m) - d @ dT)
        Ah = a + b @ Ri @ dT @ c
        H = np.block([[Ah, b @ Ri @ np.swapaxes(b, 1, 2)],
                      [-np.swapaxes(c, 1, 2) @ (g2 * Si) @ c, -np.swapaxes(Ah, 1, 2)]])
        lam = np.linalg.eigvals(H)
        scale = np.maximum(1.0, np.abs(lam).max(axis=1))
        on_axis = np.abs(lam.real) < defaults["imag_axis_rtol"] * scale[:, None]
        none = ~on_axis.any(axis=1)
        w = np.sort(np.where(on_axis, np.abs(lam.imag), np.nan), axis=1)  # NaN last
        w = np.concatenate([np.zeros((active.size, 1)), w], axis=1)
        mids = np.nan_to_num((w[:, :-1] + w[:, 1:]) / 2, nan=0.0)  # σ at ω = 0 is harmless
        val = _sigma_max(a, b, c, d, mids).max(axis=1)
        done = none | (val <= gamma[active] * (1 + rtol))
        res[active[done]] = g[done]
        gamma[active] = np.maximum(gamma[active], val)
        active = active[~done]
    if active.size:
        raise NumericsError(f"H-infinity norms: the Hamiltonian iteration did not converge for {active.size} "
                            f"system(s) in {maxit} steps")
    out[idx] = res
    return out


__all__ = ["bilinear_matrices", "hinf_norms"]

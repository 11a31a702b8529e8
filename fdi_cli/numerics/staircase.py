"""Minimal realisations by orthogonal staircase reductions, with the transformation and the removed modes.

The controllable staircase form of (A, B) (SLICOT AB01ND via slycot: orthogonal similarity Z with
Zᵀ A Z = [A_c *; 0 A_ū], Zᵀ B = [B_c; 0]) gives the reachable part; the same reduction of the dual
pair (A_cᵀ, C_cᵀ) gives its observable part (Kalman decomposition). Only orthogonal transformations
act on the balanced data (diagonal scaling, SLICOT TB01ID), so no power of A is formed.

Rank decisions use the relative tolerance ``rtol`` on the balanced data with unit-norm input columns
and output rows (absolute SLICOT tolerance ``rtol · ‖[A B]‖_F``); the tolerance is returned.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fdi_cli.numerics.defaults import resolve


@dataclass(frozen=True)
class Reduction:
    """x ≈ T x_r with x_r = L x (L T = I): A_r = L A T, B_r = L B, C_r = C T."""

    T: np.ndarray  # n × r
    L: np.ndarray  # r × n
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    uncontrollable: np.ndarray  # eigenvalues of the removed unreachable part
    unobservable: np.ndarray  # eigenvalues of the removed unobservable part (of the reachable part)
    tol: float  # the relative tolerance used

    @property
    def n(self) -> int:
        return self.A.shape[0]


def _unit_columns(M: np.ndarray) -> np.ndarray:
    nc = np.linalg.norm(M, axis=0)
    keep = nc > 0
    return M[:, keep] / nc[keep]


def reachable_staircase(A: np.ndarray, B: np.ndarray, rtol: float | None = None):
    """(Z, n_c, eigenvalues of the unreachable part) of (A, B): Z orthogonal, Z[:, :n_c] spans the
    reachable subspace (SLICOT AB01ND)."""
    rtol = resolve("rank_rtol", rtol)
    n = A.shape[0]
    Bu = _unit_columns(np.asarray(B, float).reshape(n, -1)) if n else np.zeros((0, 0))
    if n == 0 or Bu.shape[1] == 0:
        return np.eye(n), 0, np.linalg.eigvals(A) if n else np.zeros(0, complex)
    from slycot import ab01nd

    tol = rtol * float(np.linalg.norm(np.hstack([A, Bu])))
    Ac, _, nc, _, _, Z, _ = ab01nd(n, Bu.shape[1], A.copy(), Bu.copy(), jobz="I", tol=tol)
    return np.asarray(Z), int(nc), np.linalg.eigvals(np.asarray(Ac)[nc:, nc:]) if nc < n else np.zeros(0, complex)


def observability_staircase(A, C, rtol: float | None = None) -> tuple[int, int, list[int]]:
    """Observability indices of (C, A) from the observability staircase form (SLICOT AB01ND on the dual
    pair (Aᵀ, Cᵀ) after TB01ID balancing, unit-norm output rows): orthogonal transformations only, no
    power of A.

    The staircase block sizes are the rank increments ρ_j = rank H_{o,j} − rank H_{o,j−1} of the
    observability matrices (ρ_0 = rank C), non-increasing by construction, and Σρ_j is the dimension
    of the observable subspace; they are the dual Kronecker (row) indices of the pair (Ding 2008,
    Sec. 5.6 uses the same ρ_j for the parity orders). Same outputs as
    :func:`fdi_cli.numerics.parity.observability_indices`, which forms H_{o,j} and loses the rank
    profile for large n.

    Parameters
    ----------
    A : (n, n) array
    C : (m, n) array
    rtol : float, optional
        Relative rank tolerance (default the ``rank_rtol`` tolerance).

    Returns
    -------
    sigma_min : int
        Smallest j with ρ_j < m (the minimum parity order).
    sigma_max : int
        Smallest j with ρ_j = 0 (the observability index).
    rho : list of int
        ρ_0, …, ρ_{σ_max} (the last one is 0).
    """
    from fdi_cli.numerics.balancing import system_balance

    rtol = resolve("rank_rtol", rtol)
    A = np.atleast_2d(np.asarray(A, float))
    n = A.shape[0]
    C = np.asarray(C, float).reshape(-1, n)
    m = C.shape[0]
    if n == 0 or m == 0:
        return 0, 0, [0]
    Ab, _, Cb, _ = system_balance(A, np.zeros((n, 0)), C)
    Ct = _unit_columns(Cb.T)
    if Ct.shape[1] == 0:
        rho = [0]
    else:
        from slycot import ab01nd

        tol = rtol * float(np.linalg.norm(np.hstack([Ab.T, Ct])))
        _, _, _, indcon, nblk, _, _ = ab01nd(n, Ct.shape[1], Ab.T.copy(), Ct.copy(), jobz="N", tol=tol)
        rho = [int(b) for b in np.asarray(nblk)[:int(indcon)]] + [0]
    sigma_min = next(j for j, r in enumerate(rho) if r < m)
    sigma_max = next(j for j, r in enumerate(rho) if r == 0)
    return int(sigma_min), int(sigma_max), rho


def minimal_reduction(A, B, C, rtol: float | None = None) -> Reduction:
    """The minimal realisation of (A, B, C) by the Kalman decomposition, with the transformation.

    Ding 2008 uses minimal realisations throughout Ch. 4 (structural properties are those of the
    transfer matrices); the reduction itself is the standard orthogonal staircase (SLICOT AB01ND).
    """
    from fdi_cli.numerics.balancing import system_balance

    rtol = resolve("rank_rtol", rtol)
    A = np.atleast_2d(np.asarray(A, float))
    n = A.shape[0]
    B = np.asarray(B, float).reshape(n, -1)
    C = np.asarray(C, float).reshape(-1, n)
    Ab, Bb, Cb, t = system_balance(A, B, C)
    Zc, nc, unreach = reachable_staircase(Ab, Bb, rtol)
    Vc = Zc[:, :nc]
    Ac, Cc = Vc.T @ Ab @ Vc, Cb @ Vc
    Zo, no, unobs = reachable_staircase(Ac.T, Cc.T, rtol)
    V = Vc @ Zo[:, :no]
    T = V * t[:, None]  # x = diag(t) x_b, x_b = V x_r
    L = V.T / t[None, :]
    return Reduction(T, L, L @ A @ T, L @ B, C @ T, unreach, unobs, rtol)


__all__ = ["Reduction", "minimal_reduction", "observability_staircase", "reachable_staircase"]

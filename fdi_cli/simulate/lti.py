"""Vectorised simulation of discrete LTI systems over many Monte Carlo runs at once.

One numpy recursion advances all runs together: X_{k+1} = X_k Aᵀ + U_k Bᵀ with X of shape
(runs, n). Input contributions U Bᵀ, U Dᵀ are formed for the whole horizon in one matmul.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.numerics.statespace import SS


def simulate(sys: SS, U: np.ndarray, x0: np.ndarray | None = None, chunk: int = 256) -> np.ndarray:
    """Outputs (runs, N, ny) of a discrete system for inputs U (runs, N, nu) or (N, nu).

    ``x0`` is (n,) or (runs, n). Runs are processed in chunks of ``chunk`` to bound memory.
    """
    if not sys.discrete:
        raise ValueError("simulate() needs a discrete-time system; discretise first")
    U = np.asarray(U, dtype=float)
    if U.ndim == 2:
        U = U[None]
    runs, N, _ = U.shape
    out = np.empty((runs, N, sys.n_outputs))
    for lo in range(0, runs, chunk):
        hi = min(runs, lo + chunk)
        X0 = None
        if x0 is not None:
            x0a = np.asarray(x0, dtype=float)
            X0 = np.broadcast_to(x0a if x0a.ndim == 1 else x0a[lo:hi], (hi - lo, sys.n))
        out[lo:hi] = _simulate_block(sys.A, sys.B, sys.C, sys.D, U[lo:hi], X0)[0]
    return out


def _simulate_block(A, B, C, D, U, X0):
    """(Y, x_N): outputs over the block and the state after its last sample."""
    runs, N, _ = U.shape
    n = A.shape[0]
    Y = U @ D.T
    if n == 0:
        return Y, np.zeros((runs, 0))
    BU = U @ B.T  # (runs, N, n)
    X = np.zeros((runs, N, n))
    x = np.zeros((runs, n)) if X0 is None else np.array(X0, dtype=float)
    At = A.T
    for k in range(N):
        X[:, k] = x
        x = x @ At + BU[:, k]
    Y += X @ C.T
    return Y, x


def simulate_segments(segments: list[tuple[int, SS]], U: np.ndarray, x0=None) -> np.ndarray:
    """A piecewise-constant (switched) system: ``segments`` = [(k_start, sys), ...] sorted, the first
    starting at 0; the state carries over at each switch (all systems share the state space)."""
    U = np.asarray(U, dtype=float)
    if U.ndim == 2:
        U = U[None]
    runs, N, _ = U.shape
    n = segments[0][1].n
    out = np.empty((runs, N, segments[0][1].n_outputs))
    x = np.zeros((runs, n)) if x0 is None else np.broadcast_to(np.asarray(x0, dtype=float), (runs, n)).copy()
    bounds = [k for k, _ in segments[1:]] + [N]
    for (k0, sys), k1 in zip(segments, bounds):
        if k1 <= k0:
            continue
        seg = U[:, k0:k1]
        out[:, k0:k1], x = _simulate_block(sys.A, sys.B, sys.C, sys.D, seg, x)
    return out

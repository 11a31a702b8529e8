"""Vectorised simulation of discrete LTI systems over many Monte Carlo runs at once.

One numpy recursion advances all runs together: X_{k+1} = X_k Aᵀ + U_k Bᵀ with X of shape
(runs, n). Input contributions U Bᵀ, U Dᵀ are formed for the whole horizon in one matmul.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.numerics.statespace import SS

#: every matmul of the recursion has a multiple of this many rows (runs; the last runs % ROW_ALIGN go through a
#: zero-padded buffer): the BLAS kernels treat a remainder of rows differently, so a run's result would otherwise
#: depend on how many runs share its matmul (measured with OpenBLAS: 8-row multiples give every run the same
#: bits in any split of the runs; tests/simulate/test_chunked.py)
ROW_ALIGN = 8


def simulate(sys: SS, U: np.ndarray, x0: np.ndarray | None = None, chunk: int | None = None,
             max_bytes: float = 5e8) -> np.ndarray:
    """Outputs (runs, N, ny) of a discrete system for inputs U (runs, N, nu) or (N, nu).

    ``x0`` is (n,) or (runs, n). Runs are processed ``chunk`` at a time (default: as many as keep the
    work arrays below ``max_bytes``).
    """
    if not sys.discrete:
        raise ValueError("simulate() needs a discrete-time system; discretise first")  # programming error (caller)
    U = np.asarray(U, dtype=float)
    if U.ndim == 2:
        U = U[None]
    runs, N, _ = U.shape
    out = np.empty((runs, N, sys.n_outputs))
    if chunk is None:
        width = max(sys.n, sys.n_outputs, sys.n_inputs, 1)
        chunk = max(1, int(max_bytes / (8 * N * width)))
    for lo in range(0, runs, chunk):
        hi = min(runs, lo + chunk)
        X0 = None
        if x0 is not None:
            x0a = np.asarray(x0, dtype=float)
            X0 = np.broadcast_to(x0a if x0a.ndim == 1 else x0a[lo:hi], (hi - lo, sys.n))
        out[lo:hi] = _simulate_block(sys.A, sys.B, sys.C, sys.D, U[lo:hi], X0)[0]
    return out


def _simulate_block(A, B, C, D, U, X0):
    """(Y, x_N): outputs over the block and the state after its last sample.

    One step for all runs is two small matmuls, [x_{k+1}, y_k] = x_k [A; C]ᵀ + u_k [B; D]ᵀ, into
    preallocated buffers: no array of the size of the whole horizon is formed besides U and Y, so
    the cost is the recursion itself (measured in bench/montecarlo.py). Every matmul has a multiple of
    :data:`ROW_ALIGN` rows (a run's outputs do not depend on the other runs of the block).
    """
    runs, N, nu = U.shape
    n, ny = A.shape[0], C.shape[0]
    main = runs - runs % ROW_ALIGN  # rows in whole groups; the rest go through a ROW_ALIGN-row buffer
    rows = main + (ROW_ALIGN if main < runs else 0)
    # z_k = [x_k, y_{k-1}]; z_{k+1} = z_k Wᵀ + u_k Vᵀ with W = [[A, 0], [C, 0]] acting on the x part
    W = np.zeros((n + ny, n + ny))
    W[:n] = np.vstack([A, C]).T
    V = np.ascontiguousarray(np.vstack([B, D]).T)  # nu × (n + ny)
    Y = np.empty((runs, N, ny))
    z = np.zeros((rows, n + ny))
    if X0 is not None:
        z[:runs, :n] = X0
    znew = np.empty_like(z)
    tmp = np.empty_like(z)
    rest = np.zeros((ROW_ALIGN, nu)) if main < runs else None
    for k in range(N):
        np.matmul(z, W, out=znew)
        if main:
            np.matmul(U[:main, k], V, out=tmp[:main])
        if rest is not None:
            rest[:runs - main] = U[main:, k]
            np.matmul(rest, V, out=tmp[main:])
        znew += tmp
        Y[:, k] = znew[:runs, n:]
        z, znew = znew, z
    return Y, z[:runs, :n].copy()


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

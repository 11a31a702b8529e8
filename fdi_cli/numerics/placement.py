"""Pole placement K with eig(A − B K) = poles (Kautsky, Nichols, Van Dooren 1985; Tits, Yang 1996).

The observer gains of the FDF, UIO and filter designs (Ding 2008, Secs. 5.1, 6.3) are the duals
L = place(Aᵀ, Cᵀ, poles)ᵀ. With one output (rank B = 1) the eigenvector matrix of the closed loop is
unique, and with rank B = n it is the identity (least squares): no robustness iteration is needed, and this
module computes both cases as ``scipy.signal.place_poles`` does, operation for operation (the same gain to
the last bit; ``tests/numerics/test_placement.py`` compares them). Only 1 < rank B < n runs scipy's
Tits–Yang iteration. ``import scipy.signal`` costs about half a second (it imports scipy.stats,
scipy.interpolate and scipy.optimize), more than many complete designs.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.errors import PoleError


def _ordered_poles(poles: np.ndarray, rank_b: int, n: int) -> np.ndarray:
    """Real poles sorted, then each complex pair (negative imaginary part first); scipy's checks and messages."""
    if poles.ndim > 1:
        raise PoleError("Poles must be a 1D array like.")
    ordered = np.sort(poles[np.isreal(poles)])
    pairs = []
    for p in np.sort(poles[np.imag(poles) < 0]):
        if np.conj(p) in poles:
            pairs.extend((p, np.conj(p)))
    ordered = np.hstack((ordered, pairs))
    if poles.shape[0] != len(ordered):
        raise PoleError("Complex poles must come with their conjugates")
    if len(ordered) > n:
        raise PoleError(f"maximum number of poles is {n} but you asked for {len(ordered)}")
    if len(ordered) < n:
        raise PoleError(f"number of poles is {len(ordered)} but you should provide {n}")
    for p in ordered:
        if sum(p == ordered) > rank_b:
            raise PoleError("at least one of the requested pole is repeated more than rank(B) times")
    return ordered


def _pole_block(poles: np.ndarray, n: int) -> np.ndarray:
    """The real n × n matrix with eigenvalues ``poles``: diagonal, a 2 × 2 block [[a, −b], [b, a]] per pair."""
    block = np.zeros((n, n))
    idx = 0
    while idx < poles.shape[0]:
        p = poles[idx]
        block[idx, idx] = np.real(p)
        if ~np.isreal(p):
            block[idx, idx + 1] = -np.imag(p)
            block[idx + 1, idx + 1] = np.real(p)
            block[idx + 1, idx] = np.imag(p)
            idx += 1
        idx += 1
    return block


def _eigenvector_matrix(A: np.ndarray, u1: np.ndarray, poles: np.ndarray) -> np.ndarray:
    """Closed-loop eigenvectors: per pole the normalised sum of a basis of ker(U1ᵀ(A − λI)) (KNV step A;
    unique up to scale for rank B = 1), complex pairs as Re ∓ j Im."""
    from scipy.linalg import qr

    n = A.shape[0]
    cols, skip = [], False
    for j in range(n):
        if skip:
            skip = False
            continue
        space = np.dot(u1.T, A - poles[j] * np.eye(n)).T
        Q, _ = qr(space, mode="full")
        v = np.sum(Q[:, space.shape[1]:], axis=1)[:, np.newaxis]
        v = v / np.linalg.norm(v)
        if ~np.isreal(poles[j]):
            cols.append(np.hstack([np.real(v), np.imag(v)]))
            skip = True
        else:
            cols.append(v)
    X = np.hstack(cols).astype(complex)
    idx = 0
    while idx < poles.shape[0] - 1:
        if ~np.isreal(poles[idx]):
            re, im = X[:, idx].copy(), X[:, idx + 1]
            X[:, idx] = re - 1j * im
            X[:, idx + 1] = re + 1j * im
            idx += 1
        idx += 1
    return X


def place_poles(A: np.ndarray, B: np.ndarray, poles) -> np.ndarray:
    """State-feedback gain K with eig(A − B K) = ``poles`` (``scipy.signal.place_poles(A, B, poles).gain_matrix``).

    Parameters
    ----------
    A : ndarray
        n × n.
    B : ndarray
        n × k.
    poles : array_like
        n poles, complex ones with their conjugates, none repeated more than rank B times.

    Returns
    -------
    ndarray
        K, k × n.

    Raises
    ------
    PoleError
        Poles that cannot be placed (a ``ValueError`` too, as scipy's): scipy's message.
    """
    from scipy.linalg import qr

    n = A.shape[0]
    rank_b = np.linalg.matrix_rank(B)
    if 1 < rank_b < n:  # several inputs, not square: the Tits–Yang robustness iteration
        from scipy.signal import place_poles as robust_place_poles

        return robust_place_poles(A, B, poles).gain_matrix
    poles = _ordered_poles(np.asarray(poles), rank_b, n)
    if rank_b == n:
        return -np.linalg.lstsq(B, _pole_block(poles, n) - A, rcond=-1)[0]
    u, z = qr(B, mode="full")
    u0, u1, z = u[:, :rank_b], u[:, rank_b:], z[:rank_b, :]
    X = _eigenvector_matrix(A, u1, poles)
    try:
        m = np.linalg.solve(X.T, np.dot(np.diag(poles), X.T)).T
        gain = np.linalg.solve(z, np.dot(u0.T, m - A))
    except np.linalg.LinAlgError:
        raise PoleError("The poles you've chosen can't be placed. Check the controllability matrix and try "
                        "another set of poles") from None
    return np.real(-gain)


__all__ = ["place_poles"]

"""The one stability decision of fdi: where a pole (an eigenvalue of A) lies relative to the stability
boundary, with the ``stability`` tolerance of :mod:`fdi_cli.numerics.defaults`.

* continuous time: λ is stable when Re λ < −tol·scale, scale = max(1, max|λ|) over the set considered
  (a relative margin: rounding of the eigenvalues of a fast system must not count as stable);
* discrete time: λ is stable when |λ| < 1 − tol.

Zeros (generalised eigenvalues of a system pencil) and polynomial roots are less accurate than the
eigenvalues of a matrix; they are decided with the looser ``zero_stability`` tolerance (``zeros=True``).

Every module decides stability through these functions (``SS.is_stable`` delegates here);
``tests/numerics/test_stability.py`` rejects ad-hoc ``.real < 0`` / ``abs(λ) < 1`` tests elsewhere.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.numerics.defaults import resolve


def pole_scale(poles) -> float | np.ndarray:
    """max(1, max|λ|): the reference of the relative continuous-time margin.

    Parameters
    ----------
    poles : array_like
        Complex poles, shape (n,), or a stack of pole sets, shape (S, n).

    Returns
    -------
    float or ndarray
        One scale, or one per row of a stack (shape (S,)).
    """
    p = np.asarray(poles, complex)
    if p.size == 0:
        return 1.0 if p.ndim <= 1 else np.ones(p.shape[:-1])
    return np.maximum(1.0, np.abs(p).max(axis=-1))


def unstable_mask(poles, discrete: bool, tol: float | None = None, scale=None, zeros: bool = False) -> np.ndarray:
    """Elementwise: the poles that are not stable (on or beyond the boundary, within the tolerance).

    Parameters
    ----------
    poles : array_like
        Complex poles (eigenvalues of A), any shape; a 2-D stack is one pole set per row.
    discrete : bool
        Discrete time (unit circle) or continuous time (jω axis).
    tol : float, optional
        Overrides the ``stability`` (or ``zero_stability``) tolerance of :mod:`fdi_cli.numerics.defaults`.
    scale : float or ndarray, optional
        Overrides the continuous-time reference max(1, max|λ|) (e.g. the spectral radius of the A the
        eigenvalues belong to, when only some of them are passed).
    zeros : bool
        The points are zeros or polynomial roots, decided with the ``zero_stability`` tolerance.

    Returns
    -------
    ndarray of bool
        Same shape as ``poles``: True where a pole is not stable.
    """
    p = np.asarray(poles, complex)
    t = resolve("zero_stability" if zeros else "stability", tol)
    if discrete:
        return np.abs(p) >= 1.0 - t
    sc = pole_scale(p) if scale is None else scale
    return p.real >= -t * (sc[..., None] if np.ndim(sc) else sc)


def is_stable(poles, discrete: bool, tol: float | None = None, zeros: bool = False):
    """All poles stable: the one stability predicate of fdi (Ding 2008, Sec. 3.1; CT Re λ < 0, DT |λ| < 1,
    with a relative margin).

    Parameters
    ----------
    poles : array_like
        Complex poles, shape (n,), or a stack of pole sets, shape (S, n).
    discrete : bool
        Discrete time (unit circle) or continuous time (jω axis).
    tol : float, optional
        Overrides the ``stability`` (or ``zero_stability``) tolerance.
    zeros : bool
        The points are zeros or polynomial roots (``zero_stability`` tolerance).

    Returns
    -------
    bool or ndarray of bool
        One bool, or one per row of a stack; no poles: stable.

    Examples
    --------
    >>> from fdi_cli.numerics.stability import is_stable
    >>> is_stable([-1.0, -2.0 + 1j], discrete=False), is_stable([0.5, 1.0], discrete=True)
    (True, False)
    """
    mask = unstable_mask(poles, discrete, tol, zeros=zeros)
    return bool(not mask.any()) if mask.ndim <= 1 else ~mask.any(axis=-1)


def stability_margin(poles, discrete: bool) -> float:
    """The relative distance to the stability boundary: CT −max Re λ / max(1, max|λ|), DT 1 − max|λ|.

    Parameters
    ----------
    poles : array_like
        Complex poles, shape (n,).
    discrete : bool
        Discrete or continuous time.

    Returns
    -------
    float
        Positive means stable (compare with the ``stability`` tolerance); 1.0 when there are no poles.
    """
    p = np.asarray(poles, complex)
    if p.size == 0:
        return 1.0
    if discrete:
        return float(1.0 - np.max(np.abs(p)))
    return float(-np.max(p.real) / pole_scale(p))


def on_boundary(z, discrete: bool, scale: float = 1.0, tol: float | None = None) -> np.ndarray:
    """Elementwise: the points on the stability boundary, for the rank conditions of the Riccati-based
    designs (Ding 2008, (7.292)).

    CT: |Re z| ≤ tol·max(|z|, 1e-6·scale) (the jω axis); DT: ||z| − 1| ≤ tol (the unit circle).

    Parameters
    ----------
    z : array_like
        Complex points (zeros, poles), any shape.
    discrete : bool
        Discrete or continuous time.
    scale : float
        Size of the problem, the floor of the continuous-time relative test near z = 0.
    tol : float, optional
        Overrides the ``boundary_rtol`` tolerance.

    Returns
    -------
    ndarray of bool
        Same shape as ``z``.
    """
    z = np.asarray(z, complex)
    t = resolve("boundary_rtol", tol)
    if discrete:
        return np.abs(np.abs(z) - 1.0) <= t
    return np.abs(z.real) <= t * np.maximum(np.abs(z), 1e-6 * max(scale, 1e-300))


__all__ = ["is_stable", "on_boundary", "pole_scale", "stability_margin", "unstable_mask"]

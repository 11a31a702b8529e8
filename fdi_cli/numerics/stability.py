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
    """max(1, max|λ|): the reference of the relative continuous-time margin (per row of a 2-D stack)."""
    p = np.asarray(poles, complex)
    if p.size == 0:
        return 1.0 if p.ndim <= 1 else np.ones(p.shape[:-1])
    return np.maximum(1.0, np.abs(p).max(axis=-1))


def unstable_mask(poles, discrete: bool, tol: float | None = None, scale=None, zeros: bool = False) -> np.ndarray:
    """Elementwise: the poles that are not stable (on or beyond the boundary, within the tolerance).

    ``scale`` overrides the continuous-time reference max(1, max|λ|) (e.g. the spectral radius of the
    A the eigenvalues belong to, when only some of them are passed). ``zeros=True``: the points are zeros
    or polynomial roots, decided with the ``zero_stability`` tolerance."""
    p = np.asarray(poles, complex)
    t = resolve("zero_stability" if zeros else "stability", tol)
    if discrete:
        return np.abs(p) >= 1.0 - t
    sc = pole_scale(p) if scale is None else scale
    return p.real >= -t * (sc[..., None] if np.ndim(sc) else sc)


def is_stable(poles, discrete: bool, tol: float | None = None, zeros: bool = False):
    """All poles stable (a bool; for a 2-D stack of pole sets, one bool per row). No poles: stable.
    ``zeros=True``: zeros or polynomial roots (the ``zero_stability`` tolerance)."""
    mask = unstable_mask(poles, discrete, tol, zeros=zeros)
    return bool(not mask.any()) if mask.ndim <= 1 else ~mask.any(axis=-1)


def stability_margin(poles, discrete: bool) -> float:
    """The relative distance to the boundary: CT −max Re λ / max(1, max|λ|), DT 1 − max|λ| (positive =
    stable; compare with the ``stability`` tolerance). 1.0 when there are no poles."""
    p = np.asarray(poles, complex)
    if p.size == 0:
        return 1.0
    if discrete:
        return float(1.0 - np.max(np.abs(p)))
    return float(-np.max(p.real) / pole_scale(p))


def on_boundary(z, discrete: bool, scale: float = 1.0, tol: float | None = None) -> np.ndarray:
    """Elementwise: the points on the jω axis (CT: |Re z| ≤ tol·max(|z|, 1e-6·scale)) or the unit circle
    (DT: ||z| − 1| ≤ tol), ``tol`` the ``boundary_rtol`` tolerance (rank conditions of the
    Riccati-based designs on the stability boundary, Ding 2008 (7.292))."""
    z = np.asarray(z, complex)
    t = resolve("boundary_rtol", tol)
    if discrete:
        return np.abs(np.abs(z) - 1.0) <= t
    return np.abs(z.real) <= t * np.maximum(np.abs(z), 1e-6 * max(scale, 1e-300))


__all__ = ["is_stable", "on_boundary", "pole_scale", "stability_margin", "unstable_mask"]

"""Bounded one-dimensional minimisation (Brent's method with golden-section safeguards, as Fortran ``fmin``).

The frequency sweeps of the H− index, the H2/H2 design and the integrated design refine a grid minimum
between its neighbours (Ding 2008, Secs. 7.2, 7.5). This is the algorithm of
``scipy.optimize.minimize_scalar(method="bounded")`` step for step — the same trial points, so the same
result to the last bit (``tests/numerics/test_bounded_minimum.py`` compares them) — without importing
:mod:`scipy.optimize`, whose import (linprog, shgo, sparse, fft, special) costs a third of a second, more
than the refinements themselves.
"""

from __future__ import annotations

import math

import numpy as np

_GOLDEN = 0.5 * (3.0 - math.sqrt(5.0))
_SQRT_EPS = math.sqrt(2.2e-16)


def _parabolic_step(xf, fx, nfc, fnfc, fulc, ffulc, a, b, e, rat, tol1, tol2, xm):
    """(step, e, golden): the parabola through the three best points if acceptable, else a golden flag."""
    r = (xf - nfc) * (fx - ffulc)
    q = (xf - fulc) * (fx - fnfc)
    p = (xf - fulc) * q - (xf - nfc) * r
    q = 2.0 * (q - r)
    if q > 0.0:
        p = -p
    q = np.abs(q)
    r, e = e, rat
    if (np.abs(p) < np.abs(0.5 * q * r)) and (p > q * (a - xf)) and (p < q * (b - xf)):
        rat = (p + 0.0) / q
        x = xf + rat
        if ((x - a) < tol2) or ((b - x) < tol2):
            rat = tol1 * (np.sign(xm - xf) + ((xm - xf) == 0))
        return rat, e, False
    return rat, e, True


def bounded_minimum(f, lo: float, hi: float, xatol: float = 1e-5, maxiter: int = 500) -> tuple[float, float, bool]:
    """Minimise a scalar function on [lo, hi] (Brent 1973, Ch. 5; Forsythe, Malcolm, Moler ``fmin``).

    Parameters
    ----------
    f : callable
        float → float.
    lo, hi : float
        Finite bounds, lo ≤ hi.
    xatol : float
        Absolute tolerance of the minimiser.
    maxiter : int
        Largest number of function evaluations.

    Returns
    -------
    tuple
        (x, f(x), converged): the best point found, its value, and False when ``maxiter`` evaluations were
        reached or a NaN occurred (scipy's ``success``).
    """
    a, b = lo, hi
    fulc = a + _GOLDEN * (b - a)
    nfc, xf = fulc, fulc
    rat = e = 0.0
    fx = f(xf)
    num, fu, converged = 1, np.inf, True
    ffulc = fnfc = fx
    xm = 0.5 * (a + b)
    tol1 = _SQRT_EPS * np.abs(xf) + xatol / 3.0
    tol2 = 2.0 * tol1
    while np.abs(xf - xm) > (tol2 - 0.5 * (b - a)):
        golden = True
        if np.abs(e) > tol1:
            rat, e, golden = _parabolic_step(xf, fx, nfc, fnfc, fulc, ffulc, a, b, e, rat, tol1, tol2, xm)
        if golden:
            e = (a - xf) if xf >= xm else (b - xf)
            rat = _GOLDEN * e
        x = xf + (np.sign(rat) + (rat == 0)) * np.maximum(np.abs(rat), tol1)
        fu = f(x)
        num += 1
        if fu <= fx:
            if x >= xf:
                a = xf
            else:
                b = xf
            fulc, ffulc = nfc, fnfc
            nfc, fnfc = xf, fx
            xf, fx = x, fu
        else:
            if x < xf:
                a = x
            else:
                b = x
            if (fu <= fnfc) or (nfc == xf):
                fulc, ffulc = nfc, fnfc
                nfc, fnfc = x, fu
            elif (fu <= ffulc) or (fulc == xf) or (fulc == nfc):
                fulc, ffulc = x, fu
        xm = 0.5 * (a + b)
        tol1 = _SQRT_EPS * np.abs(xf) + xatol / 3.0
        tol2 = 2.0 * tol1
        if num >= maxiter:
            converged = False
            break
    if np.isnan(xf) or np.isnan(fx) or np.isnan(fu):
        converged = False
    return float(xf), float(fx), converged


__all__ = ["bounded_minimum"]

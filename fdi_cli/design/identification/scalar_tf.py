"""Scalar (SISO) transfer functions for the per-channel identification designs of Ding 2008, Secs. 14.3–14.5:
polynomial arithmetic, conversion to and from state space, and the bilinear design domain
z = (1 + s)/(1 − s) on which the discrete-time problems are solved."""

from __future__ import annotations

import numpy as np

from fdi_cli.errors import NumericsError
from fdi_cli.numerics.statespace import SS

# ---- polynomial / SISO helpers -----------------------------------------------------------------------

def trim_poly(p, rtol=1e-11):
    p = np.atleast_1d(np.real_if_close(np.asarray(p, complex), tol=1e6)).astype(complex)
    sc = max(float(np.max(np.abs(p))), 1e-300) if p.size else 1.0
    i = 0
    while i < p.size - 1 and abs(p[i]) <= rtol * sc:
        i += 1
    p = p[i:]
    return np.real(p) if np.all(np.abs(np.imag(p)) <= 1e-9 * sc) else p


def cancel_tf(num, den, rtol=1e-5):
    """Cancel common roots of num/den (within rtol·max(1,|r|)); returns real (num, den), den monic."""
    num, den = trim_poly(num), trim_poly(den)
    if np.all(num == 0):
        return np.array([0.0]), np.array([1.0])
    k = num[0] / den[0]
    zn, zd = list(np.roots(num)), list(np.roots(den))
    keep = []
    for z in zn:
        d = [abs(z - p) for p in zd]
        j = int(np.argmin(d)) if d else -1
        if j >= 0 and d[j] <= rtol * max(1.0, abs(z)):
            zd.pop(j)
        else:
            keep.append(z)
    n_ = np.real(k * np.poly(keep)) if keep else np.array([np.real(k)])
    d_ = np.real(np.poly(zd)) if zd else np.array([1.0])
    return np.atleast_1d(n_), np.atleast_1d(d_)


def poly_mul(*ps):
    out = np.array([1.0])
    for p in ps:
        out = np.polymul(out, p)
    return out


def tf_value(tf, s):
    return np.polyval(tf[0], s) / np.polyval(tf[1], s)


def ss_to_tf(sys: SS):
    from scipy.signal import ss2tf

    if sys.n == 0:
        return np.array([float(sys.D[0, 0])]), np.array([1.0])
    num, den = ss2tf(sys.A, sys.B, sys.C, sys.D)
    return cancel_tf(num[0], den)


def tf_to_ss(tf, ts=None) -> SS:
    from scipy.signal import tf2ss

    num, den = tf
    if len(num) > len(den):
        raise NumericsError(f"improper transfer function {num}/{den}")
    if len(den) == 1:
        return SS(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[num[0] / den[0]]]), ts)
    A, B, C, D = tf2ss(num, den)
    return SS(np.atleast_2d(A), np.atleast_2d(B).reshape(-1, 1), np.atleast_2d(C).reshape(1, -1),
              np.atleast_2d(D), ts)


# ---- discrete time: the bilinear image z = (1 + s)/(1 − s) -------------------------------------------
# The map preserves RH∞, products, sums and every H∞ norm, so the continuous-time constructions of
# Secs. 14.3–14.5 (factorisations, Alg. 14.4, the filter LMI) solve the discrete-time problems exactly on
# the image and are mapped back [standard; the book states these sections in s only].

def moebius_tf(tf, a, b, c, d):
    """tf(x) with x = (a y + b)/(c y + d), as a rational function of y."""
    num, den = tf
    N = max(len(num), len(den)) - 1

    def sub(p):
        k = len(p) - 1
        out = np.zeros(1)
        for i, coef in enumerate(p):
            e = k - i
            out = np.polyadd(out, coef * poly_mul(*([np.array([a, b])] * e), *([np.array([c, d])] * (N - e))))
        return out

    return cancel_tf(sub(num), sub(den))


def to_design_domain(tf, discrete: bool):
    """g(z) → g((1 + s)/(1 − s)) for discrete plants (identity for continuous ones)."""
    return moebius_tf(tf, 1.0, 1.0, -1.0, 1.0) if discrete else tf


def from_design_domain(tf, discrete: bool):
    """The inverse map: q(s) → q((z − 1)/(z + 1))."""
    return moebius_tf(tf, 1.0, -1.0, 1.0, 1.0) if discrete else tf


def ss_to_design_domain(sys: SS) -> SS:
    """State-space image of a discrete system (same H∞ norm; needs no pole at z = −1)."""
    from fdi_cli.numerics.norms import bilinear_to_continuous

    return bilinear_to_continuous(sys) if sys.discrete and sys.n else SS(sys.A, sys.B, sys.C, sys.D)


def ss_from_design_domain(sys: SS, ts) -> SS:
    """Inverse of :func:`ss_to_design_domain`: A = (I + A_c)(I − A_c)⁻¹, B = √2 (I − A_c)⁻¹ B_c,
    C = √2 C_c (I − A_c)⁻¹, D = D_c + C_c (I − A_c)⁻¹ B_c (identity for ts = None)."""
    if ts is None:
        return sys
    if not sys.n:
        return SS(sys.A, sys.B, sys.C, sys.D, ts)
    M = np.linalg.inv(np.eye(sys.n) - sys.A)
    return SS((np.eye(sys.n) + sys.A) @ M, np.sqrt(2.0) * M @ sys.B, np.sqrt(2.0) * sys.C @ M,
              sys.D + sys.C @ M @ sys.B, ts)


def freq_grid(ts, npts):
    """``npts`` frequencies [rad/s] for a scan of a transfer: logarithmic over 1e-3 … 1e3 in continuous time, up
    to just below the Nyquist frequency π/ts in discrete time."""
    return np.linspace(1e-3, 0.999 * np.pi / ts, npts) if ts is not None else np.logspace(-3, 3, npts)


def ss_stack(a: SS, b: SS) -> SS:
    """[a; b] sharing the input."""
    from scipy.linalg import block_diag

    return SS(block_diag(a.A, b.A), np.vstack([a.B, b.B]), block_diag(a.C, b.C), np.vstack([a.D, b.D]), a.ts)


def ss_difference(a: SS, b: SS) -> SS:
    from scipy.linalg import block_diag

    return SS(block_diag(a.A, b.A), np.vstack([a.B, b.B]), np.hstack([a.C, -b.C]), a.D - b.D, a.ts)

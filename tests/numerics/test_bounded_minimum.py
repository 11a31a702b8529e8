"""fdi_cli.numerics.bounded_minimum against scipy.optimize.minimize_scalar(method="bounded"): the same point,
value, success flag and number of evaluations, to the last bit."""

import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from fdi_cli.numerics.bounded_minimum import bounded_minimum


def _counted(f):
    calls = []

    def g(x):
        calls.append(x)
        return f(x)
    return g, calls


FUNCTIONS = [
    (lambda x: (x - 0.3) ** 2, 0.0, 1.0, 1e-10),
    (lambda x: math.cos(3 * x) + 0.1 * x, 0.0, 4.0, 1e-8),
    (lambda x: abs(x - 2.5), 1.0, 7.0, 1e-10 * 7.0),
    (lambda x: float(np.min(np.linalg.svd(np.array([[1.0, x], [x, 2.0 - x]]), compute_uv=False))), 0.1, 3.0, 1e-10 * 3.0),
    (lambda x: -x, 0.0, 1.0, 1e-5),           # minimum at the bound
    (lambda x: 1.0, 0.0, 1.0, 1e-5),          # flat
    (lambda x: np.inf if x > 0.7 else (x - 0.6) ** 2, 0.0, 1.0, 1e-12),  # the sweep returns inf off the finite region
    (lambda x: (x - 1e3) ** 4, 1.0, 1e4, 1e-10 * 1e4),
]


@pytest.mark.parametrize("f,lo,hi,xatol", FUNCTIONS)
def test_same_as_scipy_bit_for_bit(f, lo, hi, xatol):
    g1, calls1 = _counted(f)
    g2, calls2 = _counted(f)
    ref = minimize_scalar(g1, bounds=(lo, hi), method="bounded", options={"xatol": xatol})
    x, fx, ok = bounded_minimum(g2, lo, hi, xatol)
    assert calls2 == calls1  # the same trial points in the same order
    assert (x, fx, ok) == (float(ref.x), float(ref.fun), bool(ref.success))


def test_maxiter_is_not_converged_as_scipy():
    f = lambda x: math.sin(1 / (x + 1e-3))  # noqa: E731  (many local minima)
    ref = minimize_scalar(f, bounds=(0.0, 1.0), method="bounded", options={"xatol": 1e-14, "maxiter": 5})
    x, fx, ok = bounded_minimum(f, 0.0, 1.0, 1e-14, maxiter=5)
    assert not ok and not ref.success and (x, fx) == (float(ref.x), float(ref.fun))


def test_nan_is_not_converged():
    x, fx, ok = bounded_minimum(lambda x: float("nan"), 0.0, 1.0)
    ref = minimize_scalar(lambda x: float("nan"), bounds=(0.0, 1.0), method="bounded")
    assert not ok and not ref.success

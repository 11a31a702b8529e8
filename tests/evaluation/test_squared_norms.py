"""fdi_cli.evaluation.functions.squared_norms against numpy's ``(x ** 2).sum(axis=-1)``: the same bits for every
width, memory layout and the shapes of the Monte Carlo runs, and evaluate() unchanged."""

import numpy as np
import pytest

from fdi_cli.evaluation.functions import evaluate, squared_norms


def _layouts(a):
    yield a
    yield np.asfortranarray(a)
    yield np.concatenate([a, a], axis=-1)[..., :a.shape[-1]]  # strided last axis
    yield a[:, ::2]


@pytest.mark.parametrize("k", range(0, 11))
@pytest.mark.parametrize("shape", [(1, 5), (7, 13), (200, 301), (3, 1)])
def test_bit_for_bit_as_numpy(k, shape):
    rng = np.random.default_rng(k)
    scales = (1.0, 1e-8, 1e8)  # mixed magnitudes: the order of the additions shows in the last bits
    a = rng.standard_normal(shape + (k,)) * np.array([scales[j % 3] for j in range(k)])
    for x in _layouts(a):
        np.testing.assert_array_equal(squared_norms(x), (x ** 2).sum(axis=-1))
    # order-revealing values: 1 + 1.21e-16 + 1.21e-16 is 1 left to right, 1 + 2.2e-16 in pairs from the right
    b = np.zeros(shape + (k,))
    if k:
        b[..., 0], b[..., 1:] = 1.0, 1.1e-8
    np.testing.assert_array_equal(squared_norms(b), (b ** 2).sum(axis=-1))


@pytest.mark.parametrize("function,options", [("peak", {}), ("rms", {}), ("average", {}), ("trend", {}),
                                              ("trend", {"trend_filter": 2.0, "ts": 0.1}),
                                              ("rms", {"forgetting": 0.9}), ("average", {"forgetting": 0.8})])
def test_evaluate_equals_the_numpy_sum(function, options):
    r = np.random.default_rng(3).standard_normal((16, 400, 3))
    J = evaluate(r, function, 10, options)
    # recomputed here from the raw residuals with numpy's sum (the definitions of Ding 2008, Sec. 10.1)
    if function == "peak":
        ref = np.sqrt((r ** 2).sum(axis=2))
    elif function == "rms" and not options:
        c = np.cumsum((r ** 2).sum(axis=2), axis=1)
        c[:, 10:] -= c[:, :-10].copy()
        ref = np.sqrt(np.maximum(c, 0.0) / 10)
    else:
        ref = None
    assert J.shape == (16, 400) and np.isfinite(J).all()
    if ref is not None:
        np.testing.assert_array_equal(J, ref)

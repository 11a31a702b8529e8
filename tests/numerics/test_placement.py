"""fdi_cli.numerics.placement.place_poles against scipy.signal.place_poles: the same gain to the last bit
for rank B = 1 and rank B = n (the cases it computes itself), the delegated case, and the same errors."""

import numpy as np
import pytest
from scipy.signal import place_poles as scipy_place_poles

from fdi_cli.errors import PoleError
from fdi_cli.numerics.placement import place_poles
from fdi_cli.numerics.stability import is_stable


def _plant(n, k, seed):
    rng = np.random.default_rng(seed)
    return rng.standard_normal((n, n)), rng.standard_normal((n, k))


CASES = [  # (n, k, poles): one input (observer with one output), square, and several inputs (delegated)
    (3, 1, [-9.9, -10.0, -10.1]),
    (4, 1, [-1.0, -2.0, -3.0 + 1.5j, -3.0 - 1.5j]),
    (5, 1, [-1.0 - 1j, -1.0 + 1j, -2.0, -0.5 + 0.2j, -0.5 - 0.2j]),
    (1, 1, [-3.0]),
    (2, 2, [-6.0, -8.0]),
    (3, 3, [-1.0 + 2j, -1.0 - 2j, -4.0]),
    (3, 4, [-1.0, -2.0, -3.0]),
    (4, 2, [-1.0, -2.0, -3.0, -4.0]),
    (5, 3, [-1.0, -1.0, -2.0 + 1j, -2.0 - 1j, -5.0]),
]


@pytest.mark.parametrize("n,k,poles", CASES)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_same_gain_as_scipy_bit_for_bit(n, k, poles, seed):
    A, B = _plant(n, k, seed)
    for p in (np.asarray(poles), np.asarray(poles, complex)):  # the callers pass real and complex arrays
        K = place_poles(A, B, p)
        ref = scipy_place_poles(A, B, p).gain_matrix
        assert K.shape == ref.shape == (k, n) and K.dtype == ref.dtype
        np.testing.assert_array_equal(K, ref)
        # and independently: the closed loop has the requested poles (relative 1e-6 of the spectral scale)
        got = np.sort_complex(np.linalg.eigvals(A - B @ K))
        want = np.sort_complex(np.asarray(poles, complex))
        assert np.max(np.abs(got - want)) <= 1e-6 * max(1.0, np.max(np.abs(want)))
        assert is_stable(np.linalg.eigvals(A - B @ K), discrete=False)


@pytest.mark.parametrize("poles,message", [
    ([-1.0, -2.0 + 1j], "Complex poles must come with their conjugates"),
    ([-1.0, -2.0], "number of poles is 2 but you should provide 3"),
    ([-1.0, -2.0, -3.0, -4.0], "maximum number of poles is 3 but you asked for 4"),
    ([-1.0, -1.0, -2.0], "repeated more than rank(B) times"),
])
def test_errors_as_scipy(poles, message):
    A, B = _plant(3, 1, 0)
    with pytest.raises(ValueError) as ref:
        scipy_place_poles(A, B, np.asarray(poles))
    with pytest.raises(PoleError) as got:
        place_poles(A, B, np.asarray(poles))
    assert message in str(ref.value) and str(got.value) == str(ref.value)
    assert isinstance(got.value, ValueError)  # callers catch scipy's ValueError and ours in one handler


def test_uncontrollable_single_input_fails_as_scipy():
    A = np.diag([1.0, 2.0, 3.0])
    B = np.array([[1.0], [1.0], [0.0]])  # the mode at 3 is not controllable
    try:
        ref = scipy_place_poles(A, B, np.array([-1.0, -2.0, -3.0])).gain_matrix
    except ValueError as exc:
        with pytest.raises(PoleError, match="can't be placed"):
            place_poles(A, B, np.array([-1.0, -2.0, -3.0]))
        assert "can't be placed" in str(exc)
    else:
        np.testing.assert_array_equal(place_poles(A, B, np.array([-1.0, -2.0, -3.0])), ref)

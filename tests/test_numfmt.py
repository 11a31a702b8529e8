"""Numbers for people (fdi_cli.numfmt.sig)."""

import math

import numpy as np

from fdi_cli.numfmt import sig


def test_significant_digits_and_special_values():
    assert sig(42.62857142857143) == "42.63"
    assert sig(1.972e-115) == "1.972e-115"
    assert sig(0.0811017, 6) == "0.0811017"
    assert sig(np.float64(1 / 3)) == "0.3333"
    assert sig(math.inf) == "∞" and sig(-math.inf) == "−∞"
    assert sig(None) == "–" and sig(True) == "yes" and sig(7) == "7" and sig("riccati") == "riccati"

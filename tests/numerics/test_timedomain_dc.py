"""TimeDomain.dc, dc_label, time_scale and from_continuous_poles: the DC point of each boundary, time scaling
and the ZOH pole map."""

import numpy as np
import pytest

from fdi_cli.numerics.timedomain import TimeDomain


def test_dc_point_lies_on_the_boundary_at_zero_frequency():
    for dom in (TimeDomain(None), TimeDomain(0.1)):
        assert dom.dc == dom.boundary_points([0.0])[0]
        assert dom.on_boundary(np.array([dom.dc]))[0]
    assert TimeDomain(None).dc == 0.0 and TimeDomain(0.1).dc == 1.0
    assert TimeDomain(None).dc_label == "s = 0" and TimeDomain(0.5).dc_label == "z = 1"


@pytest.mark.parametrize("ts", [None, 0.05, 1.0])
def test_from_continuous_poles_is_the_zoh_pole_map(ts):
    from scipy.signal import cont2discrete

    dom = TimeDomain(ts)
    rates = np.array([-2.0, -0.5 + 3j, -0.5 - 3j, -40.0])
    got = dom.from_continuous_poles(rates)
    assert got.shape == rates.shape
    if ts is None:
        np.testing.assert_array_equal(got, rates)
        return
    # independently: the ZOH discretisation of diag(rates) (real 2x2 block for the pair) has these eigenvalues
    A = np.array([[-2.0, 0, 0, 0], [0, -0.5, 3.0, 0], [0, -3.0, -0.5, 0], [0, 0, 0, -40.0]])
    Ad = cont2discrete((A, np.ones((4, 1)), np.eye(4), np.zeros((4, 1))), ts, method="zoh")[0]
    np.testing.assert_allclose(np.sort_complex(got), np.sort_complex(np.linalg.eigvals(Ad)), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(dom.continuous_poles(got), rates, rtol=1e-12)
    assert dom.is_stable(got) and TimeDomain(None).is_stable(rates)


def test_time_scale_only_in_continuous_time():
    ct, dt = TimeDomain(None), TimeDomain(0.1)
    assert ct.time_scale(7.5) == 7.5 and ct.time_scale(None) is None
    assert dt.time_scale(7.5) == 1.0 and dt.time_scale(None) == 1.0
    # why: s/α keeps every pole's stability; z/α would not (a pole at z = 1.2 would look stable)
    s = np.array([-0.5, -3.0 + 2j, 0.2])
    assert [ct.is_stable([p / 7.5]) for p in s] == [ct.is_stable([p]) for p in s]
    assert dt.is_stable([1.2 / 7.5]) and not dt.is_stable([1.2])

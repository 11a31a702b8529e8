"""Plant.time_domain / sampled / in_domain: the plant brought into a method's (or a generator's) domain."""

import numpy as np
import pytest
from scipy import signal

from fdi_cli.errors import MethodNotApplicable
from fdi_cli.model.internal import plant_in_domain
from fdi_cli.model.plant import plant_from_matrices
from fdi_cli.numerics.statespace import SS
from fdi_cli.numerics.timedomain import TimeDomain

A = np.array([[-1.0, 0.3], [0.0, -2.0]])
B, C, Ed = np.array([[1.0], [0.5]]), np.array([[1.0, 0.0]]), np.array([[0.2], [1.0]])


def _plant(domain="continuous", ts=None):
    return plant_from_matrices(A if domain == "continuous" else 0.5 * np.eye(2), B=B, C=C, Ed=Ed, Ef=B,
                               domain=domain, ts=ts)


def test_time_domain_of_the_plant():
    assert _plant(ts=0.1).time_domain == TimeDomain(None)  # a continuous plant's ts is for sampling only
    assert _plant("discrete", 0.1).time_domain == TimeDomain(0.1)


def test_sampled_is_the_zoh_plant():
    p = _plant(ts=0.1)
    assert p.can_be_sampled and not _plant().can_be_sampled and _plant("discrete", 0.1).can_be_sampled
    d = p.sampled("parity")
    Ar, Br, *_ = signal.cont2discrete((A, np.hstack([B, Ed, B]), C, np.zeros((1, 3))), 0.1, method="zoh")
    np.testing.assert_allclose(d.A, Ar, rtol=1e-12)
    np.testing.assert_allclose(np.hstack([d.B, d.Ed, d.Ef]), Br, rtol=1e-10, atol=1e-14)
    assert d.discrete and d.ts == 0.1
    dt = _plant("discrete", 0.1)
    assert dt.sampled("parity") is dt
    with pytest.raises(MethodNotApplicable, match="method 'kalman'.*needs plant.ts to be sampled"):
        _plant().sampled("kalman", "to be sampled")


def test_in_domain_follows_the_generator():
    p = _plant(ts=0.1)
    gen_dt = SS(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), np.ones((1, 2)), 0.05)
    gen_ct = SS(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), np.ones((1, 2)))
    assert p.in_domain(gen_dt.domain).ts == 0.05 and p.in_domain(gen_ct.domain) is p
    assert plant_in_domain(p, gen_dt).ts == 0.05
    dt = _plant("discrete", 0.05)
    assert dt.in_domain(gen_dt.domain) is dt
    with pytest.raises(ValueError, match="continuous-time generator"):
        plant_in_domain(dt, gen_ct)

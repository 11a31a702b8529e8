"""Fault isolation filter, Alg. 13.3 / Thm 13.8 (Ding 2008, Sec. 13.3.3; Examples 13.2–13.4)."""

from __future__ import annotations

import numpy as np
import pytest

from fdi_cli.design.isolation_filter import OPTIONS, design_isolation_filter, prechecks
from fdi_cli.design.options import validate_options
from fdi_cli.errors import MethodNotApplicable
from fdi_cli.model.plant import Fault, Plant


def _opts(**kw):
    return validate_options(OPTIONS, kw, "design", None)


def _plant(A, B, C, D, Ef, Ff, kinds=None):
    n, m, kf = A.shape[0], C.shape[0], Ef.shape[1]
    kinds = kinds or ["process"] * kf
    return Plant(A=A, B=B, C=C, D=D, Ed=np.zeros((n, 0)), Fd=np.zeros((m, 0)), Ef=Ef, Ff=Ff, ts=0.01,
                 inputs=tuple(f"u{i}" for i in range(B.shape[1])), outputs=tuple(f"y{i}" for i in range(m)),
                 faults=tuple(Fault(f"f{i + 1}", k, i) for i, k in enumerate(kinds)))


def lip100():
    A = np.array([[0, 0, -1.95, 0], [0, 0, 0, 1.0], [0, -0.12864, -1.9148, -0.0082], [0, 21.4745, 26.31, -0.1362]])
    B = np.array([[0], [0], [-6.1343], [84.303]])
    Ef = np.hstack([np.zeros((4, 2)), B])
    Ff = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 0.0]])
    return _plant(A, B, np.eye(4)[:3], np.zeros((3, 1)), Ef, Ff, ["sensor", "sensor", "actuator"])


def test_example_13_2_lip100():
    pl = lip100()
    pre = prechecks(pl, list(pl.faults))
    assert pre["rho"] == [0, 0, 1]
    np.testing.assert_allclose(pre["F_iso"], np.diag([1.0, 1.0, -6.1343]), atol=1e-12)
    z = sorted(x["value"][0] for x in pre["transmission_zeros"])
    np.testing.assert_allclose(z, [-4.5654, 0.0, 4.3165], atol=2e-4)
    assert not pre["thm_13_8"]["holds"]
    with pytest.raises(MethodNotApplicable, match="transmission zeros"):
        design_isolation_filter(pl, _opts(postfilter="off"))
    res = design_isolation_filter(pl, _opts(postfilter_poles=[-1.0, -3.0]))  # Example 13.4's (s+1)(s+3)
    L, V = res.generator.matrices["L"], res.generator.matrices["V"]
    np.testing.assert_allclose(L[:, 2], [-1.95, -13.7429, 0.1979, 0.6960], rtol=1e-3)
    np.testing.assert_allclose(L[:, :2], 0, atol=1e-12)
    np.testing.assert_allclose(V, np.diag([1, 1, -0.1630]), atol=1e-4)
    eig = sorted(np.real(x[0]) for x in res.checks["eig_A_minus_LC"])
    np.testing.assert_allclose(eig, [-4.5654, -2.0, 0.0, 4.3165], atol=2e-4)
    assert res.generator.system.is_stable()
    assert res.checks["diagonal_test"]["criterion"]["value"] <= 1e-6
    assert any("s = 0" in w for w in res.warnings)
    # r = R(s) diag(1, 1, 1/(s+2)) f with R = s(s − 4.3165)/((s+1)(s+3)) (Example 13.4; no (s − 4.4924) factor)
    from fdi_cli.design.internal import internal_form

    s = np.array([0.7j, 2.0 + 1j])
    G = internal_form(pl, res.generator.system).block("f").freqresp(s)
    z1 = 4.316511443
    Rs = s * (s - z1) / ((s + 1) * (s + 3))
    np.testing.assert_allclose(G[:, 0, 0], Rs, rtol=1e-5)
    np.testing.assert_allclose(G[:, 2, 2], Rs / (s + 2), rtol=1e-5)


def test_example_13_3_vehicle():
    A = np.array([[-3.0551, -0.9750], [29.8597, -3.4196]])
    B = np.array([[1.12], [40.9397]])
    C = np.array([[-152.7568, 1.2493], [0, 1]])
    D = np.array([[56], [0.0]])
    pl = _plant(A, B, C, D, np.array([[0, 1], [0, 0.0]]), np.array([[0, 0], [1, 0.0]]), ["sensor", "process"])
    res = design_isolation_filter(pl, _opts())
    M = res.generator.matrices
    np.testing.assert_allclose(M["F_iso"], [[0, -152.7568], [1, 0]], atol=1e-10)
    np.testing.assert_allclose(M["L"], [[0.0069, 0], [-0.1955, 0]], atol=1e-4)
    np.testing.assert_allclose(M["V"], [[0, 1], [-0.0065, 0]], atol=1e-4)
    eig = sorted(np.real(x[0]) for x in res.checks["eig_A_minus_LC"])
    np.testing.assert_allclose(eig, [-3.1754, -2.0], atol=1e-4)
    assert res.checks["diagonal_test"]["ratio"] <= 1e-8
    assert res.generator.signatures == {"f1": (1, 0), "f2": (0, 1)}


def _random_pfis_plant(rng, extra_outputs=0):
    kf = int(rng.integers(2, 4))
    m = kf + extra_outputs
    n = int(rng.integers(kf, kf + 3))
    A = rng.standard_normal((n, n))
    A -= (max(np.linalg.eigvals(A).real) + rng.uniform(0.2, 2)) * np.eye(n)
    B = rng.standard_normal((n, 1))
    C = rng.standard_normal((m, n))
    D = rng.standard_normal((m, 1)) * (rng.random() < 0.5)
    Ef, Ff, kinds = np.zeros((n, kf)), np.zeros((m, kf)), []
    for j in range(kf):
        if rng.random() < 0.3:
            Ff[j % m, j] = 1.0
            kinds.append("sensor")
        else:
            Ef[:, j] = rng.standard_normal(n)
            kinds.append("process")
    return _plant(A, B, C, D, Ef, Ff, kinds)


@pytest.mark.parametrize("extra", [0, 1])
def test_random_plants_diagonal_and_stable(extra):
    """≥ 50 seeded random plants satisfying Thm 13.8 per case: diagonal f → r (largest off-diagonal
    gain ≤ 1e-8 × smallest diagonal gain on the grid) and stable; violating plants raise naming the
    condition."""
    rng = np.random.default_rng(1300 + extra)
    ok = refused = 0
    while ok < 50:
        pl = _random_pfis_plant(rng, extra)
        pre = prechecks(pl, list(pl.faults))
        if not pre["thm_13_8"]["holds"]:
            if refused < 5:
                with pytest.raises(MethodNotApplicable, match="transmission zeros|F_iso|rank"):
                    design_isolation_filter(pl, _opts(postfilter="off"))
                refused += 1
            continue
        res = design_isolation_filter(pl, _opts(poles=[-float(rng.uniform(0.5, 5))]))
        dt = res.checks["diagonal_test"]
        assert dt["ratio"] <= 1e-8, dt
        assert res.generator.system.is_stable()
        ok += 1
    assert refused >= 1 or extra  # with m > k_f generic plants have no transmission zeros


def test_violations_raise_with_condition():
    rng = np.random.default_rng(5)
    pl = _random_pfis_plant(rng)
    Ef = pl.Ef.copy()
    Ff = pl.Ff.copy()
    Ef[:, 1], Ff[:, 1] = Ef[:, 0], Ff[:, 0]  # two identical faults: rank G_yf < k_f
    from dataclasses import replace

    with pytest.raises(MethodNotApplicable, match="rank G_yf"):
        design_isolation_filter(replace(pl, Ef=Ef, Ff=Ff), _opts())
    # k_f > m
    kf = pl.m + 1
    n = pl.n
    pl2 = _plant(pl.A, pl.B, pl.C, pl.D, rng.standard_normal((n, kf)), np.zeros((pl.m, kf)))
    with pytest.raises(MethodNotApplicable, match="Cor. 13.1"):
        design_isolation_filter(pl2, _opts())

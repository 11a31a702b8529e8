"""Fault isolation filter, Alg. 13.3 / Thm 13.8 (Ding 2008, Sec. 13.3.3; Examples 13.2–13.4)."""

from __future__ import annotations

import numpy as np
import pytest

from fdi_cli.design.isolation.filter import OPTIONS, design_isolation_filter, prechecks
from fdi_cli.errors import MethodNotApplicable
from fdi_cli.model.options import validate_options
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
    from fdi_cli.model.internal import internal_form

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


# ---- discrete time: z = 1 is DC, the unit disc is the stability region ------------------------------------

def _random_dt_plant(rng, i, extra):
    """Seeded DT plant: alternately a ZOH-sampled (Plant.c2d) and a directly discrete random plant, faults
    cycling through process / sensor / actuator, every fourth plant unstable (A − LC does not depend on it)."""
    from conftest import random_plant

    kf = 2 + i % 2
    kinds = [("process", "sensor"), ("actuator", "process", "sensor"), ("sensor", "process"),
             ("process", "process", "sensor")][i % 4]
    kw = dict(n=kf + int(rng.integers(0, 3)), m=kf + extra, ku=1, kd=0, kf=kf, ts=float(rng.choice([0.01, 0.1, 0.5])),
              stable=i % 4 != 3, fault_kinds=kinds)
    if i % 2:
        return random_plant(rng, domain="discrete", **kw)
    return random_plant(rng, **kw).c2d(kw["ts"])


def _dt_fault_response(pl, gen, z):
    from fdi_cli.model.internal import internal_form

    return internal_form(pl, gen).block("f").freqresp(np.asarray(z, complex))


def _postfilter_gain(checks, z):
    """R(z) = Π(z − z_k)/Π(z − a_k) of the stabilising post-filter (1 without one)."""
    pf = checks.get("postfilter")
    if pf is None:
        return np.ones_like(z)
    zk, ak = ([complex(*v) for v in pf[k]] for k in ("zeros", "poles"))
    return np.prod([z - x for x in zk], axis=0) / np.prod([z - x for x in ak], axis=0)


@pytest.mark.parametrize("extra", [0, 1])
def test_random_dt_plants_diagonal_stable_unit_dc_gain_at_z1(extra):
    """≥ 20 seeded random DT plants per case (m = k_f and m > k_f; with ``gain: dc``): every pole inside the
    unit disc, f → r diagonal on a unit-circle grid (largest off-diagonal ≤ 1e-8 × smallest diagonal gain),
    and t_ii(z) = R(z) μ_i/p_i(z) with R(1) μ_i/p_i(1) = R(1) — unit DC gain at z = 1 without a post-filter
    (Ding 2008, Alg. 13.3 / Thm 13.8 with z for s). Before the fix μ_i = p_i(0) gave t_ii(1) = −a/(1 − a)."""
    rng = np.random.default_rng(1310 + extra)
    theta = np.logspace(-3, np.log10(0.999 * np.pi), 120)
    ok = post = 0
    for i in range(60):
        pl = _random_dt_plant(rng, i, extra)
        if not prechecks(pl, list(pl.faults))["F_iso_left_invertible"]:
            continue
        a = float(rng.uniform(0.05, 0.9))
        res = design_isolation_filter(pl, _opts(poles=[a], gain="dc"))
        gen, c = res.generator.system, res.checks
        assert gen.discrete and np.max(np.abs(gen.poles())) < 1
        z = np.concatenate([[1.0], np.exp(1j * theta)])
        G = _dt_fault_response(pl, gen, z)
        k = G.shape[1]
        off = np.abs(G[:, ~np.eye(k, dtype=bool)]).max()
        diag = np.abs(np.stack([G[1:, j, j] for j in range(k)])).min()
        assert off <= 1e-8 * diag, (i, off, diag)
        want = np.stack([mu * np.ones_like(z) if len(p) == 1 else mu / np.polyval(p, z)
                         for mu, p in zip(c["mu"], c["p_i"])], 1) * _postfilter_gain(c, z)[:, None]
        np.testing.assert_allclose(np.stack([G[:, j, j] for j in range(k)], 1), want, rtol=1e-7, atol=1e-9)
        R1 = _postfilter_gain(c, np.ones(1))[0]
        np.testing.assert_allclose(np.diagonal(G[0]), np.full(k, R1), rtol=1e-7, atol=1e-9)  # unit DC gain · R(1)
        ok += 1
        post += "postfilter" in c
    assert ok >= 20 and (post >= 5 or extra), (ok, post)  # m > k_f: generically no transmission zeros


def test_dt_poles_live_in_the_unit_disc():
    """Default p_i roots e^{−2 t_s} (the CT default −2 mapped by e^{s t_s}); CT poles are refused."""
    pl = lip100().c2d(0.1)
    res = design_isolation_filter(pl, _opts(postfilter_poles=[0.5, 0.5]))
    np.testing.assert_allclose(res.checks["p_i"][2], [1, -np.exp(-0.2)], rtol=1e-12)
    for name in ("poles", "postfilter_poles"):
        with pytest.raises(MethodNotApplicable, match=rf"{name} must be stable, \|z\| < 1"):
            design_isolation_filter(pl, _opts(**{name: [-2.0, -3.0]}))


def test_example_13_4_sampled_postfilter_zero_at_z1():
    """LIP100 sampled (ZOH, t_s = 0.01): the transmission zeros 0 and 4.3165 of Example 13.2 become z = 1
    and e^{4.3165 t_s}; the post-filter R(z) = (z − 1)(z − e^{4.3165 t_s})/((z − e^{−t_s})(z − e^{−4.3165 t_s}))
    (Example 13.4's rule in s, mapped) cancels them, r = R(z) diag(1, 1, 1/(z − e^{−2 t_s})) f, and the
    zero at z = 1 (DC) is warned about."""
    ts, z1 = 0.01, 4.316511443
    res = design_isolation_filter(lip100().c2d(ts), _opts())
    zk = sorted(x[0] for x in res.checks["postfilter"]["zeros"])
    ak = sorted(x[0] for x in res.checks["postfilter"]["poles"])
    np.testing.assert_allclose(zk, [1.0, np.exp(z1 * ts)], rtol=1e-6)  # sampled zeros: e^{s t_s} + O(t_s³)
    np.testing.assert_allclose(ak, [1 / zk[1], np.exp(-ts)], rtol=1e-12)  # e^{−ln(z_k)}, e^{−1·t_s}
    assert any("z = 1" in w for w in res.warnings)
    assert res.generator.system.is_stable() and res.checks["diagonal_test"]["ratio"] <= 1e-8
    z = np.array([np.exp(0.3j), 0.5 + 0.2j, -0.7])
    G = _dt_fault_response(lip100().c2d(ts), res.generator.system, z)
    R = (z - 1) * (z - zk[1]) / ((z - ak[0]) * (z - ak[1]))
    np.testing.assert_allclose(G[:, 0, 0], R, rtol=1e-7)
    np.testing.assert_allclose(G[:, 2, 2], R / (z - np.exp(-2 * ts)), rtol=1e-7)

"""Geometric approach to perfect fault isolation, Ding 2008, Sec. 13.3.2 (Thm 13.7, Alg. 13.2), full-order
equivalent (Ch. 12–14 digest C13.7). Simulations are noise-free."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from conftest import random_plant
from fault_simulation import simulate_faults

from fdi_cli.design.isolation.geometric import OPTIONS, design_isolation_geometric
from fdi_cli.errors import MethodNotApplicable
from fdi_cli.model.options import validate_options as vo
from fdi_cli.model.plant import Fault
from fdi_cli.numerics.linalg import null_space
from fdi_cli.numerics.statespace import SS
from fdi_cli.numerics.zeros import minimal_realisation
from fdi_cli.spec import load_spec

BENCH = Path(__file__).resolve().parents[3] / "specs" / "benchmarks"


def _geo(plant, opts=None):
    return design_isolation_geometric(plant, vo(OPTIONS, opts or {}, "d", None))


def _plant(s):
    """Seeded random plant with k_f = m process faults (F_f = 0), n = 2..6, m = 1..3; about 40 % of the
    fault directions lie in ker C (ρ_i = 2); every 5th A unstable, every 4th discrete."""
    rng = np.random.default_rng(5000 + s)
    n = 2 + s % 5
    m = min(1 + s % 3, n)
    base = random_plant(rng, n=n, m=m, ku=1, kd=1, kf=1, stable=s % 5 != 2, feedthrough=bool(s % 2),
                        domain="discrete" if s % 4 == 3 else "continuous")
    Ef = rng.standard_normal((n, m))
    N = null_space(base.C)
    for j in range(m):
        if N.shape[1] and n > m and rng.random() < 0.4:
            Ef[:, j] = N @ rng.standard_normal(N.shape[1])
    return replace(base, Ef=Ef, Ff=np.zeros((m, m)), faults=tuple(Fault(f"f{j + 1}", "process", j) for j in range(m)))


def _alg_13_3(pl, rho):
    """Alg. 13.3 (13.23)–(13.26) for F_f = 0, k_f = m, p_i = (p + 2)^ρ_i (e^{-2 ts} in discrete time), μ = 1."""
    from fdi_cli.design.isolation.filter import detectability_indices, isolation_gains

    pole = np.exp(-2 * pl.ts) if pl.discrete else -2.0
    r, Fiso = detectability_indices(pl.A, pl.C, pl.Ef, pl.Ff)
    assert r == rho
    L, V, _, _ = isolation_gains(pl.A, pl.C, pl.Ef, pl.Ff, r, Fiso, [np.full(k, pole) for k in r], np.ones(pl.m))
    return SS(pl.A - L @ pl.C, np.hstack([pl.B - L @ pl.D, L]), -V @ pl.C, np.hstack([-V @ pl.D, V]), pl.ts if pl.discrete else None)


def test_random_plants_diagonal_stable_and_equal_to_alg_13_3():
    """≥ 50 random plants meeting Thm 13.7: stable, f → r diagonal to 1e-8 at every grid frequency, identity
    signatures. With k_f = m the generator is unique for given p_i, μ_i (R_y = diag(t_i) G_yf^{-1}), so its
    [u; y] → r transfer must equal that of Alg. 13.3 (isolation-filter) — an independent construction."""
    done, with_rho2, worst = 0, 0, 0.0
    for s in range(80):
        pl = _plant(s)
        try:
            res = _geo(pl)
        except MethodNotApplicable as exc:  # random zeros in the RHP, or F_iso singular
            assert "transmission zeros" in exc.condition or "F_iso" in exc.condition, exc.condition
            continue
        gen = res.generator.system
        assert gen.is_stable()
        worst = max(worst, res.checks["diagonal_test"]["ratio_per_frequency"])
        m = pl.m
        for i, f in enumerate(pl.faults):
            assert res.generator.signatures[f.name] == tuple(int(j == i) for j in range(m))
        ref = _alg_13_3(pl, res.checks["rho"])
        pts = np.exp(1j * np.array([0.2, 1.0, 2.5])) * 1.05 if pl.discrete else np.array([0.4 + 1j, 2.5j, 0.1 - 0.3j])
        a, b = gen.freqresp(pts), ref.freqresp(pts)
        assert np.abs(a - b).max() <= 1e-9 * np.abs(b).max(), s
        with_rho2 += 2 in res.checks["rho"]
        done += 1
    assert done >= 50 and with_rho2 >= 10 and worst <= 1e-8, (done, with_rho2, worst)


def test_decomposition_and_full_order_is_minimal():
    """Step 1 gives dim S_f = Σρ_i and eig(Ā₂) = the transmission zeros; the generator has McMillan degree n
    (why the printed order-Σρ_i filter cannot exist when there are zeros, module docstring)."""
    from fdi_cli.design.isolation.filter import prechecks

    seen = 0
    for s in range(40):
        pl = _plant(s)
        try:
            res = _geo(pl)
        except MethodNotApplicable:
            continue
        ck = res.checks
        assert ck["dim_S_f"] == sum(ck["rho"])
        z = np.array([complex(*v) for v in ck["transmission_zeros"]])
        pre = np.array([complex(*d["value"]) for d in prechecks(pl, pl.faults)["transmission_zeros"]])
        assert z.shape == pre.shape
        if z.size:
            dist = np.abs(z[:, None] - pre[None, :]).min(axis=1)
            assert dist.max() <= 1e-6 * max(1.0, np.abs(pre).max())
        if z.size:
            g = res.generator.system
            assert minimal_realisation(g.A, g.B, g.C, g.D)[0].shape[0] == pl.n
            seen += 1
    assert seen >= 5


def test_step_response_is_mu_over_p():
    """Noise-free simulation: a step on f_i gives r_i → μ_i/p_i(0) = 1/2^ρ_i (p_i = (s + 2)^ρ_i), others ≡ 0."""
    pl = _plant(2)
    res = _geo(pl, {"mu": 1.0})
    t = np.arange(0, 12.0, pl.ts)
    for i, f in enumerate(pl.faults):
        r = simulate_faults(pl, res.generator.system, [f.column], (t >= 1.0)[None].astype(float))[0]
        assert abs(r[-1, i] - 0.5 ** res.checks["rho"][i]) <= 1e-6
        others = [j for j in range(pl.m) if j != i]
        assert np.abs(r[:, others]).max() <= 1e-9


def _dc_motor_with_load_torque():
    """The DC motor of (3.50) with its load-torque integrator x3 (x3' = M_L, x4' gains −31.07/0.005 x3): the
    integrator is not excited by f_A, so (A, E_f, C) has an invariant zero at s = 0 (not in the open LHP)."""
    dc = load_spec(BENCH / "dc_motor.yaml").plant
    pad = lambda M: np.insert(M, 2, 0.0, axis=0)  # noqa: E731 - a zero row for x3 before x4
    A = pad(np.insert(dc.A, 2, 0.0, axis=1))
    A[3, 2] = -31.07 / 0.005
    C = np.insert(dc.C, 2, 0.0, axis=1)
    return replace(dc, A=A, B=pad(dc.B), C=C, Ed=pad(dc.Ed), Ef=pad(dc.Ef),
                   faults=tuple(f for f in dc.faults if f.kind != "multiplicative"), states=())


def test_violations_name_the_condition():
    veh = load_spec(BENCH / "vehicle_lateral.yaml").plant
    with pytest.raises(MethodNotApplicable, match="F_f ≠ 0"):
        _geo(veh, {"faults": ["f1", "f2"]})
    with pytest.raises(MethodNotApplicable, match="Thm 13.7"):
        _geo(_plant(2), {"faults": ["f1"]})
    with pytest.raises(MethodNotApplicable, match="transmission zeros"):
        _geo(_dc_motor_with_load_torque(), {"faults": ["f_A"]})
    pl = _plant(1)  # m = 2: both faults in ker C A^0 and parallel C A e_i ⇒ F_iso singular
    Ef = pl.Ef.copy()
    Ef[:, 1] = 2.0 * Ef[:, 0]
    with pytest.raises(MethodNotApplicable, match="F_iso"):
        _geo(replace(pl, Ef=Ef))

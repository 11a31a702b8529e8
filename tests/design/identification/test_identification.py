"""Fault identification filters (Ding 2008, Ch. 14: Alg. 14.1, Thm 14.2, Sec. 14.4–14.5; Examples 14.1, §12.3.6)."""

from __future__ import annotations

import numpy as np
import pytest
from fault_simulation import simulate_faults

from fdi_cli.design.identification.perfect import (
    LCF_OPTIONS,
    PFI_OPTIONS,
    TWO_STEP_OPTIONS,
    design_lcf,
    design_pfi,
    design_two_step,
)
from fdi_cli.errors import MethodNotApplicable
from fdi_cli.model.options import validate_options as vo
from fdi_cli.model.plant import DisturbanceGroup, Fault, Plant
from fdi_cli.numerics.statespace import SS

A_V = np.array([[-3.0551, -0.9750], [29.8597, -3.4196]])
B_V = np.array([[1.12], [40.9397]])
C_V = np.array([[-152.7568, 1.2493], [0, 1]])
D_V = np.array([[56], [0.0]])


def _plant(A, B, C, D, Ef, Ff, Ed=None, Fd=None, ts=0.01, kinds=None):
    n, m, kf = A.shape[0], C.shape[0], Ef.shape[1]
    Ed = np.zeros((n, 0)) if Ed is None else Ed
    Fd = np.zeros((m, Ed.shape[1])) if Fd is None else Fd
    kinds = kinds or ["process"] * kf
    return Plant(A=A, B=B, C=C, D=D, Ed=Ed, Fd=Fd, Ef=Ef, Ff=Ff, ts=ts, inputs=("u",),
                 outputs=tuple(f"y{i}" for i in range(m)),
                 disturbances=tuple(DisturbanceGroup(f"d{i}", (i,)) for i in range(Ed.shape[1])),
                 faults=tuple(Fault(f"f{i + 1}", k, i) for i, k in enumerate(kinds)))


def example_12_3():
    A = np.array([[-3, -0.5, 0.8, 1], [1, -4, 0, -1], [2, -3, -1, 0.5], [0, 1, -2, 0.0]])
    B = np.array([[3], [2], [1], [1.0]])
    C = np.array([[1, -0.25, -1, 0], [0, 1, 0, 1.0]])
    D = np.array([[0.5], [0.3]])
    Ed = np.array([[0.5, -1, 1], [0.8, 0.5, 0], [0, -1, 1], [0.2, 0, 0.5]])
    Ef = np.array([[-1, 0], [-0.5, 1], [0.2, 1], [-1, 0.0]])
    Fd = np.array([[0.5, 1, 0], [1, 0, 1.0]])
    Ff = np.array([[1, 0], [0, 1.5]])
    return _plant(A, B, C, D, Ef, Ff, Ed, Fd)


def test_example_14_1_postfilter_nominal_model():
    """Alg. 14.1 on the vehicle sensor faults with the printed L: R(s) = I + C(sI − A)^{-1} L; the
    numbers of the nominal model (3.76) (digest §2.10; the book's print used C'_αV = 98600)."""
    pl = _plant(A_V, B_V, C_V, D_V, np.zeros((2, 2)), np.eye(2), kinds=["sensor", "sensor"])
    L = np.array([[0.0133, 0.0001], [0, 1.0004]])
    res = design_pfi(pl, vo(PFI_OPTIONS, {"L": L.tolist()}, "d", None))
    M = res.generator.matrices
    R = SS(M["R_A"], M["R_B"], M["R_C"], M["R_D"])
    s = np.array([1j, 2 + 1j, 5j])
    G = R.freqresp(s)
    den = s ** 2 + 6.4747 * s + 39.5604
    np.testing.assert_allclose(G[:, 0, 0] * den, s ** 2 + 4.4430 * s + 33.1091, rtol=1e-4)
    np.testing.assert_allclose(G[:, 0, 1] * den, 1.2345 * s + 152.7672, rtol=1e-4)
    np.testing.assert_allclose(G[:, 1, 0] * den, 0.3971, rtol=1e-3)
    np.testing.assert_allclose(G[:, 1, 1] * den, s ** 2 + 7.4751 * s + 42.6197, rtol=1e-4)
    assert res.checks["identity_error"] < 1e-9


def test_lcf_reproduces_pmin_sdfa_gains_of_12_3_6():
    """Thm 14.2 with (E_f, F_f) is the PMin-SDFA filter of §12.3.6: L_1, V_1 (digest §2.3)."""
    pl = example_12_3()
    res = design_lcf(pl, vo(LCF_OPTIONS, {}, "d", None))
    L1 = [[-0.9735, 0.1323], [-0.5639, 0.5791], [-0.2118, 0.6198], [-0.4837, 0.4439]]
    np.testing.assert_allclose(res.generator.matrices["L"], L1, atol=1e-4)
    np.testing.assert_allclose(res.generator.matrices["V"], [[1, 0], [0, 0.6667]], atol=1e-4)
    # RHP zeros 0.2026 ± 1.8013j: not PFI; the notes say f̂ is an all-pass-filtered f
    assert any("all-pass" in n for n in res.notes)
    with pytest.raises(MethodNotApplicable, match="Cor. 14.1"):
        design_pfi(pl, vo(PFI_OPTIONS, {}, "d", None))


@pytest.mark.slow
def test_12_3_6_residual_norms():
    """Fig. 12.9: ‖r_1‖₂ ≈ 25.45 (L1, V1 = fid-lcf) and ‖r_2‖₂ ≈ 21.46 (unified solution L2, V2),
    2000 s, dt = 0.01, d_1 uniform ±0.1 held 0.1 s (digest: ±2 % seed dependence; 1 % asserted)."""
    from scipy.linalg import expm, solve_continuous_are

    pl = example_12_3()
    res = design_lcf(pl, vo(LCF_OPTIONS, {}, "d", None))
    A, C, Ed, Fd, Ef, Ff = pl.A, pl.C, pl.Ed, pl.Fd, pl.Ef, pl.Ff
    R = Fd @ Fd.T
    Y = solve_continuous_are(A.T, C.T, Ed @ Ed.T, R, s=Ed @ Fd.T)
    L2 = (Y @ C.T + Ed @ Fd.T) @ np.linalg.inv(R)
    w, U = np.linalg.eigh(R)
    V2 = U @ np.diag(w ** -0.5) @ U.T
    dt = 0.01
    t = np.arange(0, 2000, dt)
    rng = np.random.default_rng(0)
    hold = int(0.1 / dt)
    d1 = np.repeat(rng.uniform(-0.1, 0.1, t.size // hold + 1), hold)[: t.size]
    d2 = 0.1 * np.sin(0.1 * t)
    f0, f1 = 0.02, 0.06
    d3 = 0.1 * np.sin(2 * np.pi * (f0 * t + (f1 - f0) / (2 * t[-1]) * t ** 2))
    f = np.stack([0.75 * (t >= 1200), 0.4 * (t >= 1000)], axis=1)
    W = np.hstack([np.stack([d1, d2, d3], 1), f])
    norms = []
    for L, V in ((res.generator.matrices["L"], res.generator.matrices["V"]), (L2, V2)):
        Ao = A - L @ C
        E = np.hstack([Ed - L @ Fd, Ef - L @ Ff])
        Fo = np.hstack([Fd, Ff])
        n = 4
        Mx = np.zeros((n + 5, n + 5))
        Mx[:n, :n], Mx[:n, n:] = Ao, E
        Ex = expm(Mx * dt)
        Ad, Bd = Ex[:n, :n], Ex[:n, n:]
        from fdi_cli.simulate.lti import simulate

        r = simulate(SS(Ad, Bd, V @ C, V @ Fo, dt), W)[0]
        norms.append(float(np.sqrt(np.sum(r ** 2) * dt)))
    assert norms[0] == pytest.approx(25.45, rel=0.01)
    assert norms[1] == pytest.approx(21.46, rel=0.01)
    fn = float(np.sqrt(np.sum(f ** 2) * dt))
    assert norms[0] > fn > norms[1]


def _sensor_plant(rng, n=3, m=2, extra_process=False):
    A = rng.standard_normal((n, n))
    A -= (max(np.linalg.eigvals(A).real) + 1.0) * np.eye(n)
    B = rng.standard_normal((n, 1))
    C = rng.standard_normal((m, n))
    D = np.zeros((m, 1))
    Ef = np.zeros((n, m))
    Ff = np.eye(m)
    kinds = ["sensor"] * m
    if extra_process:  # m = 3 outputs, 2 faults: one sensor, one process fault reaching y directly
        Ef = np.column_stack([np.zeros(n), rng.standard_normal(n)])
        Ff = np.zeros((m, 2))
        Ff[0, 0] = 1.0
        Ff[:, 1] = rng.standard_normal(m)
        kinds = ["sensor", "process"]
    return _plant(A, B, C, D, Ef, Ff, kinds=kinds)


@pytest.mark.parametrize("extra", [False, True])
def test_pfi_tracks_step_and_ramp(extra):
    """Where PFI exists, f̂ tracks f (step and ramp) with error ≤ 1e-6 relative after the transient."""
    rng = np.random.default_rng(14 + extra)
    pl = _sensor_plant(rng, 3, 3 if extra else 2, extra)
    res = design_pfi(pl, vo(PFI_OPTIONS, {}, "d", None))
    gen = res.generator
    t = np.arange(0, 40, 0.01)
    step = 1.5 * (t >= 5)
    ramp = 0.3 * np.clip(t - 5, 0, None)
    for f in pl.faults:
        for sig in (step, ramp):
            r = simulate_faults(pl, gen.system, [f.column], sig[None], u=np.sin(t)[:, None])[0]
            est = r[:, gen.estimates[f.name]]
            err = np.abs(est - sig)[t > 30].max()
            assert err <= 1e-6 * np.abs(sig).max(), (f.name, err)
            others = [gen.estimates[g.name] for g in pl.faults if g.name != f.name]
            assert np.abs(r[t > 30][:, others]).max() <= 1e-6 * np.abs(sig).max()


def test_two_step_estimates_filtered_fault_and_says_so():
    """Component faults (F_f = 0): PFI impossible (zeros at ∞, Cor. 14.1); the two-step FIF estimates
    f/(τs+1)^ρ: a step is tracked (error → 0), and the notes say what is estimated."""
    rng = np.random.default_rng(3)
    n, m = 3, 2
    A = rng.standard_normal((n, n))
    A -= (max(np.linalg.eigvals(A).real) + 1.0) * np.eye(n)
    Ef = rng.standard_normal((n, 2))
    C = rng.standard_normal((m, n))
    pl = _plant(A, rng.standard_normal((n, 1)), C, np.zeros((m, 1)), Ef, np.zeros((m, 2)))
    with pytest.raises(MethodNotApplicable, match="zeros at infinity"):
        design_pfi(pl, vo(PFI_OPTIONS, {}, "d", None))
    from fdi_cli.design.isolation.filter import prechecks

    if not prechecks(pl, list(pl.faults))["thm_13_8"]["holds"]:
        with pytest.raises(MethodNotApplicable):
            design_two_step(pl, vo(TWO_STEP_OPTIONS, {}, "d", None))
        return
    res = design_two_step(pl, vo(TWO_STEP_OPTIONS, {"tau": 0.2}, "d", None))
    assert all("low-pass" in n for n in res.notes if n.startswith("f̂"))
    gen = res.generator
    t = np.arange(0, 30, 0.01)
    step = 2.0 * (t >= 5)
    for f in pl.faults:
        r = simulate_faults(pl, gen.system, [f.column], step[None])[0]
        est = r[:, gen.estimates[f.name]]
        assert np.abs(est - step)[t > 25].max() <= 1e-6 * 2.0


def _dt_two_step_plants():
    """Seeded DT plants where the two-step FIF exists (Alg. 13.3 with stable zeros): ZOH-sampled and directly
    discrete, static (sensor, ρ = 0) and dynamic (process / actuator, ρ = 1) channels, m = k_f and m > k_f, and
    one with ρ = (2, 2) (process faults in ker C)."""
    from conftest import random_plant
    from scipy.linalg import null_space

    from fdi_cli.design.isolation.filter import prechecks

    out = []
    rng = np.random.default_rng(1405)
    for i in range(12):
        kinds = [("process", "sensor"), ("actuator", "sensor"), ("sensor", "sensor"), ("process", "process")][i % 4]
        kw = dict(n=3, m=2 + (i % 3 == 2), ku=1, kd=0, kf=2, ts=[0.05, 0.1, 0.2][i % 3], fault_kinds=kinds)
        pl = random_plant(rng, domain="discrete", **kw) if i % 2 else random_plant(rng, **kw).c2d(kw["ts"])
        if prechecks(pl, list(pl.faults))["thm_13_8"]["holds"]:
            out.append(pl)
    pl = random_plant(rng, n=4, m=2, ku=1, kd=0, kf=2, ts=0.1, domain="discrete", fault_kinds=("process",))
    from dataclasses import replace

    out.append(replace(pl, Ef=null_space(pl.C) @ rng.standard_normal((2, 2))))
    return out


def test_dt_two_step_tracks_step_and_ramp():
    """Discrete plants (before: refused; a first attempt normalised μ_i = p_i(0) and estimated a step of 2 with
    error 5.08): p_i = (z − a)^{ρ_i}, a = e^{−t_s/τ}, μ_i = p_i(1), so f̂_i = ((1 − a)/(z − a))^{ρ_i} f_i —
    f itself on static channels. Noise-free, with u ≠ 0: f̂ equals the stated filter's output (≤ 1e-6
    relative), a step is tracked exactly after the transient, a ramp with the stated lag ρ t_s/(1 − a), the
    other estimates stay at 0."""
    import re

    from scipy.signal import lfilter

    plants = _dt_two_step_plants()
    assert len(plants) >= 8
    seen_rho = set()
    for pl in plants:
        tau = 2 * pl.ts
        res = design_two_step(pl, vo(TWO_STEP_OPTIONS, {"tau": tau}, "d", None))
        gen, c = res.generator, res.checks
        a = np.exp(-pl.ts / tau)
        assert gen.system.discrete and gen.system.is_stable()
        k = np.arange(400)
        step, ramp = 2.0 * (k >= 20), 0.05 * np.clip(k - 20, 0, None)
        for f, rho, mu, p in zip(pl.faults, c["prechecks"]["rho"], c["mu"], c["p_i"]):
            seen_rho.add(rho)
            np.testing.assert_allclose(p, np.poly(np.full(rho, a)), rtol=1e-12)
            assert mu == pytest.approx(np.polyval(p, 1.0), rel=1e-12)
            note = next(n for n in res.notes if n.startswith(f"f̂_{f.name} ="))
            if rho == 0:
                assert c["estimated"][f.name] == "f" and "perfect identification" in note
                lag = 0.0
            else:
                assert f"(z − {a:.6g}))^{rho}" in c["estimated"][f.name]
                lag = float(re.search(r"lag of ([0-9.e+-]+) s", note).group(1))
                assert lag == pytest.approx(rho * pl.ts / (1 - a), rel=1e-5)
            b = np.concatenate([np.zeros(rho), [mu]])
            for sig, late in ((step, step), (ramp, 0.05 * (k - 20 - lag / pl.ts))):
                r = simulate_faults(pl, gen.system, [f.column], sig[None], u=np.sin(0.3 * k)[:, None])[0]
                est = r[:, gen.estimates[f.name]]
                scale = np.abs(sig).max()
                assert np.abs(est - lfilter(b, p, sig)).max() <= 1e-6 * scale, f.name
                assert np.abs(est - late)[k > 300].max() <= 1e-6 * scale, (f.name, rho)
                others = [gen.estimates[g.name] for g in pl.faults if g.name != f.name]
                assert np.abs(r[:, others]).max() <= 1e-6 * scale
    assert seen_rho == {0, 1, 2}

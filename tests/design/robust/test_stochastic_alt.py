"""Ding 2008, Sec. 8.5, Alg. 8.4 (``stochastic-refmodel-alt``, fdi_cli.design.robust.stochastic_mean_variance).

The promise of the design — Σ_{j≤k}‖r̄ − r_ref‖² ≤ α² Σ‖[d; f]‖² and Σ_{j≤k} E‖r − r̄‖² ≤ γ² Σ‖[u; d; f]‖²
(digest ch08-09 §1.14, (8.96)–(8.97)) — is checked independently of the LMIs: by a Monte Carlo that samples the
stochastic parameters p_i(k) (≥ 2000 runs, normal and uniform), by the exact second-moment recursion of the
augmented system (8.57)–(8.58), and by the H∞ norm of the mean tracking-error system ξ (Thm 8.2 system).
Example 8.3 (the only printed data of Sec. 8.5): the printed solution is a feasible point of (8.98)/(8.101).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fdi_cli.design.registry import get_method
from fdi_cli.errors import MethodNotApplicable
from fdi_cli.model.plant import Fault, Plant
from fdi_cli.model.uncertainty import Stochastic

A_D = np.array([[0.6333, -0.0672], [2.0570, 0.6082]])
B_D = np.array([[-0.0653], [3.4462]])
C_Y = np.array([[0.0, 1.0]])
A_1 = 1e-4 * np.array([[-0.0388, 0.0024], [0.1208, -0.0201]])
B_1 = 1e-4 * np.array([[0.0108], [0.3952]])
z = np.zeros


def _vehicle():
    """Ex. 8.3 vehicle (Ts = 0.1 s) with assumed E_d, F_d (not printed) and the ΔC_αV term scaled by 50
    (variance 5000²/3/2500, i.e. ΔC_αV uniform on ±5000), as in tests/design/robust/test_design_ch8.py; plus a V-visible F_d term."""
    Ed, Fd = np.hstack([0.1 * B_D, z((2, 1))]), np.array([[0.0, 0.05]])
    U = Stochastic(({"A": A_1 * 50, "B": B_1 * 50, "C": z((1, 2)), "D": z((1, 1)), "Ed": z((2, 2)),
                     "Fd": np.array([[0.0, 1e-3]])},), (5000.0 ** 2 / 3 / 2500,))
    plant = Plant(A_D, B_D, C_Y, z((1, 1)), Ed, Fd, z((2, 1)), np.eye(1), domain="discrete", ts=0.1,
                  faults=(Fault("f_r", "sensor", 0),), meta={"uncertainty": U})
    return plant, U


def _two_term():
    """A 3-state, 2-output, two-parameter plant with uncertain C, D, E_d and F_d (every column of Ñ_i used)."""
    A = np.array([[0.5, 0.2, 0.0], [-0.1, 0.6, 0.1], [0.0, 0.2, 0.3]])
    B = np.array([[1.0], [0.0], [0.5]])
    C = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]])
    D = np.array([[0.0], [0.1]])
    Ed = np.array([[0.2, 0.0], [0.1, 0.0], [0.0, 0.0]])
    Fd = np.array([[0.0, 0.1], [0.05, 0.0]])
    Ef, Ff = np.array([[0.0], [1.0], [0.0]]), np.array([[1.0], [0.0]])
    t1 = {"A": 0.1 * np.eye(3), "B": np.array([[0.1], [0.0], [0.0]]), "C": np.array([[0.1, 0, 0], [0, 0, 0]]),
          "D": np.array([[0.05], [0.0]]), "Ed": 0.05 * np.ones((3, 2)), "Fd": np.array([[0.02, 0], [0, 0]])}
    t2 = {"A": np.array([[0, 0.1, 0], [0, 0, 0], [0.1, 0, 0]]), "B": z((3, 1)), "C": np.array([[0, 0, 0], [0, 0.1, 0]]),
          "D": z((2, 1)), "Ed": z((3, 2)), "Fd": z((2, 2))}
    U = Stochastic((t1, t2), (0.5, 0.3))
    plant = Plant(A, B, C, D, Ed, Fd, Ef, Ff, domain="discrete", ts=1.0, faults=(Fault("f1", "actuator", 0),),
                  meta={"uncertainty": U})
    return plant, U


def _augmented(plant, U, L, V):
    """(8.57)–(8.58) built here from scratch: x_r = [x; e], z = [x_r; u; d; f]; N_0, N_i, C_r0, T̃_i."""
    n, ku, kf = plant.n, plant.ku, plant.kf
    A, B, C, Ed, Fd, Ef, Ff = plant.A, plant.B, plant.C, plant.Ed, plant.Fd, plant.Ef, plant.Ff
    N0 = np.block([[A, z((n, n)), B, Ed, Ef], [z((n, n)), A - L @ C, z((n, ku)), Ed - L @ Fd, Ef - L @ Ff]])
    Ns, Ts = [], []
    for t in U.terms:
        Ns.append(np.block([[t["A"], z((n, n)), t["B"], t["Ed"], z((n, kf))],
                            [t["A"] - L @ t["C"], z((n, n)), t["B"] - L @ t["D"], t["Ed"] - L @ t["Fd"], z((n, kf))]]))
        Ts.append(np.hstack([V @ t["C"], z((V.shape[0], n)), V @ t["D"], V @ t["Fd"], z((V.shape[0], kf))]))
    Cr0 = np.hstack([z((V.shape[0], n)), V @ C])
    return N0, Ns, Cr0, Ts


def _exact_variance(plant, U, L, V, w):
    """σ_r²(k) = E‖r − r̄‖² exactly, by propagating E[x_r x_rᵀ] and E[x_r] (w = [u; d; f] deterministic)."""
    N0, Ns, Cr0, Ts = _augmented(plant, U, L, V)
    nx = 2 * plant.n
    X, m = np.zeros((nx, nx)), np.zeros(nx)
    out = []
    for wk in w:
        Zm = np.block([[X, np.outer(m, wk)], [np.outer(wk, m), np.outer(wk, wk)]])
        out.append(np.trace(Cr0 @ (X - np.outer(m, m)) @ Cr0.T)
                   + sum(s * np.trace(T @ Zm @ T.T) for T, s in zip(Ts, U.variances)))
        X = N0 @ Zm @ N0.T + sum(s * N @ Zm @ N.T for N, s in zip(Ns, U.variances))
        m = N0 @ np.concatenate([m, wk])
    return np.array(out)


def _mean_error_gain(plant, L, V, Lopt, Vopt):
    """H∞ norm of [d; f] → r̄ − r_ref (the ξ system of Thm 8.2)."""
    from fdi_cli.numerics.norms import hinf_norm
    from fdi_cli.numerics.statespace import SS

    A, C, Ed, Fd, Ef, Ff, n = plant.A, plant.C, plant.Ed, plant.Fd, plant.Ef, plant.Ff, plant.n
    Ax = np.block([[A - L @ C, z((n, n))], [z((n, n)), A - Lopt @ C]])
    Bx = np.block([[Ed - L @ Fd, Ef - L @ Ff], [Ed - Lopt @ Fd, Ef - Lopt @ Ff]])
    Cx = np.hstack([V @ C, -Vopt @ C])
    Dx = np.hstack([V @ Fd - Vopt @ Fd, V @ Ff - Vopt @ Ff])
    return hinf_norm(SS(Ax, Bx, Cx, Dx, ts=plant.ts))


def _inputs(plant, N, seed):
    rng = np.random.default_rng(seed)
    u, d = rng.standard_normal((N, plant.ku)), rng.standard_normal((N, plant.kd))
    f = np.zeros((N, plant.kf))
    f[N // 2:] = 0.5
    return u, d, f


@pytest.mark.parametrize("case, dist", [("vehicle", "normal"), ("two_term", "uniform")])
def test_alg84_promise_monte_carlo(case, dist):
    """The certified α, γ hold: Monte Carlo (2500 runs, sampled p_i(k)), exact moments, H∞ of the mean error."""
    from fdi_cli.analysis.robust_generators import reference_residual, stochastic_monte_carlo

    plant, U = _vehicle() if case == "vehicle" else _two_term()
    res = get_method("stochastic-refmodel-alt").design(plant, {})
    c, g = res.checks, res.generator.matrices
    L, V = g["L"], g["V"]
    assert res.generator.system.is_stable() and c["gamma_certified"]
    assert c["gamma"] == pytest.approx(1.2 * c["gamma_min"])
    assert max(abs(e) for e in c["eig_A_minus_LC"]) < 1
    # mean part: exact (r̄ is the nominal FDF residual) and an H∞ check independent of the LMI
    assert _mean_error_gain(plant, L, V, c["L_opt"], c["V_opt"]) <= c["alpha"] * (1 + 1e-6)
    N, runs = 60, 2500
    u, d, f = _inputs(plant, N, 0)
    rbar = reference_residual(plant, L, V, d, f)
    rref = reference_residual(plant, c["L_opt"], c["V_opt"], d, f)
    wm = np.cumsum(np.sum(d ** 2, 1) + np.sum(f ** 2, 1))
    assert np.all(np.cumsum(np.sum((rbar - rref) ** 2, 1)) <= c["alpha"] ** 2 * wm * (1 + 1e-9))
    # variance part
    wv = np.cumsum(np.sum(u ** 2, 1) + np.sum(d ** 2, 1) + np.sum(f ** 2, 1))
    vbound = c["gamma"] ** 2 * wv
    exact = np.cumsum(_exact_variance(plant, U, L, V, np.hstack([u, d, f])))
    assert np.all(exact <= vbound * (1 + 1e-9))
    assert exact[-1] > 1e-3 * vbound[-1]  # the bound is not vacuous
    mc = stochastic_monte_carlo(plant, U, L, V, u, d, f, runs=runs, seed=3, dist=dist)
    cum = np.cumsum(mc["r_var"])
    assert np.all(cum <= 1.1 * vbound)  # 10 % allowance for the Monte Carlo error
    assert np.allclose(cum[-1], exact[-1], rtol=0.15)  # the Monte Carlo samples the right model
    # the sample mean agrees with the exact mean within the sampling error
    assert np.all(np.abs(mc["r_mean"] - rbar) <= 5 * np.sqrt(mc["r_var"][:, None] / runs) + 1e-12)


def test_book_literal_variance_lmi_is_not_a_bound():
    """The printed (8.101) drops trace(C_r0ᵀC_r0 E x_r x_rᵀ) (digest §1.14 [FIX]): its γ is smaller than the
    corrected one and is flagged as not certified."""
    plant, U = _vehicle()
    m = get_method("stochastic-refmodel-alt")
    book = m.design(plant, {"variance_lmi": "book"})
    corr = m.design(plant, {})
    assert not book.checks["gamma_certified"] and book.warnings
    assert book.checks["gamma_min"] < corr.checks["gamma_min"]
    g = book.generator.matrices
    u, d, f = _inputs(plant, 60, 0)
    exact = np.cumsum(_exact_variance(plant, U, g["L"], g["V"], np.hstack([u, d, f])))
    wv = np.cumsum(np.sum(u ** 2, 1) + np.sum(d ** 2, 1) + np.sum(f ** 2, 1))
    assert np.any(exact > book.checks["gamma"] ** 2 * wv)  # the printed condition does not bound the variance


def test_given_gamma_and_free_V():
    plant, _ = _vehicle()
    m = get_method("stochastic-refmodel-alt")
    a = m.design(plant, {"gamma": 5.0})
    b = m.design(plant, {"gamma": 50.0})
    assert b.checks["alpha"] <= a.checks["alpha"] * (1 + 1e-6)  # a looser variance bound admits a smaller α
    free = m.design(plant, {"V": "free", "gamma": 50.0})
    assert free.checks["alpha"] <= b.checks["alpha"] * (1 + 1e-6)
    with pytest.raises(MethodNotApplicable):
        m.design(plant, {"V": "free"})


def test_example_8_3_printed_solution_is_feasible_for_alg84():
    """Ex. 8.3 (digest §2): L = P1⁻¹Y to 1e−2, and the printed P1, P2, P3, Y, V (scaled by s, which keeps L) satisfy
    (8.98) for some α and the corrected (8.101) for some γ, with A_ref = A_d − L_opt C and σ² = 5000 (Ex. 11.2);
    E_d, F_d are not printed, so the d/f columns are empty."""
    from fdi_cli.design.robust.stochastic_mean_variance import Alg84Data

    P1 = np.array([[31.2660, 0.6697], [0.6697, 0.0419]])
    P2 = np.array([[0.9343, -0.1390], [-0.1390, 0.0483]])
    P3 = np.array([[1.3667, 0.0550], [0.0550, 0.0237]])
    Y = np.array([[-2.1358], [-0.0312]])
    V = np.array([[5.7014]])
    assert np.allclose(np.linalg.solve(P1, Y), [[-0.0796], [0.5288]], atol=1e-2)
    plant = Plant(A_D, B_D, C_Y, z((1, 1)), z((2, 0)), z((1, 0)), z((2, 0)), z((1, 0)), domain="discrete", ts=0.1)
    U = Stochastic(({"A": A_1, "B": B_1, "C": z((1, 2)), "D": z((1, 1)), "Ed": z((2, 0)), "Fd": z((1, 0))},),
                   (5000.0,))
    data = Alg84Data(plant, U, np.array([[0.2000], [1.4495]]), np.array([[5.7014]]))

    def ok(s, alpha, gsq):
        blocks = data.blocks(s * P1, s * P2, s * P3, s * Y, V, alpha, gsq, True)
        return all(np.linalg.eigvalsh(sg * (M + M.T) / 2)[0] > 0 for M, sg, _ in blocks.values())

    s = 1e4
    assert ok(s, 1e3, 1e4)
    assert not ok(s, 1e3, 1e2)  # γ matters
    assert ok(s, 1.0, 1e4) and not ok(s, 0.1, 1e4)  # α matters
    assert not ok(1.0, 1e5, 1e8)  # unscaled: P̄ does not dominate C_r0ᵀC_r0 = V²CᵀC in the corrected (8.101)


def test_registry_entry_and_applicability():
    m = get_method("stochastic-refmodel-alt")
    assert m.uses_uncertainty and m.priority <= 1
    plant, _ = _vehicle()
    assert m.applies(plant) is None
    assert m.priority < get_method("stochastic-refmodel").priority  # Alg. 8.3 stays preferred
    assert "no model uncertainty" in m.applies(replace(plant, meta={}))
    with pytest.raises(MethodNotApplicable):
        m.design(replace(plant, meta={}), {})


# ---- Task B: fdi_cli.simulate.uncertain.sampled_plant_runs ---------------------------------------------------------
@pytest.fixture(scope="module")
def dc_motor_norm_lmi():
    """DC motor benchmark, its fdf design, and the norm-lmi J_th,RMS,2 for the norm-bounded Δ (Ex. 9.1, Alg. 9.2)."""
    import dataclasses

    from fdi_cli.pipeline import assess, design_one
    from fdi_cli.spec import load_spec

    spec = load_spec("dc_motor")
    spec = dataclasses.replace(spec, evaluation={**spec.evaluation, "threshold": {"method": "norm-lmi"}},
                               simulation={**spec.simulation, "scenarios": [], "runs": 10})
    d = design_one(spec, spec.designs[0])
    th, _, _ = assess(spec, d)
    assert th["uncertainty"] == "norm-bounded uncertainty"
    return spec, d, th


def _dc_sets(plant):
    """The norm-bounded set of the spec (scalar Δ, |Δ| ≤ 100) and the same set as a polytope and a parametric box."""
    from fdi_cli.model.uncertainty import ParametricBox, Polytopic, get_uncertainty

    nb = get_uncertainty(plant)
    verts = []
    for s in (-nb.bound, nb.bound):
        pv = nb.perturbed(plant, np.array([[s]]))
        verts.append({k: np.array(getattr(pv, k)) for k in ("A", "B", "C", "D", "Ed", "Fd")})
    dB = nb.E @ nb.H
    per = {"A": z((plant.n, plant.n)), "B": dB, "C": z((plant.m, plant.n)), "D": z((plant.m, plant.ku)),
           "Ed": z((plant.n, plant.kd)), "Fd": z((plant.m, plant.kd))}
    return {"norm_bounded": nb, "polytopic": Polytopic(tuple(verts)),
            "parametric": ParametricBox(("Delta",), (-nb.bound,), (nb.bound,), (per,))}


@pytest.mark.parametrize("kind", ["norm_bounded", "polytopic", "parametric"])
def test_sampled_plant_runs_stay_below_norm_lmi_threshold(dc_motor_norm_lmi, kind):
    """No run on any sampled plant exceeds the norm-lmi threshold (its promise covers every |Δ| ≤ 100); the
    known-input part of r (R_u ≠ 0 off-nominal) stays below the threshold's u term γ_u·‖u‖₂/√T."""
    from fdi_cli.evaluation.functions import evaluate
    from fdi_cli.simulate.montecarlo import SimulationSetup, window_samples
    from fdi_cli.simulate.uncertain import sampled_plant_runs

    spec, d, th = dc_motor_norm_lmi
    plant = spec.plant
    unc = _dc_sets(plant)[kind]
    runs, count = 120, 40
    setup = SimulationSetup(plant, spec.controller, d.result.generator.system, spec.simulation, runs, 3, plant.ts)
    out = sampled_plant_runs(setup, unc, count, stream=5)
    N = setup.t.size
    assert out.r.shape == (runs, N, 1) and out.y0.shape == (N, 1) and out.u0.shape == (N, 1)
    assert np.bincount(out.extra["group"]).tolist() == [3] * count
    dBs = np.array([float(p.B[0, 0] - plant.B[0, 0]) for p in out.extra["plants"]])
    assert np.all(np.abs(dBs) <= 100 * 7e-4 * (1 + 1e-9)) and np.ptp(dBs) > 0.5 * 2 * 100 * 7e-4
    if kind != "norm_bounded":  # the vertices (box corners) come first
        assert np.allclose(sorted(dBs[:2]), [-0.07, 0.07])
    nw = window_samples(spec.evaluation.get("window"), plant.ts)
    J = evaluate(out.r, spec.evaluation["function"], nw)
    assert J.max() < th["value"], (J.max(), th["value"])
    # the uncertainty-dependent part alone, against the threshold's known-input term
    Jk = evaluate(out.extra["r_known_input"], "rms", nw)
    ku = th["known_input"]
    u2 = float(np.sqrt(np.sum(out.u0 ** 2) * plant.ts))
    u_term = ku["gamma"] * u2 / np.sqrt(nw * plant.ts)
    assert 1e-3 * u_term < Jk.max() <= u_term * (1 + 1e-6)
    # reproducible from (seed, stream)
    again = sampled_plant_runs(setup, unc, count, stream=5)
    assert np.array_equal(again.r, out.r)


def test_sampled_plant_runs_rejects_stochastic_and_bad_count(dc_motor_norm_lmi):
    from fdi_cli.errors import NumericsError
    from fdi_cli.simulate.montecarlo import SimulationSetup
    from fdi_cli.simulate.uncertain import sampled_plant_runs

    spec, d, _ = dc_motor_norm_lmi
    setup = SimulationSetup(spec.plant, spec.controller, d.result.generator.system, spec.simulation, 4, 1,
                            spec.plant.ts)
    with pytest.raises(NumericsError, match="stochastic"):
        sampled_plant_runs(setup, _vehicle()[1], 2, 1)
    with pytest.raises(NumericsError, match="count"):
        sampled_plant_runs(setup, _dc_sets(spec.plant)["polytopic"], 5, 1)

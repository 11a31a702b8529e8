"""Integrated FAR/FDR design (Ding 2008, Ch. 12; digest shared/reference/ch12-14.md §1, §2.1–2.3).

* Ex. 12.3 (§12.3.6): L₁, V₁ (Thm 12.8), L₂, V₂ (unified) to 1e-4; J_∞(L₂,V₂) = J_{1,ω=0} = 2.1533,
  J₀ = 0.16790 at ω = 1.7870 (the printed 0.1769 is the digest's digit-swap typo) to 1e-4 / 1e-3.
* Ex. 12.2: R Ḡ_d = (s−1)/(s+1), R Ḡ_f = (s+0.5)/(s+1)² (1e-8 on a grid), max_ω J_{1,ω} = 0.57735 at
  0.7071 (1e-4); against the book's H2/H2 band-pass (12.48) and H−/H∞ filter (12.49) at the same FAR.
* Ex. 12.1: the book's R_opt,DE of Alg. 12.1 is one of many (the row compression is not unique) and the
  regularised route differs from it; the promises are tested: ‖RḠ_d‖∞ = 1 − O(δ²), the d-channel is
  all-pass, the f₁ (decouplable) gain grows like 1/δ, the f₂ response equals the book's
  r₁ = (s−1)/(s+1) d + (s+0.5)/(s+1)² f₂ in L2 (1e-3), and Ω_DE(PUIDP) ⊂ Ω_DE(R_opt) (Thm 12.4).
* Monte Carlo: the norm-based FAR/FDR lie in the 99 % Clopper–Pearson interval of the empirical rates
  for worst-direction signals, and bound them for random bounded disturbances.

Indices are taken from the generator composed with the plant (``internal_form``).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fdi_cli.design.integrated.chi2_bounds import chi2_far_bound
from fdi_cli.design.integrated.comparison import compare_at_far
from fdi_cli.design.integrated.far_fdr import OPTIONS, design_integrated
from fdi_cli.design.integrated.monte_carlo import monte_carlo_rates
from fdi_cli.design.registry import get_method
from fdi_cli.errors import MethodNotApplicable
from fdi_cli.model.internal import internal_form, relative_transfer
from fdi_cli.model.options import validate_options
from fdi_cli.model.plant import Plant, plant_from_matrices
from fdi_cli.numerics.norms import hinf_norm, hminus_details, stable_part
from fdi_cli.numerics.statespace import SS


def mk(A, B, C, D=None, Ed=None, Fd=None, Ef=None, Ff=None, domain="continuous", ts=None, bound=1.0) -> Plant:
    return plant_from_matrices(A, B, C, D, Ed, Fd, Ef, Ff, domain=domain, ts=ts, bound_kind="l2", bound=bound)


def opts(**kw) -> dict:
    return validate_options(OPTIONS, kw, "design", None)


def ex123() -> Plant:
    return mk([[-3, -0.5, 0.8, 1], [1, -4, 0, -1], [2, -3, -1, 0.5], [0, 1, -2, 0]], [[3], [2], [1], [1]],
              [[1, -0.25, -1, 0], [0, 1, 0, 1]], [[0.5], [0.3]],
              Ed=[[0.5, -1, 1], [0.8, 0.5, 0], [0, -1, 1], [0.2, 0, 0.5]], Fd=[[0.5, 1, 0], [1, 0, 1]],
              Ef=[[-1, 0], [-0.5, 1], [0.2, 1], [-1, 0]], Ff=[[1, 0], [0, 1.5]])


def ex122() -> Plant:
    """y = (s−1)/(s+0.5) d + 1/(s+1) f (12.47): (s−1)/(s+0.5) = 1 − 1.5/(s+0.5)."""
    return mk(np.diag([-0.5, -1.0]), None, [[-1.5, 1.0]], Ed=[[1], [0]], Fd=[[1]], Ef=[[0], [1]], Ff=[[0]])


def ex121() -> Plant:
    """G_d = [(s−1)/((s+1)(s+0.5)); (s−1)/(s+0.5)] = [4/(s+1) − 3/(s+0.5); 1 − 1.5/(s+0.5)],
    G_f = [1/(s+1), 1/(s+1)²; 0, 1/(s+1)] (a realisation with one unobservable stable mode)."""
    A = np.diag([-0.5, -1.0, -1.0, -1.0])
    A[3, 2] = 1.0
    return mk(A, None, [[-3, 1, 0, 1], [-1.5, 0, 1, 0]], Ed=[[1], [4], [0], [0]], Fd=[[0], [1]],
              Ef=[[0, 0], [1, 0], [0, 1], [0, 0]], Ff=[[0, 0], [0, 0]])


def tf_ss(num, den) -> SS:
    """Controllable canonical realisation of a proper SISO transfer function."""
    num, den = np.asarray(num, float), np.asarray(den, float)
    num, den = num / den[0], den / den[0]
    n = den.size - 1
    num = np.concatenate([np.zeros(n + 1 - num.size), num])
    d0 = num[0]
    rem = num[1:] - d0 * den[1:]
    A = np.zeros((n, n))
    A[0, :] = -den[1:]
    A[1:, :-1] = np.eye(n - 1)
    B = np.zeros((n, 1))
    B[0, 0] = 1.0
    return SS(A, B, rem[None, :], [[d0]])


# ---- Example 12.3 (§12.3.6) ------------------------------------------------------------------
L1 = np.array([[-0.9735, 0.1323], [-0.5639, 0.5791], [-0.2118, 0.6198], [-0.4837, 0.4439]])
V1 = np.array([[1, 0], [0, 0.6667]])
L2 = np.array([[-1.0072, 1.0029], [0.6343, 0.2393], [-1.1660, 0.7751], [-0.0563, 0.3878]])
V2 = np.array([[0.9333, -0.1333], [-0.1333, 0.7333]])


@pytest.fixture(scope="module")
def ex123_designs():
    p = ex123()
    return p, design_integrated(p, opts(objective="max_fdr", far=0.2)), \
        design_integrated(p, opts(objective="min_far", fdr=0.5))


def test_ex123_gains_reproduce(ex123_designs):
    _, mx, mn = ex123_designs
    assert mx.checks["form"] == "essential" and mn.checks["form"] == "essential"
    np.testing.assert_allclose(mx.generator.matrices["L"], L2, atol=1e-4)
    np.testing.assert_allclose(mx.generator.matrices["V"], V2, atol=1e-4)
    np.testing.assert_allclose(mn.generator.matrices["L"], L1, atol=1e-4)
    np.testing.assert_allclose(mn.generator.matrices["V"], V1, atol=1e-4)
    for r in (mx, mn):
        assert r.checks["riccati_relative_residual"] < 1e-10 and r.checks["riccati_stability_margin"] > 0


def test_ex123_index_chain(ex123_designs):
    """2.1533 = J_∞(L2,V2) = J_{1,ω=0} ≥ … ≥ J_{2,ω=1.7870} = J_0(L2,V2) = J_0(L1,V1) = J_∞(L1,V1) = 0.1679."""
    p, mx, mn = ex123_designs
    assert mx.checks["J_inf"] == pytest.approx(2.1533, abs=1e-4)
    assert mx.generator.matrices["J_omega"][0] == 0.0
    assert mx.generator.matrices["J_sigma"][0, 0] == pytest.approx(2.1533, abs=1e-4)  # at ω = 0
    assert mx.checks["J_0"] == pytest.approx(0.16790, abs=1e-4)
    assert mx.checks["xi_omega"] == pytest.approx(1.7870, abs=1e-3)
    assert abs(mx.checks["J_0"] - 0.1769) > 5e-3  # the printed value is the digest's digit-swap typo
    assert mn.checks["J_0"] == pytest.approx(mx.checks["J_0"], rel=1e-6)  # Thm 12.11
    assert mn.checks["J_inf"] == pytest.approx(mn.checks["J_0"], rel=1e-6)  # flat curve (Thm 12.12)
    np.testing.assert_allclose(mn.generator.matrices["J_sigma"] * mn.checks["gamma_Rd_hinf"], 1.0, atol=1e-8)
    # achieved values from the composition generator ∘ plant agree with the reported ones
    for r in (mx, mn):
        f = internal_form(p, r.generator.system)
        assert relative_transfer(p, r.generator.system, "u") < 1e-9
        Rd, Rf = stable_part(f.block("d")), stable_part(f.block("f"))
        assert hinf_norm(Rd) == pytest.approx(r.checks["gamma_Rd_hinf"], rel=1e-6)
        assert hminus_details(Rf)["value"] == pytest.approx(r.checks["xi_Rf_hminus"], rel=1e-5)


def test_ex123_thresholds_and_norm_rates(ex123_designs):
    _, mx, mn = ex123_designs
    # PMax-SDF: J_th = (1 − FAR) δ_d (12.27), δ_d = √3 from three unit l2 groups
    assert mx.checks["delta_d"] == pytest.approx(math.sqrt(3))
    assert mx.checks["threshold_l2"] == pytest.approx(0.8 * math.sqrt(3), rel=1e-9)
    assert mx.checks["norm_far"] == pytest.approx(0.2, abs=1e-9)
    assert mx.checks["norm_fdr"] == pytest.approx(0.16790 / (0.8 * math.sqrt(3)), rel=1e-3)
    # PMin-SDFA: J_th = δ_f,min / FDR (12.59), FAR from (12.8) with γ = ‖V1 N̂_d‖∞ = 5.95603
    assert mn.checks["gamma_Rd_hinf"] == pytest.approx(5.95603, rel=1e-5)
    assert mn.checks["threshold_l2"] == pytest.approx(2.0, rel=1e-6)
    assert mn.checks["norm_fdr"] == pytest.approx(0.5)
    assert mn.checks["norm_far"] == pytest.approx(1 - 2.0 / (5.95603 * math.sqrt(3)), rel=1e-4)


@pytest.mark.parametrize("which", ["max", "min"])
def test_ex123_monte_carlo_worst_direction(ex123_designs, which):
    """The norm-based FAR and FDR are the detection probabilities for worst-direction signals of the
    sizes of Defs. 12.5/12.7 (‖d‖ ~ U[0, δ_d]; δ_f,min/‖f‖ ~ U(0, 1]): inside the 99 % interval."""
    p, mx, mn = ex123_designs
    r = mx if which == "max" else mn
    mc = monte_carlo_rates(p, r, runs=600, seed=1, direction="worst")
    lo, hi = mc["far_interval_99"]
    assert lo <= mc["far_norm"] <= hi
    lo, hi = mc["fdr_interval_99"]
    assert lo <= mc["fdr_norm"] <= hi
    # the simulated worst-direction gains approach γ and ξ from the correct side
    assert mc["disturbance_gain_max"] == pytest.approx(r.checks["gamma_Rd_hinf"], rel=2e-2)
    assert mc["disturbance_gain_max"] <= r.checks["gamma_Rd_hinf"] * (1 + 1e-3)
    assert mc["fault_gain_min"] == pytest.approx(r.checks["xi_Rf_hminus"], rel=2e-2)


def test_ex123_monte_carlo_random_bounded(ex123_designs):
    """Random disturbances drawn within the bound (simulate.signals): the norm-based FAR bounds the
    empirical one; for the PMin-SDFA filter V N̂_f is inner (m = k_f), so every fault direction is the
    worst one and the empirical FDR matches the norm-based FDR."""
    p, mx, mn = ex123_designs
    for r in (mx, mn):
        mc = monte_carlo_rates(p, r, runs=300, seed=2, direction="random")
        assert mc["far_interval_99"][0] <= mc["far_norm"]
        assert mc["disturbance_gain_max"] <= r.checks["gamma_Rd_hinf"] * (1 + 1e-2)
    lo, hi = mc["fdr_interval_99"]
    assert lo <= mn.checks["norm_fdr"] <= hi


def test_ex123_fig129_energies(ex123_designs):
    """Fig. 12.9: ‖r₁‖₂ = 25.45 (L1,V1) > ‖f‖₂ = 24.71 > ‖r₂‖₂ = 21.46 (L2,V2); ±2 % (digest §2.3)."""
    from fdi_cli.design.integrated.monte_carlo import l2_energy
    from fdi_cli.simulate.lti import simulate

    p, mx, mn = ex123_designs
    ts, T = 0.01, 2000.0
    t = np.arange(int(T / ts) + 1) * ts
    rng = np.random.default_rng(0)
    hold = 10  # 0.1 s random hold
    d1 = np.repeat(rng.uniform(-0.1, 0.1, t.size // hold + 1), hold)[:t.size]
    d2 = 0.1 * np.sin(0.1 * t)
    f0, f1 = 0.02, 0.06  # linear chirp 0.02 → 0.06 Hz
    d3 = 0.1 * np.sin(2 * np.pi * (f0 * t + (f1 - f0) / (2 * T) * t ** 2))
    f = np.column_stack([np.where(t >= 1200, 0.75, 0.0), np.where(t >= 1000, 0.4, 0.0)])
    U = np.column_stack([d1, d2, d3, f])[None]
    fen = float(l2_energy(f[None], ts)[0])
    assert fen == pytest.approx(24.71, rel=2e-3)
    out = []
    for r in (mn, mx):
        form = internal_form(p, r.generator.system)
        sl = list(range(form.slices["d"].start, form.slices["f"].stop))
        sysdf = stable_part(form.system.columns(sl)).c2d(ts)
        out.append(float(l2_energy(simulate(sysdf, U), ts)[0]))
    r1, r2 = out
    assert r1 == pytest.approx(25.45, rel=2e-2) and r2 == pytest.approx(21.46, rel=2e-2)
    assert r1 > fen > r2


# ---- Example 12.2 ----------------------------------------------------------------------------
def test_ex122_unified_solution_and_index_curve():
    p = ex122()
    r = design_integrated(p, opts(far=0.0, delta_d=1.0))
    assert r.checks["form"] == "essential"
    f = internal_form(p, r.generator.system)
    s = 1j * np.logspace(-2, 2, 50)
    Rd = stable_part(f.block("d")).freqresp(s)[:, 0, 0]
    Rf = stable_part(f.block("f")).freqresp(s)[:, 0, 0]
    np.testing.assert_allclose(Rd, (s - 1) / (s + 1), rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(Rf, (s + 0.5) / (s + 1) ** 2, rtol=1e-8, atol=1e-10)
    w, J = r.generator.matrices["J_omega"], r.generator.matrices["J_sigma"][:, 0]
    i = int(np.argmax(J))
    assert J[i] == pytest.approx(1 / math.sqrt(3), abs=1e-4)  # max √(0.25+ω²)/(1+ω²) = 0.57735
    assert w[i] == pytest.approx(math.sqrt(0.5), rel=2e-2)
    # strictly proper fault channel: ξ = 0, FDR 0 and a warning naming the way out
    assert r.checks["xi_Rf_hminus"] < 1e-6 and r.checks["norm_fdr"] < 1e-5
    assert any("ξ" in x and "Alg. 12.2" in x for x in r.warnings)


def test_ex122_compare_against_book_filters():
    """Thms 12.5–12.6 at the same FAR: ‖r_f‖₂/γ of the unified solution is at least that of the
    book's H2/H2 band-pass q_b,2 = 1/(s²+0.001s+0.7) (12.48) and of R_−/∞ = (s+1)/(0.005s+1) (12.49)
    for every test fault, so whatever they detect it detects. The book's Figs. 12.2–12.7 (white-noise d
    of unknown level; q_b,2 detecting Case II) are statistical and not reproduced by norm thresholds."""
    p = ex122()
    qb = tf_ss([1.0], [1, 0.001, 0.7])
    rmi = tf_ss([1.0, 1.0], [0.005, 1.0])
    faults = {"case_I": {"fault": "f1", "shape": "sine", "magnitude": 10.0, "frequency": 3 / (2 * np.pi),
                         "start": 20.0, "duration": 40.0},
              "case_II": {"fault": "f1", "shape": "sine", "magnitude": 5.0, "frequency": 0.5 / (2 * np.pi),
                          "start": 20.0, "duration": 40.0}}
    c = compare_at_far(p, 0.0, methods=("integrated", "h2h2", "hinf_to_hminus", ("q_b2", qb), ("R_minus_inf", rmi)),
                       test_faults=faults, delta_d=5.0, duration=60.0, settle=40.0, ts=0.01)
    json.dumps(c, allow_nan=False)
    assert c["methods"]["integrated"]["gamma"] == pytest.approx(1.0, rel=1e-6)
    assert not c["methods"]["hinf_to_hminus"]["applies"]  # F_f = 0: Alg. 7.8 needs rank F_f = m
    assert c["methods"]["q_b2"]["gamma"] == pytest.approx(1 / (0.001 * math.sqrt(0.7)) * abs(
        (1j * math.sqrt(0.7) - 1) / (1j * math.sqrt(0.7) + 0.5)), rel=2e-2)
    for name, fr in c["faults"].items():
        res = fr["results"]
        best = res["integrated"]["normalised_residual"]
        for other in ("h2h2", "q_b2", "R_minus_inf"):
            assert res[other]["normalised_residual"] <= best * (1 + 1e-3), (name, other)
        assert set(c["detected_by"][name]) >= set() and "integrated" in c["detected_by"][name]
        for other in c["detected_by"][name]:
            assert res["integrated"]["detected"] or not res[other]["detected"]
    assert "q_b2" not in c["detected_by"]["case_I"]
    assert "R_minus_inf" not in c["detected_by"]["case_I"]


def test_ex122_monte_carlo_allpass_random():
    """R Ḡ_d is all-pass, so every disturbance is a worst one: random bounded d (simulate.signals)
    reproduces the norm-based FAR inside the binomial interval."""
    p = ex122()
    r = design_integrated(p, opts(far=0.3, delta_d=2.0))
    mc = monte_carlo_rates(p, r, runs=400, seed=3, direction="random")
    lo, hi = mc["far_interval_99"]
    assert r.checks["norm_far"] == pytest.approx(0.3)
    assert lo <= r.checks["norm_far"] <= hi


# ---- Example 12.1 ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def ex121_designs():
    p = ex121()
    return p, {dl: design_integrated(p, opts(far=0.0, delta=dl)) for dl in (1e-2, 1e-3)}


def test_ex121_general_form_promises(ex121_designs):
    p, res = ex121_designs
    w = np.array([0.0, 0.1, 0.5, 1.0, 3.0, 10.0])
    s = 1j * w
    gains = {}
    for dl, r in res.items():
        assert r.checks["form"] == "general"  # k_d = 1 < m = 2: S1 fails
        assert any("1/δ" in x for x in r.warnings)
        assert r.checks["gamma_Rd_hinf"] == pytest.approx(1.0, abs=dl ** 2)  # ‖R Ḡ_d‖∞ = 1 − O(δ²)
        f = internal_form(p, r.generator.system)
        sd = np.linalg.svd(stable_part(f.block("d")).freqresp(s), compute_uv=False)[:, 0]
        np.testing.assert_allclose(sd, 1.0, atol=dl ** 2)  # the d-channel is all-pass (12.46)
        Rf = stable_part(f.block("f")).freqresp(s)
        gains[dl] = np.linalg.norm(Rf[:, :, 0], axis=1)
        # f₂ lies in the span of G_d: R g_f2 = R G_d · (s+0.5)/((s+1)(s−1)) exactly, as in the book's r₁
        ratio = Rf[:, :, 1] / stable_part(f.block("d")).freqresp(s)[:, :, 0]
        np.testing.assert_allclose(ratio, np.broadcast_to(((s + 0.5) / ((s + 1) * (s - 1)))[:, None], ratio.shape), rtol=1e-6)
    # the decouplable fault f₁ gets gain ≈ 1/δ (the 1/δ channel of (12.29))
    np.testing.assert_allclose(gains[1e-3] / gains[1e-2], 10.0, rtol=1e-2)
    # orthogonal part of g_f1 to G_d, divided by δ: |1/(jω+1)| / sqrt(1 + 1/(1 + ω²)) / δ
    np.testing.assert_allclose(gains[1e-3], np.abs(1 / (s + 1)) / np.sqrt(1 + 1 / (1 + w ** 2)) / 1e-3, rtol=1e-2)


def test_ex121_f2_residual_matches_book_r1(ex121_designs):
    """‖R(Ḡ_d d + Ḡ_f2 f₂)‖₂ = ‖(s−1)/(s+1) d + (s+0.5)/(s+1)² f₂‖₂ for any d, f₂ (book's r₁, (12.46))."""
    from fdi_cli.design.integrated.monte_carlo import l2_energy
    from fdi_cli.numerics.statespace import stack_outputs
    from fdi_cli.simulate.lti import simulate

    p, res = ex121_designs
    ts, N = 0.01, 6000
    t = np.arange(N) * ts
    d = np.where(t < 20, np.sin(0.7 * t) + 0.3 * np.sign(np.sin(0.23 * t)), 0.0)
    f2 = np.where((t > 5) & (t < 25), 0.8, 0.0)
    U = np.column_stack([d, f2])[None]
    a, b = tf_ss([1, -1], [1, 1]), tf_ss([1, 0.5], [1, 2, 1])
    book = SS(np.block([[a.A, np.zeros((1, 2))], [np.zeros((2, 1)), b.A]]), np.block([[a.B, np.zeros((1, 1))],
              [np.zeros((2, 1)), b.B]]), np.hstack([a.C, b.C]), np.hstack([a.D, b.D]))
    ref = float(l2_energy(simulate(book.c2d(ts), U), ts)[0])
    del stack_outputs
    r = res[1e-3]
    f = internal_form(p, r.generator.system)
    cols = [f.slices["d"].start, f.slices["f"].start + 1]
    got = float(l2_energy(simulate(stable_part(f.system.columns(cols)).c2d(ts), U), ts)[0])
    assert got == pytest.approx(ref, rel=1e-3)


def test_ex121_theorem_12_4_contains_puidp(ex121_designs):
    """Ω_DE(R_PUIDP, 0) ⊂ Ω_DE(R_opt,DE, (1 − FAR) δ_d), strictly: a small f₁ is detected by both, an
    f₂ (not decouplable from d) only by the integrated design."""
    p, _ = ex121_designs
    c = compare_at_far(p, 0.0, methods=(("integrated", "integrated", {"delta": 1e-3}), "uido", "unified"),
                       test_faults={"f1_small": {"fault": "f1", "magnitude": 0.05, "duration": 10.0},
                                    "f2": {"fault": "f2", "magnitude": 1.0, "duration": 10.0}})
    json.dumps(c, allow_nan=False)
    assert c["methods"]["uido"]["decoupled_from_d"] and c["methods"]["uido"]["threshold_l2"] == 0.0
    assert not c["methods"]["unified"]["applies"] and "rank" in c["methods"]["unified"]["reason"]
    assert set(c["detected_by"]["f1_small"]) == {"integrated", "uido"}
    assert c["detected_by"]["f2"] == ["integrated"]


# ---- Alg. 12.2, conditions, DT, registry ------------------------------------------------------
def test_min_far_general_form_and_essential_refusal():
    p = ex122()  # F_f = 0: zeros at ∞, ‖Ḡ_f‖_− = 0
    with pytest.raises(MethodNotApplicable, match="Thm 12.8.*F_f lacks full row rank"):
        design_integrated(p, opts(objective="min_far", form="essential"))
    r = design_integrated(p, opts(objective="min_far", fdr=0.8, delta_f_min=0.5, delta=1e-2))
    assert r.checks["form"] == "general"
    f = internal_form(p, r.generator.system)
    Rf = stable_part(f.block("f"))
    assert hinf_norm(Rf) == pytest.approx(1.0, rel=1e-6)  # (12.75) normalisation
    assert r.checks["threshold_l2"] == pytest.approx(0.5 / 0.8)  # J_th = δ_f,min/FDR w.r.t. f*
    g = np.abs(Rf.freqresp(1j * np.array([0.0, 0.1, 1.0]))[:, 0, 0])
    assert np.all(g > 0.98)  # inverted fault profile at low frequencies (|Ḡ_f| ≫ δ)
    assert r.checks["norm_far"] == pytest.approx(max(0.0, 1 - 0.625 / r.checks["gamma_Rd_hinf"]), abs=1e-12)


def test_conditions_named():
    p = ex123()
    tall = mk(p.A, p.B, p.C, p.D, Ed=p.Ed, Fd=p.Fd, Ef=p.Ef[:, :1], Ff=p.Ff[:, :1])
    with pytest.raises(MethodNotApplicable, match="Thm 12.9"):
        design_integrated(tall, opts(objective="min_far"))
    with pytest.raises(MethodNotApplicable, match="Cor. 12.1|S1"):
        design_integrated(ex121(), opts(form="essential"))
    nod = mk(p.A, p.B, p.C, p.D, Ef=p.Ef, Ff=p.Ff)
    m = get_method("integrated")
    assert "Def. 12.5" in m.applies(nod)
    with pytest.raises(MethodNotApplicable):
        design_integrated(nod, opts())
    assert m.applies(p) is None and m.priority <= 3


def test_discrete_time_essential_forms():
    from scipy.linalg import expm

    rng = np.random.default_rng(7)
    A = expm(np.array([[-0.4, 1.0, 0.0], [-1.0, -0.4, 0.2], [0.0, 0.3, -1.1]]) * 0.2)
    p = mk(A, rng.standard_normal((3, 1)), rng.standard_normal((2, 3)), Ed=rng.standard_normal((3, 2)),
           Fd=rng.standard_normal((2, 2)), Ef=rng.standard_normal((3, 2)), Ff=np.eye(2), domain="discrete", ts=0.2)
    mx = design_integrated(p, opts(far=0.1))
    mn = design_integrated(p, opts(objective="min_far", fdr=0.9))
    assert mx.generator.system.discrete and mx.checks["form"] == "essential"
    f = internal_form(p, mx.generator.system)
    assert hinf_norm(stable_part(f.block("d"))) == pytest.approx(1.0, rel=1e-6)
    f = internal_form(p, mn.generator.system)
    sv = np.linalg.svd(stable_part(f.block("f")).at_frequencies(np.linspace(0, np.pi / 0.2, 40)), compute_uv=False)
    np.testing.assert_allclose(sv, 1.0, atol=1e-8)
    assert relative_transfer(p, mn.generator.system, "u") < 1e-9
    mc = monte_carlo_rates(p, mx, runs=300, seed=4)
    assert mc["far_interval_99"][0] <= mx.checks["norm_far"] <= mc["far_interval_99"][1]


def test_chi2_bounds():
    from scipy.stats import ncx2

    assert chi2_far_bound(2, 4, 3.0) == pytest.approx(ncx2.sf(3.0, 10, 3.0))  # (12.85)
    assert chi2_far_bound(2, 4, 3.0, normalised=True) == pytest.approx(ncx2.sf(1.0, 10, 1.0))  # (12.86)
    a = [chi2_far_bound(2, 4, 3.0, threshold=j) for j in (5.0, 10.0, 20.0)]  # (12.88)
    assert a[0] > a[1] > a[2] > 0


def test_compare_default_faults_ex123():
    p = ex123()
    c = compare_at_far(p, 0.2, methods=("integrated", ("min_far", "integrated", {"objective": "min_far"}),
                                        "hinf_to_hminus", "uido"))
    json.dumps(c, allow_nan=False)
    assert set(c["faults"]) == {"f1", "f2"} and not c["methods"]["uido"]["applies"]
    for fr in c["faults"].values():
        res = fr["results"]
        assert fr["fault_l2"] == pytest.approx(1.0, rel=1e-9)
        for other in ("min_far", "hinf_to_hminus"):
            assert res[other]["normalised_residual"] <= res["integrated"]["normalised_residual"] * (1 + 1e-3)
        # Thm 12.8 filter: ‖r‖₂ = ‖f‖₂ (inner V N̂_f)
        assert res["min_far"]["gain"] == pytest.approx(1.0, rel=1e-3)

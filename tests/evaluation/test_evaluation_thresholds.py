"""Residual evaluation and thresholds (Ding 2008, Ch. 9–11): book reproductions and Monte Carlo promises.

* Ex. 9.1 (γ* = 0.2698, J_th = 0.3327) and Ex. 9.6 (constant 0.1536) by Theorem 9.1; nominal peak and
  generalised-H2 LMIs against their exact values (digest sanity numbers 0.386 ≥ 0.3529 and 0.58234);
* every norm threshold is never exceeded by fault-free runs of the *uncertain* plant (static extreme and
  time-varying Δ, worst-case-direction and random disturbances within the bounds);
* Ex. 10.1 in both conventions, Ex. 11.1 (68.0159 / 26.335), the consistent design's FAR ≤ α and the book
  design's FAR miss; the pipeline chi2 threshold's FAR inside the 99 % binomial interval;
* Sec. 11.3.5 Tables 11.1/11.2, the Hoeffding sample size, and the (ε, δ) claim on fresh samples;
* recursive evaluation = batch evaluation; infeasible LMIs raise NumericsError.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.stats import binom, chi2

from fdi_cli.errors import NumericsError
from fdi_cli.evaluation.functions import OnlineEvaluator, evaluate
from fdi_cli.evaluation.norm.lft import LFT
from fdi_cli.evaluation.norm.lmi_gains import l2_gain_lmi, peak2_gains_lmi, peak_gain_lmi
from fdi_cli.evaluation.statistical import chi2 as statistical
from fdi_cli.evaluation.statistical import glr_algorithms as glr
from fdi_cli.evaluation.statistical import randomized
from fdi_cli.numerics.hinf_batch import hinf_norms

# ---- Ex. 9.1 data (Ch. 8–9 digest §2) --------------------------------------------------------------------
G91 = np.array([[0, 0, -1000], [1, 0, -300], [0, 1, -30.0]])
E91 = np.array([[0, 44.422], [0, 65.571], [0, 2.04]])
C91 = np.array([[0, 0, 1.0]])


def _ex91_lft():
    return LFT(G91, E91, np.array([[1.0], [0], [0]]), C91, np.array([[0, 0.01]]), np.zeros((1, 1)),
               np.zeros((1, 3)), np.array([[100.0, 0]]))


def test_ex91_rms2_and_ex96_generator():
    g = l2_gain_lmi(_ex91_lft())["gamma"]
    assert 0.265 <= g <= 0.275 and abs(g - 0.26978) < 5e-4
    jth = g * (1.8 + 2.1) / math.sqrt(10)
    assert abs(jth - 0.3327) < 5e-4
    assert abs(g * 1.8 / math.sqrt(10) - 0.15356) < 3e-4  # Ex. 9.6: 0.15 + 0.27‖u‖_RMS
    # Monte Carlo: static Δ = ±100 and time-varying Δ(t), worst-case sinusoid + random d and u within bounds
    dt, T = 0.002, 10.0
    t = np.arange(0, T, dt)
    rng = np.random.default_rng(3)
    worst = 0.0
    for trial in range(6):
        u = rng.standard_normal(t.size) if trial % 2 else np.sin(2 * np.pi * rng.uniform(0.1, 3) * t)
        d = rng.standard_normal(t.size) if trial < 3 else np.sin(2 * np.pi * 1.6 * t + rng.uniform(0, 6))
        u *= 2.1 / math.sqrt((u ** 2).sum() * dt)
        d *= 1.8 / math.sqrt((d ** 2).sum() * dt)
        Delta = [100.0, -100.0, None][trial % 3]
        dl = np.full(t.size, Delta) if Delta is not None else 100 * np.sign(np.sin(7 * t + trial))
        e = np.zeros(3)
        Ad = expm(G91 * dt)
        Bint = np.linalg.solve(G91, (Ad - np.eye(3)))
        r = np.empty(t.size)
        for k in range(t.size):
            r[k] = C91[0] @ e + 0.01 * d[k]
            e = Ad @ e + Bint @ (np.array([dl[k] * u[k], 0, 0]) + E91[:, 1] * d[k])
        worst = max(worst, math.sqrt((r ** 2).sum() * dt / T))
    assert worst <= jth


def test_nominal_peak_lmis_against_exact_norms():
    from fdi_cli.evaluation.norm.nominal import peak_gain_bound
    from fdi_cli.numerics.statespace import SS

    nom = LFT(G91, E91[:, 1:], np.zeros((3, 0)), C91, np.array([[0.01]]), np.zeros((1, 0)), np.zeros((0, 3)),
              np.zeros((0, 1)))
    pp = peak_gain_lmi(nom)["gamma"]
    l1 = peak_gain_bound(SS(G91, E91[:, 1:], C91, [[0.01]]))
    assert abs(l1 - 0.3529) < 1e-3 and l1 <= pp <= 0.40  # digest: LMI 0.386 ≥ L1 0.3529
    g = peak2_gains_lmi(nom)
    assert abs(g["gamma1"] - 0.58234) < 1e-4 and abs(g["gamma2"] - 0.01) < 1e-6


def test_ex94_peak2_arithmetic_book_convention():
    # Ex. 9.4 (9.65): 3.3197 (0.3162 + 0.0163) + 9.0651e-11 (0.1 + 0.0099) = 1.1038 (book prints 1.1040)
    assert abs(3.3197 * (0.3162 + 0.0163) + 9.0651e-11 * 0.1099 - 1.1040) < 5e-4


def test_infeasible_lmi_raises():
    bad = LFT(np.array([[0.5]]), np.ones((1, 1)), np.zeros((1, 0)), np.ones((1, 1)), np.zeros((1, 1)),
              np.zeros((1, 0)), np.zeros((0, 1)), np.zeros((0, 1)))
    with pytest.raises(NumericsError):
        l2_gain_lmi(bad)
    # robustly unstable: Δ = +1 makes A + Bp Δ Cz = 0.5 > 0
    lft = LFT(np.array([[-1.0]]), np.ones((1, 1)), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1)),
              np.zeros((1, 1)), 1.5 * np.ones((1, 1)), np.zeros((1, 1)))
    with pytest.raises(NumericsError):
        l2_gain_lmi(lft)


# ---- the pipeline methods on the DC motor benchmark (norm-bounded uncertainty) ---------------------------

@pytest.fixture(scope="module")
def dc_motor():
    from fdi_cli import pipeline
    from fdi_cli.spec import load_spec

    spec = load_spec("dc_motor")
    spec.plant.meta["uncertainty"] = spec.uncertainty  # until ThresholdContext carries it (see report)
    spec.simulation["duration"] = 20.0
    spec.simulation["scenarios"] = []
    d = pipeline.design_one(spec, spec.designs[0])
    return spec, d


def _uncertain_fault_free_J(spec, d, deltas, rng, runs=4):
    """Fault-free J of the plant with B + E Δ H (static Δ), random d within the bounds, the spec's input."""
    from dataclasses import replace

    from fdi_cli.evaluation.functions import evaluate as ev
    from fdi_cli.simulate.assembly import assemble
    from fdi_cli.simulate.lti import simulate
    from fdi_cli.simulate.montecarlo import window_samples
    from fdi_cli.simulate.signals import disturbance_signals, known_input, time_grid

    plant, unc = spec.plant, spec.uncertainty
    t = time_grid(spec.simulation["duration"], plant.ts)
    u = known_input(spec.simulation["input"], t, plant.ku, rng)
    nw = window_samples(spec.evaluation["window"], plant.ts)
    out = []
    for dl in deltas:
        pl = replace(plant, B=plant.B + unc["E"] @ (dl * unc["H"]))
        asm = assemble(pl, None, d.result.generator.system)
        dsig = disturbance_signals(plant.disturbances, t, runs, rng, plant.ts)
        U = np.concatenate([np.broadcast_to(u, (runs, *u.shape)), dsig], axis=2)
        cols = list(range(asm.inputs["ref"].start, asm.inputs["ref"].stop)) + list(
            range(asm.inputs["d"].start, asm.inputs["d"].stop))
        y = simulate(asm.system.columns(cols), U)
        out.append(ev(y[:, :, asm.outputs["r"]], spec.evaluation["function"], nw))
    return np.concatenate(out)


@pytest.mark.parametrize("method", ["norm-lmi", "generator"])
def test_dc_motor_norm_bounded_thresholds_hold(dc_motor, method):
    from fdi_cli import pipeline

    spec, d = dc_motor
    spec.evaluation["threshold"] = {"method": method, "margin": 1.0, "options": {}}
    th, _, sig = pipeline.assess(spec, d, runs=4)
    series = np.broadcast_to(np.asarray(sig["threshold"]), sig["t"].shape)
    assert "formula" in th and th["uncertainty"].startswith("norm-bounded")
    J = _uncertain_fault_free_J(spec, d, [100.0, -100.0, 0.0, 55.0], np.random.default_rng(5))
    assert np.all(J <= series[None, :] * (1 + 1e-9))
    if method == "generator":
        assert th.get("adaptive") and th["value_min"] < th["value"]


def _dc_motor_thresholds(spec, d, methods=("norm-lmi", "generator"), options=None):
    from fdi_cli import pipeline

    out = {}
    for method in methods:
        spec.evaluation["threshold"] = {"method": method, "margin": 1.0, "options": dict(options or {})}
        th, _, sig = pipeline.assess(spec, d, runs=2)
        out[method] = (th, np.broadcast_to(np.asarray(sig["threshold"], float), sig["t"].shape))
    return out


def test_dc_motor_norm_bounded_promise_many_runs_and_worst_case():
    """The promise J(t) ≤ J_th(t) at every sample, through the pipeline's threshold and simulator: 500 fault-free
    runs each at Δ = −100, +100, 0 and two random admissible Δ (B + E Δ H, the generator designed on the nominal
    plant, the same known input), then the worst-case direction of the d_meas channel: a held sinusoid at the
    peak of the *sampled* frequency response with its whole energy in one window. For a fast generator (poles
    −100, −101, −102, near the sampling rate) the continuous-energy gain (option energy: continuous, the book's
    ∫‖r‖² convention) is violated by that input: the sampled residual's energy Σ r(t_k)² ts exceeds ∫ r² dt
    (γ_sampled 3.642 > γ_continuous 2.637)."""
    import copy
    from dataclasses import replace

    from fdi_cli import pipeline
    from fdi_cli.evaluation.functions import evaluate as ev
    from fdi_cli.numerics.norms import hinf_norm
    from fdi_cli.simulate.assembly import assemble
    from fdi_cli.simulate.lti import simulate
    from fdi_cli.simulate.montecarlo import SimulationSetup, fault_free_runs, window_samples
    from fdi_cli.spec import load_spec

    spec = load_spec("dc_motor")
    spec.simulation["duration"] = 20.0
    spec.simulation["scenarios"] = []
    d = pipeline.design_one(spec, spec.designs[0])
    gen = d.result.generator.system
    plant, unc = spec.plant, spec.uncertainty
    nw = window_samples(spec.evaluation["window"], plant.ts)
    ths = _dc_motor_thresholds(spec, d)
    a1 = assemble(replace(plant, B=plant.B + unc["E"] @ unc["H"]), None, gen)
    su = a1.inputs["ref"]
    g_e = 100.0 * hinf_norm(a1.system.columns(list(range(su.start, su.stop))).rows(a1.outputs["r"]))
    for th, _ in ths.values():
        u = th["known_input"]
        assert th["uncertainty"].startswith("norm-bounded") and u["u_measure"] == "growing"
        # Δ enters linearly (G = 0): the exact robust u gain is 100 ‖G_E‖∞, G_E the u-column of the generator on
        # the plant B + E·H (R_u = 0 on the nominal plant)
        assert g_e <= u["gamma"] <= g_e * 1.01
        dm = next(p for p in th["parts"] if p["disturbance"] == "d_meas")
        assert dm["gamma"] == max(dm["gamma_sampled"], dm["gamma_continuous"])
    rng = np.random.default_rng(11)
    deltas = [-100.0, 100.0, 0.0, *rng.uniform(-100.0, 100.0, 2)]
    for k, dl in enumerate(deltas):
        pl = replace(plant, B=plant.B + unc["E"] @ (dl * unc["H"]))
        base = fault_free_runs(SimulationSetup(pl, None, gen, spec.simulation, 500, 100 + k, plant.ts), 1)[0]
        J = ev(base.r, "rms", nw)
        for method, (_th, series) in ths.items():
            assert np.all(J <= series[None] * (1 + 1e-9)), (method, dl, float((J / series[None]).max()))

    # worst-case direction of the d_meas channel (u = 0), Δ = ±100, for a fast generator
    sp = copy.deepcopy(spec)
    (g_dm,) = sp.plant.disturbances
    sp.simulation["input"] = {"kind": "zero"}
    fast = replace(sp.designs[0], options={**sp.designs[0].options, "poles": [-100.0, -101.0, -102.0]})
    d2 = pipeline.design_one(sp, fast)
    gen = d2.result.generator.system
    rig = _dc_motor_thresholds(sp, d2, ("norm-lmi",))["norm-lmi"][1]
    book = _dc_motor_thresholds(sp, d2, ("norm-lmi",), {"energy": "continuous"})["norm-lmi"][1]
    ts, N = plant.ts, rig.size
    col = 0  # d_meas within the d block
    asm = assemble(sp.plant, None, gen)
    dcol = asm.inputs["d"].start + col
    S = asm.system.columns([dcol])
    ro = asm.outputs["r"]
    w = np.linspace(0.5, np.pi / ts, 20000)
    lam, V = np.linalg.eig(S.A)
    cb = (S.C[ro] @ V).ravel() * np.linalg.solve(V, S.B).ravel()
    resp = np.abs((cb[None] / (np.exp(1j * w * ts)[:, None] - lam[None])).sum(1) + S.D[ro][0, 0])
    wst = w[np.argmax(resp)]
    k0 = N - nw
    sig = np.zeros(N)
    sig[k0:] = np.sin(wst * ts * np.arange(nw))
    sig *= g_dm.bound / math.sqrt((sig ** 2).sum() * ts)  # ‖d_meas‖₂ = 1.8 exactly
    worst_book = 0.0
    for dl in (-100.0, 100.0):
        pl = replace(sp.plant, B=sp.plant.B + unc["E"] @ (dl * unc["H"]))
        a = assemble(pl, None, gen)
        r = simulate(a.system.columns([dcol]), sig[:, None])[:, :, ro]
        J = ev(r, "rms", nw)[0]
        assert np.all(J <= rig * (1 + 1e-9)), float((J / rig).max())
        worst_book = max(worst_book, float((J / book).max()))
    assert worst_book > 1.0  # the continuous-energy (book) gain is not a bound for the sampled evaluation


# ---- Ch. 10–11 statistical thresholds -----------------------------------------------------------------------

A_T = np.array([[-0.0085, 0, 0.0085], [0, -0.0195, 0.0084], [0.0085, 0.0084, -0.0169]])
AD_T = expm(A_T)
Q_T = 0.1 * np.eye(3)


def test_ex101_both_conventions_and_ex111():
    one = (np.array([[1.0, 0, 0]]), np.array([[0.1]]), np.array([[1.0]]), 0.05)
    three = (np.eye(3), 0.1 * np.eye(3), np.eye(3), 0.1)
    res = {}
    for name, (C, R, Ff, Lf) in {"one": one, "three": three}.items():
        for conv in ("book", "consistent"):
            res[name, conv] = glr.kf_glr_threshold(AD_T, C, Q_T, R, np.zeros((3, Ff.shape[1])), Ff, Lf, 15, 0.05, conv)
    assert abs(res["one", "book"]["value"] - 25.6222) < 1e-3 and abs(res["one", "book"]["delta2"] - 0.3781) < 1e-3
    assert abs(res["three", "book"]["value"] - 27.4760) < 1e-3 and abs(res["three", "book"]["delta2"] - 1.5213) < 1e-3
    assert abs(res["one", "consistent"]["value"] - 26.8179) < 1e-3 and res["one", "consistent"]["dof"] == 16
    assert abs(res["three", "consistent"]["value"] - 66.8979) < 1e-3 and res["three", "consistent"]["dof"] == 48
    assert res["one", "book"]["far_bound_alg_10_7"] > 0.999  # the useless Alg 10.7 bound
    # Ex. 11.1 (b) three sensors, (a) one sensor with the block-diagonal Σ̃ and window energy
    kg = glr.kalman_gain(AD_T, np.eye(3), Q_T, 0.1 * np.eye(3), "book")
    b = glr.bounded_disturbance_threshold(AD_T - kg["L"], kg["L"], np.eye(3), np.eye(3), np.eye(3), np.zeros((3, 3)),
                                          Q_T, np.zeros((3, 3)), 0.1 * np.eye(3), 15, 0.05, 0.05)
    assert abs(b["value"] - 68.0159) < 2e-3
    C1 = np.array([[1.0, 0, 0]])
    k1 = glr.kalman_gain(AD_T, C1, Q_T, np.array([[0.1]]), "book")
    a = glr.bounded_disturbance_threshold(AD_T - k1["L"] @ C1, k1["L"], C1, np.eye(1), C1, np.zeros((3, 3)), Q_T,
                                          np.zeros((3, 1)), np.array([[0.1]]), 15, 0.05, 0.05, energy="window",
                                          sigma="blockdiag", Sigma_r=k1["Sigma_r"])
    assert abs(a["value"] - 26.3349) < 1e-3


def _innovations(L, C, R, runs, steps, rng):
    """Fault-free residual r = y − C x̂ of the predictor x̂⁺ = A x̂ + L (y − C x̂) on the tank model."""
    n, m = 3, C.shape[0]
    x = np.zeros((runs, n))
    xh = np.zeros((runs, n))
    out = np.empty((runs, steps, m))
    for k in range(steps):
        y = x @ C.T + rng.standard_normal((runs, m)) @ np.linalg.cholesky(R).T
        r = y - xh @ C.T
        out[:, k] = r
        xh = xh @ AD_T.T + r @ L.T
        x = x @ AD_T.T + rng.standard_normal((runs, n)) * math.sqrt(0.1)
    return out


def test_kf_glr_far_consistent_meets_alpha_book_misses():
    rng = np.random.default_rng(7)
    C, R = np.array([[1.0, 0, 0]]), np.array([[0.1]])
    runs, s, alpha = 6000, 15, 0.05
    cons = glr.kf_glr_threshold(AD_T, C, Q_T, R, np.zeros((3, 1)), np.ones((1, 1)), 0.0, s, alpha, "consistent")
    r = _innovations(cons["L"], C, R, runs, 400, rng)[:, -(s + 1):, 0]
    stat = (r ** 2).sum(axis=1) / cons["Sigma_r"][0, 0]
    lo, hi = binom.ppf([0.005, 0.995], runs, alpha) / runs
    far = float((stat > cons["value"]).mean())
    assert lo <= far <= hi  # L_f = 0: the exact χ²(16) level
    cons_f = glr.kf_glr_threshold(AD_T, C, Q_T, R, np.zeros((3, 1)), np.ones((1, 1)), 0.05, s, alpha, "consistent")
    assert float((stat > cons_f["value"]).mean()) <= alpha  # fault tolerance L_f: FAR bound
    book = glr.kf_glr_threshold(AD_T, C, Q_T, R, np.zeros((3, 1)), np.ones((1, 1)), 0.05, s, alpha, "book")
    rb = _innovations(book["L"], C, R, runs, 400, rng)[:, -(s + 1):, 0]
    gam = glr.glr_gamma_statistic(rb, book["M"])
    assert float((gam > book["value"]).mean()) > 0.10  # digest §2.1: ≈ 17.7 % ≫ 5 %


def test_pipeline_chi2_threshold_far_in_binomial_interval():
    from fdi_cli import pipeline
    from fdi_cli.evaluation.functions import prepare_options
    from fdi_cli.spec import load_spec

    spec = load_spec("three_tank")
    spec.simulation["duration"] = 40.0
    spec.simulation["scenarios"] = []
    d = pipeline.design_one(spec, spec.designs[0])
    spec.evaluation["function"] = "chi2"
    spec.evaluation["options"] = prepare_options("chi2", {}, d.form, spec.plant)
    spec.evaluation["threshold"] = {"method": "chi2", "far": 0.02, "far_per": "sample", "margin": 1.0,
                                    "options": {"disturbances": "ignore"}}
    runs = 3000
    th, asm, sig = pipeline.assess(spec, d, runs=runs)
    from fdi_cli.simulate.montecarlo import SimulationSetup, fault_free_runs

    base = fault_free_runs(SimulationSetup(spec.plant, None, d.result.generator.system, spec.simulation, runs, 9,
                                           spec.plant.ts), 3)[0]
    J = evaluate(base.r, "chi2", th["window_samples"], spec.evaluation["options"])
    far = float((J[:, -1] > th["value"]).mean())
    lo, hi = binom.ppf([0.005, 0.995], runs, 0.02) / runs
    assert lo <= far <= hi, (far, th["distribution"])
    assert "Imhof" in th["distribution"] or "χ²" in th["distribution"]


def test_scalar_tests_cross_checks():
    assert abs(statistical.mean_test(0.05, 25, sigma=1.0)["value"] - 0.391993) < 1e-6
    assert abs(statistical.glr_scalar(0.05)["value"] - 1.920729) < 1e-6
    assert abs(statistical.glr_vector(0.05, 3)["value"] - 3.907364) < 1e-6
    assert abs(statistical.variance_chi2(0.05, 20)["value"] - 30.1435) < 1e-4
    mp = statistical.map_threshold(1, 1.0, 0.0, 2.0, 0.5)
    assert abs(mp["value"] - 1.0) < 1e-12
    mm = statistical.minimax_threshold(4, 1.0, 0.0, 1.0)
    assert abs(mm["value"] - 0.5) < 1e-9 and abs(mm["far"] - (1 - mm["fdr"])) < 1e-9
    lam = np.array([1.0, 2.0, 0.5])
    x = statistical.gchi2_isf(0.05, lam)
    z = np.random.default_rng(0).standard_normal((200000, 3)) ** 2 @ lam
    assert abs((z > x).mean() - 0.05) < 0.003
    assert abs(statistical.gchi2_isf(0.05, np.ones(48)) - chi2.isf(0.05, 48)) < 1e-9


# ---- Sec. 11.3 randomized thresholds ------------------------------------------------------------------------

def _vehicle_theta(N, seed):
    m, lV, lH, Iz, v, C0, k = 1850., 1.52931, 1.53069, 3870., 50., 103600., 1.7278
    A = np.array([[-(1 + k) * C0 / (m * v), (k * lH - lV) * C0 / (m * v ** 2) - 1],
                  [(k * lH - lV) * C0 / Iz, -(lV ** 2 + k * lH ** 2) * C0 / (Iz * v)]])
    B = np.array([[C0 / (m * v)], [lV * C0 / Iz]])
    G = np.array([[-(1 + k) / (m * v), (k * lH - lV) / (m * v ** 2)], [(k * lH - lV) / Iz, -(lV ** 2 + k * lH ** 2) / (Iz * v)]])
    H = np.array([[1 / (m * v)], [lV / Iz]])
    C, L = np.array([[0.0, 1.0]]), np.array([[10.4472], [31.7269]])
    R1 = hinf_norms((A - L @ C)[None], np.eye(2), C, np.zeros((1, 2)))[0]
    dC = np.random.default_rng(seed).uniform(-10000, 0, N)[:, None, None]
    g1 = hinf_norms(A + dC * G, B + dC * H, dC * G, dC * H)
    return R1, R1 * g1 * 0.2536


def test_sec_11_3_5_tables_and_sample_size():
    assert randomized.sample_size(0.01, 0.02) == 23026 and randomized.sample_size(0.01, 0.02, 10) == 10000
    R1, theta = _vehicle_theta(10000, 1)
    assert abs(R1 - 0.066933) < 1e-5
    for J, far in zip([0.078, 0.080, 0.082, 0.084], [8.43, 6.22, 3.90, 1.38]):
        assert abs(100 * randomized.far_estimate(theta, J, 0.02)["far"] - far) < 0.6
    for fa, J in zip([0.10, 0.05, 0.02], [0.0766, 0.0811, 0.0836]):
        assert abs(randomized.threshold_from_samples(theta, fa, 0.01, eps_margin=False)["theta"] - J) < 5e-4
    # (ε, δ) claim with the margin: on fresh samples the FAR of the threshold is ≤ FAR_a
    thr = randomized.threshold_from_samples(theta, 0.05, 0.01, eps_margin=True)["theta"]
    _, fresh = _vehicle_theta(20000, 2)
    assert float((fresh > thr).mean()) <= 0.05


# ---- evaluation functions ------------------------------------------------------------------------------------

@pytest.mark.parametrize("function,opts", [("rms", {}), ("average", {}), ("chi2", {"weight": [[2.0, 0.3], [0.3, 1.0]]}),
                                           ("rms", {"forgetting": 0.9}), ("chi2", {"forgetting": 0.95}),
                                           ("peak", {}), ("trend", {})])
def test_online_evaluator_matches_batch(function, opts):
    r = np.random.default_rng(1).standard_normal((5, 300, 2))
    Jb = evaluate(r, function, 20, opts)
    ev = OnlineEvaluator(function, 20, opts, 2, 5)
    Jo = np.stack([ev.step(r[:, k]) for k in range(300)], axis=1)
    assert np.allclose(Jb, Jo, rtol=1e-9, atol=1e-9)


def test_trend_filter_of_a_ramp():
    t = np.arange(2000) * 0.01
    J = evaluate((0.5 * t)[None, :, None], "trend", 1, {"trend_filter": 0.05, "ts": 0.01})
    assert abs(J[0, -1] - 0.5) < 0.5 * 0.12  # filtered derivative of a ramp (lag ≈ ts/(2α) for held samples)


def test_threshold_plots_and_tables(tmp_path):
    from fdi_cli.report import threshold_plots as tp

    t = np.linspace(0, 10, 200)
    p1 = tp.plot_evaluation(tmp_path / "j.png", t, np.abs(np.sin(t)), threshold=1.1, adaptive=0.5 + 0.05 * t, onset=5.0)
    x = np.random.default_rng(0).chisquare(16, 3000)
    p2 = tp.plot_statistic_histogram(tmp_path / "h.png", x, {"dof": 16}, threshold=chi2.isf(0.05, 16))
    md = tp.far_threshold_tables(x, [20, 25, 30], fars=(0.1, 0.05))
    th, far = tp.far_curve(x, [chi2.isf(0.05, 16)])
    p3 = tp.plot_far_curve(tmp_path / "f.png", [20, 25, 30], tp.far_curve(x, [20, 25, 30])[1], chosen=26.3, target=0.05)
    assert all((tmp_path / n).stat().st_size > 1000 for n in ("j.png", "h.png", "f.png")) and p1 and p2 and p3
    assert "FAR (%)" in md and abs(far[0] - 0.05) < 0.015
    assert "J_th" in tp.basis_text({"method": "chi2", "value": 1.0, "distribution": "χ²(16)"})

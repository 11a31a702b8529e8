"""Diagnostic observers (Ding 2008, Ch. 5): `do` (Alg. 5.1 / Thm 5.7), `do-gefang` (Alg. 5.2), the
parity ⇄ DO (Thms 5.12/5.13) and DO ⇄ FDF + post-filter (Thms 5.14/5.15, eqs. 5.131–5.134)
conversions.

* book examples marked as reproducing in the Ch. 5–6 digest §2: Ex 5.2, 5.3, 5.4, 5.5, 5.9 (with the
  digest's corrected data; printed numbers asserted with the digest's tolerances, properties where the
  parity space has dimension > 1);
* seeded random plants (n = 2..20, m = 1..6, continuous and discrete, with and without feedthrough; N_PLANTS,
  scaled by FDI_SLOW_BUDGET):
  R_u = 0 by `relative_transfer` and by an independent composition of the exported (A, B, C, D) with
  the plant, stable generator with the requested poles, every detectable fault seen when order auto;
* parity ⇄ DO and DO ⇄ FDF conversions give the same residual to 1e-8; the dead-beat DO equals the
  parity relation sample by sample (eq. 5.105).
"""

from __future__ import annotations

import numpy as np
import pytest
from budget import SLOW
from conftest import random_plant
from observer_plants import (
    EHSA_L,
    LIP_A,
    LIP_B,
    LIP_C,
    N_PLANTS,
    design,
    ehsa,
    independent_u_decoupling,
    lip100,
    make_plant,
    tf_at,
)

from fdi_cli.design.observer_parity.observer_forms import (
    companion,
    companion_last_column,
    do_from_parity_vector,
    do_to_parity,
    parity_window_residual,
    shift_parity_vector,
)
from fdi_cli.design.observer_parity.observers import do_to_fdf, fdf_to_do
from fdi_cli.design.registry import get_method
from fdi_cli.errors import MethodNotApplicable
from fdi_cli.model.internal import relative_transfer

# ---- book examples ---------------------------------------------------------------------------

def test_ex_5_2_fdf_ehsa_poles():
    """Ex 5.2: eig(A − LC) = −38611.6, −1257.85, −486.55 ± 365.30j, −29999.08 (≤ 0.1 %)."""
    res = design("fdf", ehsa(), L=EHSA_L.tolist())
    got = np.sort_complex(res.generator.system.poles())
    want = np.sort_complex(np.array([-38611.6, -29999.08, -1257.85, -486.55 + 365.30j, -486.55 - 365.30j]))
    assert np.allclose(got, want, rtol=1e-3)


def test_ex_5_3_do_ehsa():
    """Ex 5.3: s = σ_min = 2, 1-dim parity space, v_s normalised v_s,1(2) = 1; g = [−20000, −300]."""
    res = design("do", ehsa(), order=2, poles=[-100, -200], normalize="max")
    c, M = res.checks, res.generator.matrices
    assert c["sigma_min"] == 2 and c["sigma_max"] == 3 and c["parity_space_dim"] == 1
    v = M["parity_vectors"][0]
    assert v[3] == pytest.approx(1.0)
    assert v[0] == pytest.approx(-3.36332e-8, rel=1e-4)
    assert v[1] == pytest.approx(7.25086e-4, rel=1e-4)
    assert v[5] == pytest.approx(1 / 36244, rel=1e-4)
    assert abs(v[2]) < 1e-12 and abs(v[4]) < 1e-12
    assert np.allclose(M["g"], [-20000, -300])
    L = M["L"]
    assert L[0, 0] == pytest.approx(3.363e-8, rel=1e-3) and L[0, 1] == pytest.approx(0.55109, rel=1e-4)
    assert abs(L[1, 0]) < 1e-12 and L[1, 1] == pytest.approx(-0.99172, rel=1e-4)
    T = M["T"]
    assert T[0, 1] == pytest.approx(2.75908e-5, rel=1e-4) and T[0, 4] == pytest.approx(1.0)
    assert T[1, 4] == pytest.approx(2.75908e-5, rel=1e-4)
    assert np.allclose(np.delete(T[1], 4), 0, atol=1e-12)
    assert np.allclose(M["H"], 0) and np.allclose(M["q"], 0)
    assert np.allclose(M["v"], [[0, 1 / 36244]], rtol=1e-4, atol=1e-12)
    assert c["luenberger_TA_GT_LC"] < 1e-6  # digest: relative ~1e-6 (we get ~1e-16 from the scaled route)
    assert np.allclose(np.sort(np.real(res.generator.system.poles())), [-200, -100])
    assert c["known_input_decoupling"] < 1e-9


def test_ex_5_4_do_lip100_properties():
    """Ex 5.4: σ_min = 1, dim P_1 = 2 (assert properties); the printed v_s reproduces H, L, T."""
    res = design("do", lip100(), order=1, poles=[-3])
    c, M = res.checks, res.generator.matrices
    assert c["sigma_min"] == 1 and c["parity_space_dim"] == 2
    v = M["parity_vectors"][0]
    Ho = np.vstack([LIP_C, LIP_C @ LIP_A])
    assert np.linalg.norm(v @ Ho) < 1e-12 * np.linalg.norm(Ho)
    assert np.allclose(M["G"], [[-3]])
    assert np.allclose(M["T"], v[3:] @ LIP_C)
    assert np.allclose(M["L"], -v[:3] - (-3) * v[3:])
    assert np.allclose(M["H"], M["T"] @ LIP_B)
    # the printed parity vector through Thm 5.7 gives the printed H, L, T
    vp = np.array([0, 0.0645, -0.0051, -0.4947, 0.0041, 0.5011])
    obs = do_from_parity_vector(LIP_A, LIP_B, LIP_C, np.zeros((3, 1)), vp, np.array([-3.0]))
    assert np.allclose(obs.L, [[-1.4841, -0.0522, 1.5084]], atol=2e-4)
    assert obs.H[0, 0] == pytest.approx(-3.0739, abs=2e-4)
    assert np.allclose(obs.T, [[-0.4947, 0.0041, 0.5011, 0]])
    assert np.linalg.norm(vp) == pytest.approx(0.7071, abs=1e-3)


def test_ex_5_5_gefang_lip100():
    """Ex 5.5: G = companion(−1, −2, −3), X = I_3 (recovered by the digest); L to 1e-3, T to 5e-3."""
    G = [[0, 0, -6], [1, 0, -11], [0, 1, -6]]
    res = design("do-gefang", lip100(), G=G, X=np.eye(3).tolist())
    M, c = res.generator.matrices, res.checks
    a = c["char_poly_a"]  # a_0 .. a_4
    assert np.allclose(a[::-1], [1, 2.0510, -20.99796, -37.73485, 0], atol=1e-4)
    L_book = np.array([[-23.6928, -49.8218, 297.1340], [0.2995, -115.0328, 494.9239], [8.3036, -49.5223, 182.1012]])
    T_book = np.array([[-43.7363, 20.6009, 25.6136, -5.2725], [-31.9964, 32.0988, 5.1094, -10.0610],
                       [-3.9488, 11.1150, 66.6030, -3.5182]])
    assert np.allclose(M["L"], L_book, rtol=1e-3, atol=1e-3 * np.abs(L_book).max())
    assert np.allclose(M["T"], T_book, rtol=5e-3, atol=5e-3 * np.abs(T_book).max())
    assert c["luenberger_TA_GT_LC"] < 1e-10 and c["output_VC_WT"] < 1e-10
    assert M["W"].shape == (2, 3)  # the left null space of T C_Nᵀ (C_N = e4ᵀ) is 2-dim
    # the printed W (rank 1) gives the printed V = W T Cᵀ(CCᵀ)⁻¹ (first row)
    W = np.array([[-0.8461, 0.5040, -0.1734]])
    V = W @ T_book @ LIP_C.T
    assert np.allclose(V, [[21.5620, -3.1786, -30.6468]], atol=5e-3)
    assert c["known_input_decoupling"] < 1e-9


def test_ex_5_9_dc_motor_do_from_tf():
    """Ex 5.9: G_yu = 8.75/((1+1.225s)(1+0.03s)(1+0.005s)); v_s ∝ [a0 a1 a2 1];
    poles −10 (triple) give L = −[4442.18; 6557.14; 204.15] (a_2 corrected), H = [b0 0 0]ᵀ, q = 0."""
    den = np.polymul(np.polymul([1.225, 1], [0.03, 1]), [0.005, 1])
    b0 = 8.75 / den[0]
    a = den / den[0]  # [1, a2, a1, a0]
    A = np.zeros((3, 3))
    A[1:, :-1] = np.eye(2)
    A[:, -1] = -a[::-1][:3]  # observer canonical form (companion), C = e3ᵀ
    C = np.array([[0, 0, 1.0]])
    B = np.array([[b0], [0], [0]])
    res = design("do", make_plant(A, B, C), order=3, poles=[-10, -10, -10])
    M = res.generator.matrices
    v = M["parity_vectors"][0]
    v = v / v[-1]
    assert np.allclose(v, [5442.177, 6857.143, 234.1497, 1], rtol=1e-5)
    assert np.allclose(M["g"], [-1000, -300, -30])
    vss = M["v"][0, 0]
    assert np.allclose(M["L"][:, 0] / vss, [-4442.18, -6557.14, -204.15], rtol=1e-5)
    assert np.allclose(M["H"][:, 0] / vss, [47619.05, 0, 0], rtol=1e-5, atol=1e-6)
    assert np.allclose(M["q"], 0)
    assert res.checks["known_input_decoupling"] < 1e-12


# ---- conversions ----------------------------------------------------------------------------

def _gen_tf(G, H, L, W, V, Q, p):
    z = np.linalg.solve(p * np.eye(G.shape[0]) - G, np.hstack([H, L]))
    return np.hstack([-Q, V]) - W @ z


def test_parity_do_round_trip_lip100():
    res = design("do", lip100(), order=2, poles=[-2, -4], selection="all")
    M = res.generator.matrices
    Vs = M["parity_vectors"]
    for k, v in enumerate(Vs):
        L = M["L"] if k == 0 else M[f"L_{k + 1}"]
        vv = M["v"] if k == 0 else M[f"v_{k + 1}"]
        assert np.allclose(do_to_parity(L, vv, M["g"]), v, atol=1e-12 * np.abs(v).max())


@pytest.mark.parametrize("order", [2, 3, 4, 6])
def test_do_to_fdf_and_back_same_residual(order):
    """Thm 5.14 (s < n: constant V), s = n, Thm 5.15 (s > n: dynamic R); and (5.131)–(5.134)."""
    rng = np.random.default_rng(7 + order)
    pl = random_plant(rng, n=4, m=2, ku=1, kd=0, kf=2, feedthrough=True)
    A, B, C, D = pl.A, pl.B, pl.C, pl.D
    res = design("do", pl, order=order, poles=list(-1.0 - np.arange(order)))
    M = res.generator.matrices
    from fdi_cli.design.observer_parity.observer_forms import DiagnosticObserver

    obs = DiagnosticObserver(**{k: M[k] for k in ("G", "H", "L", "T", "v", "w", "q")})
    eq = do_to_fdf(A, B, C, D, obs)
    if order < 4:
        assert "5.14" in eq["theorem"] and eq["R"]["A"].shape == (0, 0) and eq["residual"] < 1e-10
    Lf, R = eq["Lf"], eq["R"]
    back = fdf_to_do(A, B, C, D, Lf, R["A"], R["B"], R["C"], R["D"])
    for p in (0.3 + 1.1j, -0.7 + 2j, 3j):
        r_do = _gen_tf(obs.G, obs.H, obs.L, obs.w, obs.v, obs.q, p)
        # FDF + R(p): r = R(p) (y − C x̂ − D u)
        fdf = tf_at(A - Lf @ C, np.hstack([B - Lf @ D, Lf]), -C, np.hstack([-D, np.eye(2)]), p)
        Rp = tf_at(R["A"], R["B"], R["C"], R["D"], p)
        assert np.allclose(Rp @ fdf, r_do, rtol=1e-8, atol=1e-8 * np.abs(r_do).max())
        r_back = _gen_tf(back["G"], back["H"], back["L"], back["W"], back["V"], back["Q"], p)
        assert np.allclose(r_back, r_do, rtol=1e-8, atol=1e-8 * np.abs(r_do).max())


def test_deadbeat_do_equals_parity_relation():
    """(5.105): with g = 0 the DO residual equals v_s (y_s − H_u,s u_s) from sample s on."""
    from fdi_cli.numerics.parity import markov_toeplitz
    from fdi_cli.simulate.lti import simulate

    rng = np.random.default_rng(3)
    pl = random_plant(rng, n=5, m=2, ku=2, kd=0, kf=2, domain="discrete", feedthrough=True)
    res = design("do", pl, order=3, deadbeat=True)
    v = res.generator.matrices["parity_vectors"][0]
    N = 60
    u = rng.standard_normal((N, 2))
    x = rng.standard_normal(5)
    y = np.zeros((N, 2))
    for k in range(N):
        y[k] = pl.C @ x + pl.D @ u[k]
        x = pl.A @ x + pl.B @ u[k]
    y = y + 0.0  # fault-free, but compare the non-zero parity residual of a perturbed output
    y[30:, 0] += 1.0  # a sensor step makes r non-trivial
    r_do = simulate(res.generator.system, np.hstack([u, y]))[0, :, 0]
    Hu = markov_toeplitz(pl.A, pl.B, pl.C, pl.D, 3)
    r_ps = parity_window_residual(v, Hu, y, u, 3)
    assert np.allclose(r_do[3:], r_ps[3:], atol=1e-10 * max(1.0, np.abs(r_ps[3:]).max()))
    assert np.abs(r_ps[3:30]).max() < 1e-10 and np.abs(r_ps[30:]).max() > 1e-3


def test_companion_helpers():
    assert np.allclose(companion_last_column(np.array([-100, -200])), [-20000, -300])
    assert np.allclose(companion_last_column(np.array([-10, -10, -10])), [-1000, -300, -30])
    assert np.allclose(np.sort(np.linalg.eigvals(companion(np.array([-6.0, -11, -6])))), [-3, -2, -1])


def test_do_not_applicable_below_sigma_min():
    with pytest.raises(MethodNotApplicable, match="σ_min"):
        design("do", ehsa(), order=1)


def test_do_deadbeat_rejected_in_continuous_time():
    with pytest.raises(MethodNotApplicable, match="deadbeat"):
        design("do", lip100(), order=1, deadbeat=True)


def test_do_listed_with_section_and_conditions():
    m = get_method("do")
    assert "Alg. 5.1" in m.section and "sigma_min" in m.conditions
    assert {"order", "poles", "selection", "normalize"} <= set(m.options.fields)


# ---- random plants ----------------------------------------------------------------------------

def _random_case(rng):
    # parity vectors of order s ≳ 6 lose digits (powers of A; Ding 2008 Sec. 6.8 motivates Alg. 6.15
    # by this): n ≤ 5 m keeps σ_min ≤ 5, where 1e-9 decoupling of u is reliably achieved
    m = int(rng.integers(1, 7))
    n = int(rng.integers(2, min(20, 5 * m) + 1))
    dom = "discrete" if rng.random() < 0.4 else "continuous"
    return random_plant(rng, n=n, m=m, ku=int(rng.integers(1, 3)), kd=0, kf=3, domain=dom,
                        feedthrough=bool(rng.random() < 0.5))


def _check_do(pl, rng):
    from fdi_cli.analysis.detectability import detectability

    opts = {}
    res0 = design("do", pl)  # order auto, default poles
    s = res0.checks["order_s"]
    if pl.discrete:
        poles = list(np.linspace(-0.6, 0.6, s))
    else:
        poles = list(-np.linspace(1.0, 3.0, s))
    res = design("do", pl, order=s, poles=poles, **opts)
    gen = res.generator.system
    assert gen.is_stable()
    assert res.checks["pole_relative_error"] < 1e-6
    assert relative_transfer(pl, gen, "u") < 1e-9
    assert independent_u_decoupling(pl, gen, rng) < 1e-9
    assert res.checks["luenberger_TA_GT_LC"] < 1e-8
    det = detectability(pl)
    for f in pl.additive_faults:
        if det[f.name]["detectable"]:
            assert relative_transfer(pl, gen, "f", [f.column]) > 1e-8, f.name


@pytest.mark.slow  # N_PLANTS scaled by FDI_SLOW_BUDGET
def test_do_random_plants():
    rng = np.random.default_rng(20080501)
    for _ in range(N_PLANTS):
        _check_do(_random_case(rng), rng)


@pytest.mark.slow  # N_PLANTS scaled by FDI_SLOW_BUDGET
def test_parity_do_equivalence_random():
    """Thm 5.12/5.13 on random plants: DO → parity vector → DO gives the same matrices (1e-8)."""
    rng = np.random.default_rng(99)
    for _ in range(N_PLANTS):
        pl = _random_case(rng)
        res = design("do", pl)
        M = res.generator.matrices
        c = float(M["shift"][0])  # discrete plants: realised for A − cI (z̃ = z − c)
        vt = do_to_parity(M["L"], M["v"], M["g"])
        v = shift_parity_vector(vt, c, pl.m)
        assert np.allclose(v, M["parity_vectors"][0], atol=1e-8 * np.abs(v).max())
        obs = do_from_parity_vector(pl.A - c * np.eye(pl.n), pl.B, pl.C, pl.D, vt, M["g"])
        for key in ("L", "H", "T", "q"):
            ref = M[key]
            assert np.allclose(getattr(obs, key), ref, atol=1e-8 * max(np.abs(ref).max(), 1.0)), key


@pytest.mark.slow
def test_do_random_plants_slow():
    rng = np.random.default_rng(4242)
    for _ in range(int(300 * SLOW)):
        _check_do(_random_case(rng), rng)


def test_parity_selection_options():
    """`parity` keeps its default (order σ_max, all vectors); the new selection options give one
    vector that sees every detectable fault (auto), or the chosen basis vector."""
    from dataclasses import replace

    pl = replace(lip100(), ts=0.03)
    base = design("parity", pl)
    assert base.checks["order_s"] == 2 and base.generator.system.n_outputs == base.checks["parity_space_dim"]
    res = design("parity", pl, selection="auto")
    assert res.generator.system.n_outputs == 1 and res.checks["known_input_decoupling"] < 1e-9
    assert all(x > 1e-8 for x in res.checks["fault_relative_transfer"].values())
    assert np.allclose(res.generator.matrices["vs_Hus"], res.generator.matrices["parity_vectors"] @
                       res.generator.matrices["H_us"])
    one = design("parity", pl, order="min", index=1, normalize="max")
    assert one.checks["order_s"] == 1 and np.abs(one.generator.matrices["parity_vectors"]).max() == pytest.approx(1.0)

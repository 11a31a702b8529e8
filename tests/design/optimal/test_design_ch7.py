"""Ch. 7 design methods (Ding 2008, Sec. 7.3–7.11): book examples with the Ch. 7 digest's corrected
data, optimality of the unified solution on seeded random plants, and the applicability checks.

Achieved indices are always computed from the exported generator composed with the plant
(``internal_form``), never from the method's own matrices.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fdi_cli.design.registry import check_applies, choose_method, get_method
from fdi_cli.errors import MethodNotApplicable
from fdi_cli.model.internal import internal_form, relative_transfer
from fdi_cli.model.plant import Plant, plant_from_matrices
from fdi_cli.numerics.norms import h2_norm, hinf_norm, hminus_index


def mk(A, B, C, D=None, Ed=None, Fd=None, Ef=None, Ff=None, domain="continuous", ts=None) -> Plant:
    return plant_from_matrices(A, B, C, D, Ed, Fd, Ef, Ff, domain=domain, ts=ts, names=True)


def achieved(plant, result) -> dict:
    """H∞, H− and H2 indices of the exported generator composed with the plant."""
    f = internal_form(plant, result.generator.system)
    Rd, Rf = f.block("d"), f.block("f")
    rd = hinf_norm(Rd)
    return {"Rd": rd, "Sf_inf": hinf_norm(Rf), "Sf_minus": hminus_index(Rf), "form": f,
            "J0": hminus_index(Rf) / rd, "Jinf": hinf_norm(Rf) / rd}


# ---- book data (Ch. 7 digest §2, corrected) --------------------------------------------------
LIP_A = np.array([[0, 0, -1.95, 0], [0, 0, 0, 1.0], [0, -0.12864, -1.9148, -0.0082], [0, 21.4745, 26.31, -0.1362]])
LIP_B = np.array([[0], [0], [-6.1343], [84.303]])


def lip100_ex76():
    """Ex. 7.6 with E_d = [B, 0_{4×3}], F_d = [I₃, 0] (digest: the printed E_d = [0 B] does not reproduce)."""
    return mk(LIP_A, LIP_B, np.eye(4)[:3], Ed=np.hstack([LIP_B, np.zeros((4, 3))]),
              Fd=np.hstack([np.eye(3), np.zeros((3, 1))]), Ef=np.hstack([LIP_B, np.zeros((4, 3))]),
              Ff=np.hstack([np.zeros((3, 1)), np.eye(3)]))


def vehicle_ex75():
    """Ex. 7.5 (C'_αV = 98600, digest) with E_d, F_d of (3.78)."""
    A = np.array([[-2.9077, -0.9762], [28.4186, -3.2546]])
    B = np.array([[1.0659], [38.9638]])
    C = np.array([[-145.3844, 1.1890], [0, 1.0000]])
    D = np.array([[53.2973], [0]])
    return mk(A, B, C, D, Ed=[[1, 0, 0], [0, 1, 0]], Fd=[[0, 0, 1], [0, 0, 0]],
              Ef=[[0, 0, 1.0659], [0, 0, 38.9638]], Ff=[[1, 0, 53.2973], [0, 1, 0]])


def ex73():
    return mk([[1, -1.30], [0.25, -0.25]], [[2], [1]], [[0, 1]], Ed=[[0.4], [0.5]], Ef=[[0.6], [0.1]],
              domain="discrete", ts=1.0)


def ex77():
    """Ex. 7.7 in the 8-state realisation of the digest (columns d₁, d₂, f₁, f₂)."""
    A = np.block([[np.zeros((4, 4)), np.eye(4)], [-np.eye(4), -4 * np.eye(4)]])
    B = np.vstack([np.zeros((4, 4)), np.eye(4)])
    N1 = np.array([[1, 0, 1, 0], [1, 1, 0, 0], [0, 0, 0, 0.]])
    N0 = np.array([[3, 1, 5, 0], [5, 2, 1, 0], [0, 0, 0, 0.]])
    D = np.array([[1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1.]])
    return mk(A, None, np.hstack([N0, N1]), Ed=B[:, :2], Fd=D[:, :2], Ef=B[:, 2:], Ff=D[:, 2:])


EHSA_A = np.array([[-884.67, 0, -3.06e5, 0, 0], [0, -3.6244e4, 0, 12.19e-4, -26.28], [1, 0, 0, 0, 0],
                   [0, -3.29e10, 5.02e12, 0, 0], [0, 1, 0, 0, 0]])
EHSA_B = np.array([[3.3973e4], [0], [0], [0], [0]])


def ehsa_ex74():
    C = np.array([[0, 0, 0, 1, 0], [0, 0, 0, 0, 1.0]])
    Ed = np.hstack([np.array([[0], [-1 / 7], [0], [0], [0]]), np.zeros((5, 2))])
    return mk(EHSA_A, EHSA_B, C, Ed=Ed, Fd=np.hstack([np.zeros((2, 1)), np.eye(2)]),
              Ef=np.hstack([EHSA_B, np.zeros((5, 2))]), Ff=np.hstack([np.zeros((2, 1)), np.eye(2)]))


# ---- book examples ----------------------------------------------------------------------------
def test_example_7_6_unified_lip100():
    p = lip100_ex76()
    r = get_method("unified").design(p, {})
    L = r.generator.matrices["L"]
    Lbook = np.array([[0.0006, 0.0711, -0.0013], [0.0711, 8.8764, -0.1619], [-6.1356, -0.1619, 0.0030],
                      [84.6187, 39.4106, -0.7188]])
    assert np.max(np.abs(L - Lbook)) < 5e-3
    big = np.abs(Lbook) > 1
    assert np.max(np.abs(L[big] / Lbook[big] - 1)) < 1e-3
    assert np.allclose(r.generator.matrices["V"], np.eye(3), atol=1e-12)
    a = achieved(p, r)
    assert abs(a["Rd"] - 1) < 1e-6  # V N̂_d co-inner, from the composed system
    assert abs(a["Jinf"] - r.checks["claimed_J_inf"]) / a["Jinf"] < 1e-4
    assert relative_transfer(p, r.generator.system, "u") < 1e-9


def test_example_7_5_alg_7_8_vehicle():
    p = vehicle_ex75()
    r = get_method("hinf_to_hminus").design(p, {"alpha": 1.0})
    assert np.max(np.abs(r.generator.matrices["L"] - [[0.0200, 0.0002], [0.7308, 0.0707]])) < 1e-4
    assert np.max(np.abs(r.generator.matrices["V"] - np.diag([0.0188, 1.0]))) < 1e-4
    a = achieved(p, r)
    assert abs(a["Sf_minus"] - 1) < 1e-6 and abs(a["Sf_inf"] - 1) < 1e-6  # σ_i(V₀N̂_f) ≡ α
    assert abs(a["Rd"] - 2.903) < 2e-3  # digest: ‖V̄ N̂_d,0‖∞ ≈ 2.903
    assert abs(a["J0"] - r.checks["claimed_J_0"]) / a["J0"] < 1e-4
    r2 = get_method("hinf_to_hminus").design(p, {"gamma": 1.0, "alpha": "max"})
    assert achieved(p, r2)["Rd"] < 1.0
    with pytest.raises(MethodNotApplicable, match="7.279"):
        get_method("hinf_to_hminus").design(p, {"gamma": 1.0, "alpha": 1.0})


def test_example_7_3_h2h2_and_parity_orders():
    p = ex73()
    r = get_method("h2h2").design(p, {"bandwidth": 0.005})
    assert abs(r.checks["claimed_J_opt_squared"] - 2.25) < 1e-9
    assert abs(r.checks["theta_opt"]) < 1e-9
    a = achieved(p, r)
    ratio = h2_norm(a["form"].block("f")) / h2_norm(a["form"].block("d"))
    assert 1.45 < ratio < 1.5 + 1e-9  # realised band-pass approaches √2.25 from below
    ref = {2: 0.030488, 3: 0.083333, 4: 0.153912, 5: 0.238331, 10: 0.744169, 20: 1.499322}
    sel = get_method("parity_order_select").design(p, {"s_max": 20, "tol": 1e-12})
    table = sel.checks["J_table"]
    for s, J in ref.items():
        assert abs(table[s] / J - 1) < 2e-5, (s, table[s], J)
    assert all(table[s] < table[s + 1] for s in range(2, 20))  # Thm 7.6
    assert table[20] < 2.25
    for s in (5, 10):
        v = get_method("parity_opt").design(p, {"order": s, "form": "vector", "norm": "2"})
        assert abs(v.checks["claimed_J_squared"] / ref[s] - 1) < 2e-5


def _fir_taps(form, block, s):
    sysb = form.block(block)
    taps, X = [sysb.D], sysb.B
    for _ in range(s + 3):
        taps.append(sysb.C @ X)
        X = sysb.A @ X
    return taps


def test_parity_opt_claims_match_the_exported_generator():
    """V_s H_{·,s} = [h(s) … h(0)] from the composed dead-beat generator's impulse response."""
    p = ex73()
    s = 6
    for form in ("matrix", "vector"):
        r = get_method("parity_opt").design(p, {"order": s, "form": form})
        f = internal_form(p, r.generator.system)
        hd, hf = _fir_taps(f, "d", s), _fir_taps(f, "f", s)
        assert max(np.abs(h).max() for h in hd[s + 1:]) < 1e-10  # FIR of length s + 1
        VHd = np.hstack(hd[s::-1])
        VHf = np.hstack(hf[s::-1])
        ratio = np.linalg.norm(VHf, 2) / np.linalg.norm(VHd, 2)
        claim = r.checks["claimed_J_plus"] if form == "matrix" else math.sqrt(r.checks["claimed_J_squared"])
        assert abs(ratio / claim - 1) < 1e-8
        if form == "matrix":
            assert np.allclose(VHd @ VHd.T, np.eye(VHd.shape[0]), atol=1e-9)  # disturbance whitened
    # approximate decoupling (Alg 7.3) is never better than the optimal vector (Sec. 7.3.3, Claim)
    ua = get_method("ud_approx_parity").design(p, {"order": s})
    f = internal_form(p, ua.generator.system)
    ratio_ua = (np.linalg.norm(np.hstack(_fir_taps(f, "f", s)[s::-1]), 2)
                / np.linalg.norm(np.hstack(_fir_taps(f, "d", s)[s::-1]), 2))
    vec = get_method("parity_opt").design(p, {"order": s, "form": "vector"})
    assert ratio_ua <= math.sqrt(vec.checks["claimed_J_squared"]) * (1 + 1e-9)
    assert ua.checks["vHd_2"] <= ua.checks["claimed_bound_vHd_2"] * (1 + 1e-9)


def test_example_7_7_unified_general_regularised():
    p = ex77()
    with pytest.raises(MethodNotApplicable, match="uido"):
        check_applies(get_method("unified"), p)
    for delta, J in ((0.1, 10.001), (0.01, 100.0), (0.001, 1000.0)):
        r = get_method("unified_general").design(p, {"delta": delta, "epsilon": 0.0})
        a = achieved(p, r)
        assert abs(a["Rd"] - 1) < 2e-4  # true ‖V N̂_d‖∞
        assert abs(a["Jinf"] / J - 1) < 1e-3
        assert any("1/δ" in w for w in r.warnings)
    r = get_method("unified_general").design(p, {"delta": 0.01, "epsilon": 0.0})
    assert abs(achieved(p, r)["Jinf"] / 99.1 - 1) < 0.02  # printed value, digest tolerance 2 %


def test_ehsa_fails_the_boundary_rank_condition():
    p = ehsa_ex74()
    for name in ("unified", "h2_observer"):
        reason = get_method(name).applies(p)
        assert reason is not None and "jω axis" in reason
        with pytest.raises(MethodNotApplicable):
            check_applies(get_method(name), p)


# ---- random plants: the unified solution is optimal ------------------------------------------
def random_plant(rng, n, m, kd, kf, discrete=False):
    from scipy.linalg import expm

    A = rng.standard_normal((n, n))
    A = A - (np.max(np.linalg.eigvals(A).real) + rng.uniform(0.2, 1.0)) * np.eye(n)
    ts = 0.2
    if discrete:
        A = expm(A * ts)
    B = rng.standard_normal((n, 1))
    return mk(A, B, rng.standard_normal((m, n)), rng.standard_normal((m, 1)), Ed=rng.standard_normal((n, kd)),
              Fd=rng.standard_normal((m, kd)), Ef=rng.standard_normal((n, kf)), Ff=rng.standard_normal((m, kf)),
              domain="discrete" if discrete else "continuous", ts=ts)


def closed_form_ratio(plant) -> float:
    """inf_ω σ_min(G_d⁻¹ G_f) for square invertible G_d (independent dense sweep incl. ω = ∞)."""
    from scipy.optimize import minimize_scalar

    from fdi_cli.numerics.norms import frequency_grid
    from fdi_cli.numerics.statespace import SS

    ts = plant.ts if plant.discrete else None
    Gd = SS(plant.A, plant.Ed, plant.C, plant.Fd, ts)
    Gf = SS(plant.A, plant.Ef, plant.C, plant.Ff, ts)

    def smin(w):
        gd, gf = Gd.at_frequencies(np.atleast_1d(w)), Gf.at_frequencies(np.atleast_1d(w))
        return np.array([np.linalg.svd(np.linalg.solve(a, b), compute_uv=False)[-1] for a, b in zip(gd, gf)])

    w = np.concatenate([[0.0], frequency_grid(Gd, 4000)])
    if plant.discrete:
        w = np.unique(np.concatenate([w, np.linspace(0, math.pi / ts, 2000)]))
    vals = smin(w)
    i = int(np.argmin(vals))
    best = float(vals[i])
    lo, hi = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
    if hi > lo:
        r = minimize_scalar(lambda x: float(smin(x)[0]), bounds=(lo, hi), method="bounded",
                            options={"xatol": 1e-12 * hi})
        best = min(best, float(r.fun))
    if not plant.discrete:
        best = min(best, float(np.linalg.svd(np.linalg.solve(plant.Fd, plant.Ff), compute_uv=False)[-1]))
    return best


OTHER = ("hinf_to_hminus", "h2_observer", "unified_general", "fdf", "h2h2")


@pytest.mark.parametrize("discrete", [False, True])
def test_unified_is_optimal_on_random_plants(discrete):
    rng = np.random.default_rng(77 + discrete)
    sizes = [2, 3, 5, 8, 11, 15]
    for i, n in enumerate(sizes):
        m = 2
        kd = m if i % 2 == 0 else m + 1
        p = random_plant(rng, n, m, kd, 2, discrete)
        assert get_method("unified").applies(p) is None
        ru = get_method("unified").design(p, {})
        au = achieved(p, ru)
        assert abs(au["Rd"] - 1) < 1e-6
        assert abs(au["J0"] - ru.checks["claimed_J_0"]) / au["J0"] < 1e-3
        if kd == m:
            ref = closed_form_ratio(p)
            assert abs(au["J0"] / ref - 1) < 1e-3, (n, au["J0"], ref)
        for name in OTHER:
            meth = get_method(name)
            if meth.applies(p) is not None:
                continue
            opts = {"delta": 0.01, "epsilon": 0.0} if name == "unified_general" else {}
            ao = achieved(p, meth.design(p, opts))
            assert_dominated(p, ao, au, name)


def assert_dominated(plant, ao, au, name):
    """Thm 7.15 pointwise: σ_i(RḠ_f(jω))/‖RḠ_d‖∞ ≤ σ_i(V N̂_f(jω)) for every i and every ω of a common
    grid (incl. ω = ∞ in CT), hence also for J_∞ and for the H−/H∞ ratio of the same singular value."""
    from fdi_cli.numerics.norms import frequency_grid, sigma_over_frequency

    fo, fu = ao["form"].block("f"), au["form"].block("f")
    w = np.concatenate([[0.0], frequency_grid([fo, fu], 3000)])
    so = sigma_over_frequency(fo, w) / ao["Rd"]
    su = sigma_over_frequency(fu, w) / au["Rd"]
    q = so.shape[1]
    assert np.all(so <= su[:, :q] * (1 + 1e-3) + 1e-12), name
    if not plant.discrete:
        do = np.linalg.svd(fo.D, compute_uv=False) / ao["Rd"]
        du = np.linalg.svd(fu.D, compute_uv=False) / au["Rd"]
        assert np.all(do <= du[:q] * (1 + 1e-3) + 1e-12), name
    assert ao["Jinf"] <= au["Jinf"] * (1 + 1e-3), (name, ao["Jinf"], au["Jinf"])
    # H−/H∞ ratio of the q-th singular value: unified's inf_ω σ_q bounds the other's
    assert so[:, -1].min() <= su[:, q - 1].min() * (1 + 1e-3) + 1e-12
    if q == su.shape[1]:
        assert ao["J0"] <= au["J0"] * (1 + 1e-3), (name, ao["J0"], au["J0"])


def test_parity_methods_never_beat_unified_in_dt():
    rng = np.random.default_rng(5)
    p = random_plant(rng, 3, 2, 3, 2, discrete=True)
    au = achieved(p, get_method("unified").design(p, {}))
    for name, opts in (("parity_opt", {"order": 4}), ("parity_opt", {"order": 4, "form": "vector"}),
                       ("ud_approx_parity", {"order": 4})):
        ao = achieved(p, get_method(name).design(p, opts))
        assert_dominated(p, ao, au, name)


# ---- registry, routing -------------------------------------------------------------------------
def test_unified_is_the_default_for_non_decouplable_disturbances():
    p = random_plant(np.random.default_rng(1), 4, 2, 3, 2)
    assert choose_method(p).name == "unified"


def test_routing_to_exact_decoupling_when_kd_below_m():
    rng = np.random.default_rng(2)
    p = random_plant(rng, 4, 3, 1, 2)
    for name in ("unified", "h2h2", "h2_observer"):
        with pytest.raises(MethodNotApplicable, match="uido"):
            check_applies(get_method(name), p)
    pd = random_plant(rng, 4, 3, 1, 2, discrete=True)
    with pytest.raises(MethodNotApplicable, match="uido"):
        get_method("parity_opt").design(pd, {"order": 3})


def test_unified_rejects_rank_deficient_fd_in_ct():
    rng = np.random.default_rng(3)
    p = random_plant(rng, 4, 2, 2, 2)
    p = Plant(**{**p.__dict__, "Fd": np.zeros((2, 2))})
    reason = get_method("unified").applies(p)
    assert reason is not None and "F_d lacks full row rank" in reason and "unified-general" in reason

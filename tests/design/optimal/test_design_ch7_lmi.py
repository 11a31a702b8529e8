"""Ch. 7 LMI / approximation designs (Ding 2008, Sec. 7.3.1, 7.6, 7.9.3–7.9.4): ``ud_approx_matrix``
(Alg. 7.2), ``hinf_to_hminus_lmi`` ((7.266), alternating LMIs), ``h2_to_hminus`` ((7.257)) and
``hinf_fi`` (OFIP (7.152)–(7.155)).

Every claimed index is compared with the index computed independently from the exported generator
composed with the plant (``internal_form``).
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from test_design_ch7 import achieved, assert_dominated, mk, random_plant, vehicle_ex75  # noqa: E402

from fdi_cli.design.registry import get_method
from fdi_cli.errors import MethodNotApplicable
from fdi_cli.model.internal import internal_form, relative_transfer
from fdi_cli.numerics.norms import h2_norm, hinf_norm, hminus_index, stable_part
from fdi_cli.numerics.statespace import SS

RTOL = 1e-4


def rel(a, b):
    return abs(a - b) / max(abs(b), 1e-300)


def dynamic_h2(form) -> float:
    """H2 norm of the strictly proper part of the composed d → r transfer (the cost of (7.244))."""
    Rd = stable_part(form.block("d"))
    return h2_norm(SS(Rd.A, Rd.B, Rd.C, np.zeros_like(Rd.D), Rd.ts))


# ---- registry ---------------------------------------------------------------------------------
def test_registered_with_sections_and_low_priority():
    for name, sec in (("ud_approx_matrix", "7.3.1"), ("hinf_to_hminus_lmi", "7.9.4"), ("h2_to_hminus", "7.9.3"),
                      ("hinf_fi", "7.6"), ("h2_to_h2", "7.9.1")):
        m = get_method(name)
        assert sec in m.section and m.priority <= 4


def test_no_scipy_or_cvxpy_at_import():
    code = ("import sys; import fdi_cli.design.optimal.lmi_tradeoff, fdi_cli.design.optimal.ud_approx, fdi_cli.design.optimal.hinf_fi; "
            "print(int('cvxpy' in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "0"


# ---- ud_approx_matrix (Alg. 7.2) ---------------------------------------------------------------
def test_ud_approx_matrix_random_plants():
    rng = np.random.default_rng(72)
    for n in (3, 4, 5):
        p = random_plant(rng, n, 2, 3, 2)
        r = get_method("ud_approx_matrix").design(p, {})
        c = r.checks
        sv = np.linalg.svd(np.vstack([p.Ed, p.Fd]), compute_uv=False)
        assert abs(c["approx_error_2"] - sv[1]) < 1e-12 * sv[0]  # Eckart–Young, rank m − 1 = 1
        assert abs(c["approx_error_fro"] - np.sqrt(np.sum(sv[1:] ** 2))) < 1e-12 * sv[0]
        gen = r.generator.system
        assert relative_transfer(p, gen, "u") < 1e-9
        a = achieved(p, r)
        assert rel(c["claimed_Rd_hinf"], a["Rd"]) < RTOL  # (7.89)–(7.91): d acts through ΔE_d, ΔF_d only
        assert rel(c["claimed_Sf_hinf"], a["Sf_inf"]) < RTOL
        # the approximated model is decoupled exactly
        from dataclasses import replace

        pa = replace(p, Ed=r.generator.matrices["Ed_hat"], Fd=r.generator.matrices["Fd_hat"], disturbances=())
        assert hinf_norm(internal_form(pa, gen).block("d")) < 1e-8 * a["Sf_inf"]
        # Sec. 7.3.3, Claim: direct optimisation (unified, Thm 7.15) is never worse
        au = achieved(p, get_method("unified").design(p, {}))
        assert_dominated(p, a, au, "ud_approx_matrix")


def test_ud_approx_matrix_vehicle_and_conditions():
    p = vehicle_ex75()  # Ex. 7.5 data: m = 2, k_d = 3, rank [E_d; F_d] = 3
    r = get_method("ud_approx_matrix").design(p, {"norm": "2"})
    assert r.checks["approx_rank"] == 1 and r.checks["approx_error"] == r.checks["approx_error_2"]
    assert rel(r.checks["claimed_Rd_hinf"], achieved(p, r)["Rd"]) < RTOL
    with pytest.raises(MethodNotApplicable, match="rank"):
        get_method("ud_approx_matrix").design(p, {"rank": 2})
    q = random_plant(np.random.default_rng(1), 4, 3, 1, 2)  # k_d < m: exact decoupling exists
    assert "uido" in get_method("ud_approx_matrix").applies(q)


# ---- hinf_to_hminus_lmi (7.266) ----------------------------------------------------------------
def test_hinf_to_hminus_lmi_between_fdf_and_unified_on_random_plants():
    rng = np.random.default_rng(766)
    count = 0
    for i in range(10):
        n = (2, 3, 4)[i % 3]
        kd = 2 + (i % 2)
        p = random_plant(rng, n, 2, kd, 2)
        assert get_method("hinf_to_hminus_lmi").applies(p) is None
        r = get_method("hinf_to_hminus_lmi").design(p, {"iterations": 4})
        a = achieved(p, r)
        c = r.checks
        # claims from the design's own matrices vs. the composition with the plant
        assert rel(c["claimed_J_0"], a["J0"]) < RTOL and rel(c["claimed_Rd_hinf"], a["Rd"]) < RTOL
        assert rel(c["claimed_Sf_hminus"], a["Sf_minus"]) < RTOL
        # LMI certificates (re-verified in the method) are consistent with the sweeps
        assert c["lmi_hminus"] <= a["Sf_minus"] * (1 + RTOL) and c["lmi_Rd_hinf"] >= a["Rd"] * (1 - RTOL)
        assert relative_transfer(p, r.generator.system, "u") < 1e-9
        au = achieved(p, get_method("unified").design(p, {}))
        # the baseline is the fdf gain with V = I, the post-filter the LMI design iterates with (not fdf's default)
        af = achieved(p, get_method("fdf").design(p, {"V": np.eye(p.m)}))
        assert a["J0"] <= au["J0"] * (1 + 1e-4), (i, a["J0"], au["J0"])  # unified is optimal (Thm 7.15)
        assert a["J0"] >= af["J0"] * (1 - 1e-6), (i, a["J0"], af["J0"])  # never below its start
        count += a["J0"] > af["J0"] * (1 + 1e-3)
    assert count >= 5  # the iteration improves on the plain fdf for most plants


def test_hinf_to_hminus_lmi_with_gamma_and_vehicle():
    p = vehicle_ex75()  # k_f = 3 > m = 2: surjective case (linearised B_LB_Lᵀ)
    r = get_method("hinf_to_hminus_lmi").design(p, {"iterations": 4})
    a = achieved(p, r)
    af = achieved(p, get_method("fdf").design(p, {"V": np.eye(p.m)}))
    assert rel(r.checks["claimed_J_0"], a["J0"]) < RTOL
    assert af["J0"] * (1 - 1e-6) <= a["J0"] <= (1 / 2.903) * (1 + 1e-3)  # Alg. 7.8 is the global optimum (Thm 7.14)
    q = random_plant(np.random.default_rng(9), 3, 2, 3, 2)
    rf = achieved(q, get_method("fdf").design(q, {"V": np.eye(q.m)}))
    gamma = 1.2 * rf["Rd"]
    rg = get_method("hinf_to_hminus_lmi").design(q, {"gamma": gamma, "start": "fdf", "iterations": 4})
    ag = achieved(q, rg)
    assert ag["Rd"] < gamma and ag["Sf_minus"] >= rf["Sf_minus"] * (1 - 1e-6)
    d = mk(q.A, q.B, q.C, q.D, q.Ed, q.Fd, q.Ef, q.Ff)
    from dataclasses import replace

    assert "continuous" in get_method("hinf_to_hminus_lmi").applies(replace(d, domain="discrete", ts=0.1))


# ---- h2_to_hminus (7.257) ----------------------------------------------------------------------
def test_h2_to_hminus_claims_and_bound():
    rng = np.random.default_rng(757)
    for _i in range(3):
        p = random_plant(rng, 3, 2, 3, 2)
        from fdi_cli.design.optimal.lmi_tradeoff import evaluate, h2_dynamic

        L2 = get_method("h2_observer").design(p, {}).generator.matrices["L"]  # Thm 7.9 gain (V = I cost too)
        h0 = h2_dynamic(p, L2)
        gamma = 1.3 * h0
        r = get_method("h2_to_hminus").design(p, {"gamma": gamma, "iterations": 4})
        f = internal_form(p, r.generator.system)
        h2 = dynamic_h2(f)
        hm = hminus_index(f.block("f"))
        assert rel(r.checks["claimed_h2_dynamic"], h2) < RTOL and rel(r.checks["claimed_Sf_hminus"], hm) < RTOL
        assert h2 < gamma
        assert r.checks["lmi_hminus"] <= hm * (1 + RTOL)
        assert hm >= evaluate(p, L2, "h2")["hminus"] * (1 - 1e-6)  # never below the H2-optimal start


# ---- hinf_fi (Sec. 7.6) ------------------------------------------------------------------------
def fi_error(plant, gen, W):
    """‖[W − R_f, R_d]‖∞ of the composition (reference-model form of the OFIP)."""
    f = internal_form(plant, gen)
    T = f.system.columns(list(range(f.slices["d"].start, f.slices["f"].stop)))
    Wz = np.hstack([np.zeros((plant.kf, plant.kd)), W])
    return hinf_norm(SS(T.A, T.B, -T.C, Wz - T.D)), hinf_norm(f.block("d"))


def test_hinf_fi_claims_random_plants():
    rng = np.random.default_rng(706)
    for _i in range(2):
        p = random_plant(rng, 3, 2, 2, 2)
        r = get_method("hinf_fi").design(p, {})
        e, rd = fi_error(p, r.generator.system, np.eye(2))
        assert rel(r.checks["claimed_fi_error_hinf"], e) < RTOL and e <= r.checks["lmi_bound"] * (1 + 1e-6)
        assert rel(r.checks["claimed_Rd_hinf"], rd) < RTOL
        assert relative_transfer(p, r.generator.system, "u") < 1e-9
        assert set(r.generator.estimates) == {f.name for f in p.additive_faults}
        rg = get_method("hinf_fi").design(p, {"gamma": 0.5 * rd})
        e2, rd2 = fi_error(p, rg.generator.system, np.eye(2))
        assert rd2 < 0.5 * rd and rel(rg.checks["claimed_Rd_hinf"], rd2) < RTOL


def test_hinf_fi_limitation_7_155():
    """Scalar f with F_f = 0: Ḡ_f(∞) = 0, so min ‖1 − RḠ_f‖∞ ≥ 1 (7.154)/(7.155)."""
    rng = np.random.default_rng(7155)
    p = random_plant(rng, 3, 2, 1, 1)
    p = mk(p.A, p.B, p.C, p.D, p.Ed, p.Fd, p.Ef, np.zeros((2, 1)))
    r = get_method("hinf_fi").design(p, {})
    e, _ = fi_error(p, r.generator.system, np.eye(1))
    assert e >= 1 - 1e-6 and any("7.154" in w for w in r.warnings)


# ---- h2_to_h2 (Thm 7.10, digest formulation (b)) -----------------------------------------------
@pytest.mark.parametrize("discrete", [False, True])
def test_h2_to_h2_claims_bound_and_split(discrete):
    rng = np.random.default_rng(710 + discrete)
    for i in range(2):
        p = random_plant(rng, 3, 2, 3, 2, discrete)
        if i == 1:  # F_dF_dᵀ = I: the exact split (7.199) of the disturbance H2 cost must hold (CT)
            Q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
            p = mk(p.A, p.B, p.C, p.D, p.Ed, Q[:2], p.Ef, p.Ff, domain=p.domain, ts=p.ts)
        r = get_method("h2_to_h2").design(p, {})
        c = r.checks
        f = internal_form(p, r.generator.system)
        hd = dynamic_h2(f)
        Rf = stable_part(f.block("f"))
        hf = h2_norm(SS(Rf.A, Rf.B, Rf.C, np.zeros_like(Rf.D), Rf.ts))
        assert rel(c["claimed_h2_dynamic_d"], hd) < RTOL and rel(c["claimed_h2_dynamic_f"], hf) < RTOL
        assert hd <= c["gamma"] * (1 + 1e-8)
        assert hf >= c["start_h2_dynamic_f"] * (1 - 1e-9)  # never below L₂ (Thm 7.9)
        if i == 1 and not discrete:
            assert abs(c["split_7_199_residual"]) < 1e-8 * hd ** 2
            assert hf > c["start_h2_dynamic_f"] * 1.01


def test_h2_to_h2_ehsa_fails_a3():
    from test_design_ch7 import ehsa_ex74

    reason = get_method("h2_to_h2").applies(ehsa_ex74())  # Ex. 7.4: A3 of Thm 7.9 fails at ω = 0 (digest [L1])
    assert reason is not None and "jω axis" in reason

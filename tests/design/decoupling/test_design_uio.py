"""Perfect unknown-input decoupling (Ding 2008, Ch. 6): `uido` (Alg. 6.12), `uido-minorder` (Alg. 6.12
looped over s), `ui-parity` (Alg. 6.13), `uio` (Alg. 6.10, Conditions I/II).

* Ch. 5–6 digest examples: Ex 6.2 (Rosenbrock ranks 7 > 6), Ex 6.3 (parity rank table of EHSA, solvable
  from s = 3), Ex 6.5/6.8 (LIP100 minimum order s = 1, T ∝ e1ᵀ, L ∝ [1, 0, −1.95]), Ex 6.6 (UIO for
  the vehicle), Ex 6.7 (EHSA UIDO, s = 3);
* 50 seeded random plants per method where decoupling exists (n = 2..20, m = 2..6, k_d < m; @slow, scaled by
  FDI_SLOW_BUDGET, never below 25):
  ‖R_d‖∞ ≤ 1e-8 ‖R_f‖∞ and R_u = 0 (relative_transfer and an independent composition of the exported
  (A, B, C, D) with the plant), generator stable with the requested poles, every fault that Thm 6.2
  calls decouplable has R_f ≠ 0;
* not-applicable cases raise MethodNotApplicable naming the failed condition.
"""

from __future__ import annotations

import numpy as np
import pytest
from budget import SLOW, scaled
from conftest import random_plant
from observer_plants import _ZOH_CACHE, composed, design, ehsa, lip100, make_plant, sample_points, tf_at

from fdi_cli.analysis.decoupling import puidp
from fdi_cli.design.registry import choose_method, get_method
from fdi_cli.errors import MethodNotApplicable
from fdi_cli.model.internal import relative_transfer

#: random plants per method: 50 at the full budget, 25 for ``make test`` (FDI_SLOW_BUDGET = 0.5)
N_PLANTS = scaled(50, minimum=25)

VEH_A = np.array([[-3.0551, -0.9750], [29.8597, -3.4196]])
VEH_B = np.array([[1.12], [40.9397]])
VEH_C = np.array([[-152.7568, 1.2493], [0, 1]])
VEH_D = np.array([[56.0], [0]])


# ---- examples --------------------------------------------------------------------------------

def test_ex_6_2_and_6_3_ehsa_existence():
    res = design("uido", ehsa(), order="min", poles=[-100, -200, -300])
    ex = res.checks["existence"]["theorem_6_2"]
    assert ex["rosenbrock_fd"] == 7 and ex["rosenbrock_d"] == 6 and ex["solvable"]
    table = {r["s"]: r for r in res.checks["order_search"]}
    assert table[2]["rank_Ho_Hd"] == 6 and table[2]["dim"] == 0  # s = 2: rank[H_o H_d] = 6 = rows
    assert table[3]["rank_Ho_Hd"] == 7 and table[3]["dim"] == 1
    assert res.checks["order_s"] == 3


def test_ex_6_7_uido_ehsa():
    res = design("uido", ehsa(), order=3, poles=[-100, -200, -300], normalize="max")
    M, c = res.generator.matrices, res.checks
    v = M["parity_vectors"][0]
    assert v[3] == pytest.approx(1.0)
    assert v[5] == pytest.approx(2.8911e-3, rel=1e-4) and v[7] == pytest.approx(3.2680e-6, rel=1e-4)
    assert v[4] == pytest.approx(8.7875e-14, rel=1e-3) and v[6] == pytest.approx(9.9331e-17, rel=1e-3)
    assert np.allclose(M["g"], [-6.0e6, -1.1e5, -6.0e2])
    T, L = M["T"], M["L"]
    assert T[0, 0] == pytest.approx(4.9864e-4, rel=1e-4) and T[0, 2] == pytest.approx(0.44113, rel=1e-4)
    assert T[0, 4] == pytest.approx(1.0) and T[1, 2] == pytest.approx(4.9864e-4, rel=1e-4)
    assert T[2, 4] == pytest.approx(3.2680e-6, rel=1e-4)
    assert L[0, 1] == pytest.approx(19.608, rel=1e-4) and L[1, 1] == pytest.approx(-0.64052, rel=1e-4)
    assert L[2, 1] == pytest.approx(-9.303e-4, rel=1e-3) and L[0, 0] == pytest.approx(5.96e-10, rel=1e-2)
    assert M["H"][0, 0] == pytest.approx(16.940, rel=1e-4) and np.allclose(M["H"][1:], 0)
    assert np.allclose(M["q"], 0)
    assert c["vs_Hds_relative"] < 1e-12 and c["TEd_LFd_relative"] < 1e-12
    assert c["luenberger_TA_GT_LC"] < 1e-10
    assert c["Rd_relative"] < 1e-8 and c["known_input_decoupling"] < 1e-9
    assert all(x > 1e-8 for x in c["fault_relative_transfer"].values())  # f1 (actuator) visible: 16.94


def test_ex_6_5_6_8_lip100_minimum_order():
    """Min-order UIDO for LIP100 with d = friction (E_d = B): s = 1, G = −1; T ∝ e1ᵀ and
    L ∝ [1, 0, −1.95] (book: T = [92.2308, 0, 0, 0], L = [92.2308, 0, −179.85], v = 46.1154 with w = 0.5)."""
    res = design("uido-minorder", lip100(), poles=[-1])
    M = res.generator.matrices
    assert res.checks["order_s"] == 1
    k = 92.2308 / M["T"][0, 0]
    assert np.allclose(k * M["T"], [[92.2308, 0, 0, 0]], atol=1e-9)
    assert np.allclose(k * M["L"], [[92.2308, 0, -179.850]], atol=2e-3)
    assert 0.5 * k * M["v"][0, 0] == pytest.approx(46.1154, rel=1e-6)
    assert np.allclose(M["G"], [[-1]])
    vis = res.checks["fault_relative_transfer"]
    assert vis["f_A"] < 1e-12  # the actuator fault enters like d: invisible, as it must be
    assert vis["f_S1"] > 1e-3 and vis["f_S3"] > 1e-3


def test_ex_6_6_uio_vehicle():
    pl = make_plant(VEH_A, VEH_B, VEH_C, VEH_D, Ed=[[1.0], [0]], Ef=np.hstack([np.zeros((2, 2)), VEH_B]),
                    Ff=np.hstack([np.eye(2), VEH_D]))
    res = design("uio", pl, L=[[-1, 0], [0, -1]], V=[[1, 1]])
    M, c = res.generator.matrices, res.checks
    assert np.allclose(M["M_ce"], [[-1 / 152.7568, 0]])
    assert np.allclose(M["T"], [[0, 0.0081784], [0, 1]], atol=1e-7)
    assert np.allclose(np.sort(np.real(res.generator.system.poles())), [-152.755, -2.177], atol=1e-3)
    assert np.allclose(M["G"], [[-152.5126, 1.22133], [29.8597, -2.4196]], atol=1e-4)
    assert np.allclose(M["K"], [[-0.0016, 0], [-0.19547, -1]], atol=1e-4)
    assert np.allclose(M["H"], [[0.33482], [40.9397]], atol=1e-4)
    assert np.allclose(M["P"], [[0, 0], [0, 1]], atol=1e-12)
    assert c["conditions"]["condition_I"]["holds"] and c["conditions"]["condition_II"]["holds"]
    assert c["luenberger_TA_GT_KC"] < 1e-12 and c["Rd_relative"] < 1e-12
    assert c["known_input_decoupling"] < 1e-12


def test_uio_not_applicable_conditions():
    # EHSA: C E_d = 0 → Condition I fails (rank CE_d = 0 < k_d = 1), yet the PUIDP is solvable (Ex 6.7)
    with pytest.raises(MethodNotApplicable, match="Condition I") as ei:
        design("uio", ehsa())
    assert "uido" in ei.value.alternatives and ei.value.exit_code == 3
    pl = make_plant(VEH_A, VEH_B, VEH_C, VEH_D, Ed=np.eye(2), Ef=VEH_B)
    with pytest.raises(MethodNotApplicable, match="m = 2 ≤ k_d = 2"):
        design("uio", pl)
    pl = make_plant(VEH_A, VEH_B, VEH_C, VEH_D, Ed=[[1.0], [0]], Fd=[[1.0], [0]], Ef=VEH_B)
    with pytest.raises(MethodNotApplicable, match="F_d"):
        design("uio", pl)


def test_uido_not_applicable_without_decoupling():
    pl = make_plant(VEH_A, VEH_B, VEH_C, VEH_D, Ed=np.eye(2), Ef=VEH_B)  # rank G_d = m
    with pytest.raises(MethodNotApplicable, match="Thm 6.2"):
        design("uido", pl)
    pl0 = make_plant(VEH_A, VEH_B, VEH_C, VEH_D, Ef=VEH_B)
    with pytest.raises(MethodNotApplicable, match="k_d = 0"):
        design("uido", pl0)


def test_default_method_is_uido_exactly_when_decoupling_exists():
    assert choose_method(lip100()).name == "uido"
    assert choose_method(make_plant(VEH_A, VEH_B, VEH_C, VEH_D, Ed=np.eye(2), Ef=VEH_B)).name == "fdf"
    assert choose_method(make_plant(VEH_A, VEH_B, VEH_C, VEH_D, Ef=VEH_B)).name == "fdf"


def test_decouple_option_selects_channels():
    pl = make_plant(VEH_A, VEH_B, VEH_C, VEH_D, Ed=[[1.0, 0], [0, 1]], Ef=np.hstack([np.zeros((2, 2)), VEH_B]),
                    Ff=np.hstack([np.eye(2), VEH_D]))
    from dataclasses import replace

    from fdi_cli.model.plant import DisturbanceGroup

    pl = replace(pl, disturbances=(DisturbanceGroup("bank", (0, 1)),))
    res = design("uido", pl, decouple=["bank[0]"])
    assert res.checks["Rd_relative"] < 1e-9
    assert relative_transfer(pl, res.generator.system, "d", [1]) > 1e-6  # the other channel is not removed
    with pytest.raises(MethodNotApplicable, match="not a declared"):
        design("uido", pl, decouple=["wind"])


# ---- random plants ----------------------------------------------------------------------------

def random_decouplable(rng, method):
    """A random plant with k_d < m and n ≤ 4 (m − k_d) (minimum decoupling order ≲ 4, where the parity
    route keeps ‖R_d‖ ≤ 1e-8 ‖R_f‖; at orders ≳ 5 the loss of digits of high-order parity vectors shows,
    see test_design_observers._random_case), for which Thm 6.2 holds."""
    while True:
        m = int(rng.integers(2, 7))
        kd = int(rng.integers(1, m))
        n = int(rng.integers(2, min(20, 4 * (m - kd)) + 1))
        dom = "discrete" if rng.random() < 0.4 else "continuous"
        fd = method != "uio" and bool(rng.random() < 0.4)
        pl = random_plant(rng, n=n, m=m, ku=int(rng.integers(1, 3)), kd=kd, kf=3, domain=dom, feedthrough=fd)
        if puidp(pl)["solvable"]:
            return pl


def hinf_grid(plant, gen, block, rng, k=40):
    """max over a frequency grid of σ_max of R_block from the independent composition R_y G_y·.

    For d the evaluation cannot resolve below its rounding floor 1e3·eps·‖R_y‖‖G_yd‖ (the product of
    two independently evaluated transfers); that floor is subtracted (and reported as the second value)."""
    if gen.ts is not None:
        pts = np.exp(1j * np.linspace(0.05, np.pi, k))
    else:
        mags = np.abs(np.concatenate([np.linalg.eigvals(plant.A), gen.poles(), [1.0]]))
        pts = 1j * np.logspace(np.log10(mags.min() / 100 + 1e-6), np.log10(mags.max() * 100), k)
    out, floor_max = 0.0, 0.0
    ku, kd = plant.ku, plant.kd
    for p in pts:
        _, Rd, Rf, _ = composed(plant, gen, p)
        R = {"d": Rd, "f": Rf}[block]
        val = np.linalg.norm(R, 2) if R.size else 0.0
        if block == "d" and R.size:
            Ry = tf_at(gen.A, gen.B, gen.C, gen.D, p)[:, ku:]
            A, Ed = plant.A, plant.Ed
            if gen.ts is not None and plant.domain == "continuous":
                A, Ball = _ZOH_CACHE[(id(plant), gen.ts)][1]  # filled by composed()
                Ed = Ball[:, ku:ku + kd]
            Gd = tf_at(A, Ed, plant.C, plant.Fd, p)
            floor = 1e3 * np.finfo(float).eps * np.linalg.norm(Ry, 2) * np.linalg.norm(Gd, 2)
            floor_max = max(floor_max, floor)
            val = max(val - floor, 0.0)
        out = max(out, val)
    return out


def check_decoupled(plant, gen, rng, cols=None):
    assert gen.is_stable()
    assert relative_transfer(plant, gen, "u") < 1e-9
    worst = 0.0
    for p in sample_points(rng, plant, gen):
        Ru, _, _, sc = composed(plant, gen, p)
        worst = max(worst, np.linalg.norm(Ru) / max(sc, 1e-300))
    assert worst < 1e-9
    assert relative_transfer(plant, gen, "d") < 1e-8
    rd, rf = hinf_grid(plant, gen, "d", rng), hinf_grid(plant, gen, "f", rng)
    assert rd <= 1e-8 * rf
    per = puidp(plant)["per_fault"]
    for f in plant.additive_faults:
        if per[f.name]["solvable"]:
            assert relative_transfer(plant, gen, "f", [f.column]) > 1e-8, f.name


def _poles(pl, s):
    return list(np.linspace(-0.5, 0.5, s)) if pl.discrete else list(-np.linspace(1.0, 2.5, s))


def _run_uido(rng, method="uido"):
    pl = random_decouplable(rng, method)
    s = design(method, pl).checks["order_s"]
    res = design(method, pl, poles=_poles(pl, s))
    assert res.checks["order_s"] == s and res.checks["pole_relative_error"] < 1e-6
    check_decoupled(pl, res.generator.system, rng)
    return pl, res


@pytest.mark.slow
def test_uido_random_plants():
    rng = np.random.default_rng(606)
    for _ in range(N_PLANTS):
        _run_uido(rng)


@pytest.mark.slow
def test_uido_minorder_random_plants_is_minimal():
    """Minimum order: no decoupled parity vector seeing a fault exists at s − 1 (checked with the
    analysis module's parity test (6.12))."""
    from fdi_cli.analysis.decoupling import fault_input_matrices
    from fdi_cli.numerics.parity import parity_rank_test

    rng = np.random.default_rng(607)
    for _ in range(N_PLANTS):
        pl, res = _run_uido(rng, "uido-minorder")
        s = res.checks["order_s"]
        E, F = fault_input_matrices(pl)
        assert parity_rank_test(pl.A, pl.C, pl.Ed, pl.Fd, E, F, s)["solvable"]
        if s > max(res.checks["sigma_min"], 1):
            assert not parity_rank_test(pl.A, pl.C, pl.Ed, pl.Fd, E, F, s - 1)["solvable"]


@pytest.mark.slow
def test_ui_parity_random_plants():
    rng = np.random.default_rng(608)
    for _ in range(N_PLANTS):
        pl = random_decouplable(rng, "ui-parity")
        res = design("ui-parity", pl)
        gen = res.generator.system
        G, s = gen.A, gen.n  # dead-beat: G nilpotent (eigenvalues of a Jordan block are too sensitive to test)
        assert gen.discrete and np.linalg.norm(np.linalg.matrix_power(G, s)) <= 1e-8 * max(1.0, np.linalg.norm(G)) ** s
        check_decoupled(pl, gen, rng)


@pytest.mark.slow
def test_uio_random_plants():
    rng = np.random.default_rng(609)
    done = 0
    while done < N_PLANTS:
        pl = random_decouplable(rng, "uio")
        if get_method("uio").applies(pl) is not None:  # Conditions I/II (stronger than Thm 6.2)
            continue
        res = design("uio", pl)
        check_decoupled(pl, res.generator.system, rng)
        assert res.checks["luenberger_TA_GT_KC"] < 1e-10 and res.checks["TEd_relative"] < 1e-12
        done += 1


def test_uio_placed_poles():
    rng = np.random.default_rng(610)
    done = 0
    while done < 10:
        pl = random_decouplable(rng, "uio")
        if get_method("uio").applies(pl) is not None:
            continue
        poles = list(-1.0 - np.arange(pl.n)) if not pl.discrete else list(np.linspace(-0.5, 0.5, pl.n))
        try:
            res = design("uio", pl, poles=poles)
        except MethodNotApplicable as exc:  # fixed invariant zeros: reported, not placed
            assert "pole placement" in str(exc)
            continue
        assert res.checks["pole_relative_error"] < 1e-6
        check_decoupled(pl, res.generator.system, rng)
        done += 1


@pytest.mark.slow
def test_uido_random_plants_slow():
    rng = np.random.default_rng(6060)
    for _ in range(int(200 * SLOW)):
        _run_uido(rng)




def test_uio_maximin_post_filter():
    """#19 item 2 for the UIO: V = 'maximin' picks the scalar combination v of the m decoupled residuals whose
    smallest fault gain is largest. Recomputed from the export at the reported probe points p:
    gain_j = (Σ_p |Q_y(p) G_fj(p)|²)^1/2 / ‖[E_f; F_f]_j‖ over (Σ_p ‖Q(p)‖²_F)^1/2; its minimum equals the
    reported one (1e-6 relative), is ≥ the equal-weight combination's and ≤ the dual bound; the residual stays
    decoupled. (With V = I the m-vector residual's gains ‖R_fj‖ dominate every unit row, so the default stays I.)"""
    from fdi_cli.numerics.statespace import SS

    rng = np.random.default_rng(1919)
    done = 0
    while done < 6:
        pl = random_decouplable(rng, "uio")
        if get_method("uio").applies(pl) is not None or pl.m - pl.kd < 2:
            continue
        res = design("uio", pl, V="maximin")
        gen = res.generator.system
        assert gen.C.shape[0] == 1
        check_decoupled(pl, gen, rng)
        mm = res.checks["maximin"]
        pts = np.array([complex(*z) for z in mm["probe_points"]])
        Q = gen.freqresp(pts)
        size = float(np.sqrt(sum(np.linalg.norm(q) ** 2 for q in Q)))
        gains = []
        for f in pl.additive_faults:
            e, fc = pl.Ef[:, [f.column]], pl.Ff[:, [f.column]]
            Gf = SS(pl.A, e, pl.C, fc, gen.ts).freqresp(pts)
            num = np.sqrt(sum(abs((Q[i][:, pl.ku:] @ Gf[i]).item()) ** 2 for i in range(pts.size)))
            gains.append(num / float(np.linalg.norm(np.vstack([e, fc]))) / size)
        g = min(gains)
        assert abs(g - mm["min_gain"]) <= 1e-6 * mm["min_gain"], (g, mm)
        assert mm["unoptimised_min_gain"] * (1 - 1e-9) <= g <= mm["dual_bound"] * (1 + 1e-9), (g, mm)
        done += 1

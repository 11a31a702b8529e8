"""Robust residual generators of Ding 2008, Ch. 8 (fdi_cli.design.robust.refmodel, fdi_cli.design.robust.stochastic).

Every robust design is checked against its promise *independently of the LMI that produced it*: the d → r
gain of the exported generator composed with sampled plants (``internal_form(sampled_plant, gen.system)``)
is at most the certified γ, and the generator is stable; the stochastic design's mean-square bounds hold in
a Monte Carlo."""

from __future__ import annotations

from dataclasses import replace
from functools import cache

import numpy as np
import pytest
from budget import SLOW, scaled
from conftest import random_plant, random_polytopic_plant

from fdi_cli.analysis.robust_generators import sampled_gains
from fdi_cli.design.registry import get_method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.model.plant import Fault, Plant
from fdi_cli.model.uncertainty import NormBounded, Polytopic, Stochastic

KEYS = ("A", "B", "C", "D", "Ed", "Fd")


def random_normbounded_plant(seed: int, n: int = 3, domain: str = "continuous", bound: float = 0.3):
    rng = np.random.default_rng(seed)
    p = random_plant(rng, n=n, m=2, ku=1, kd=2, kf=2, feedthrough=True, domain=domain)
    E = rng.standard_normal((n, 1))
    G = rng.standard_normal((1, n))
    # keep ‖E‖‖G‖·bound below the stability radius estimate 1/(2‖P‖)
    from scipy.linalg import solve_continuous_lyapunov, solve_discrete_lyapunov

    P = (solve_discrete_lyapunov(p.A.T, np.eye(n)) if domain == "discrete"
         else solve_continuous_lyapunov(p.A.T, -np.eye(n)))
    s = 1.0 / (2 * np.linalg.norm(P, 2) * np.linalg.norm(E) * np.linalg.norm(G) * bound)
    if domain == "discrete":
        s /= (np.linalg.norm(p.A, 2) + 1)
    U = NormBounded(E * s, np.zeros((2, 1)), G, 0.3 * rng.standard_normal((1, 1)), 0.3 * rng.standard_normal((1, 2)),
                    bound)
    return replace(p, meta={"uncertainty": U}), U


@cache
def _polytopic_design(seed: int, nv: int, domain: str):
    """``random_polytopic_plant(seed, nv=nv, domain=domain)`` (n = 3) and its refmodel-polytopic design with a budget that no load
    reaches (~5 s of CPU: the full refinement and the full-P re-certification of γ_ref are always made), built once
    and shared (read only) by the tests that check different things of it (positional arguments: one cache key)."""
    plant, U = random_polytopic_plant(seed, nv=nv, domain=domain)
    return plant, U, get_method("refmodel-polytopic").design(plant, {"time_limit": 3600})


@cache
def _normbounded_design(seed: int, domain: str):
    """``random_normbounded_plant(seed, domain=domain)`` and its default refmodel-normbounded design, built once and
    shared (read only)."""
    plant, U = random_normbounded_plant(seed, domain=domain)
    return plant, U, get_method("refmodel-normbounded").design(plant, {})


def _assert_promise(plant, U, res, count=200):
    gen = res.generator.system
    assert gen.is_stable()
    gamma = res.checks["certified_gamma_dr"]
    assert gamma is not None and np.isfinite(gamma)
    sg = sampled_gains(plant, U, gen, count=count, seed=11)
    assert sg["stable"].all()
    assert sg["max"] <= gamma * (1 + 1e-6), (sg["max"], gamma)
    return sg


# ---- reference model (Examples 7.6 / 8.1) -----------------------------------------------------------------------
LIP_A = np.array([[0, 0, -1.95, 0], [0, 0, 0, 1.0], [0, -0.12864, -1.9148, -0.0082], [0, 21.4745, 26.31, -0.1362]])
LIP_B = np.array([[0], [0], [-6.1343], [84.303]])


def _lip(closed_loop: bool):
    from scipy.signal import place_poles

    A = LIP_A
    if closed_loop:
        K = place_poles(LIP_A, LIP_B, [-3.1, -3.2, -3.3, -3.4]).gain_matrix
        A = LIP_A - LIP_B @ K
    C = np.hstack([np.eye(3), np.zeros((3, 1))])
    Ed = np.hstack([LIP_B, np.zeros((4, 3))])  # digest Ex. 8.1 [VERIFIED] reconstruction
    Fd = np.hstack([np.eye(3), np.zeros((3, 1))])
    Ef = np.hstack([LIP_B, np.zeros((4, 3))])
    Ff = np.hstack([np.zeros((3, 1)), np.eye(3)])
    faults = (Fault("fA", "actuator", 0), Fault("fS1", "sensor", 1), Fault("fS2", "sensor", 2), Fault("fS3", "sensor", 3))
    return Plant(A, LIP_B, C, np.zeros((3, 1)), Ed, Fd, Ef, Ff, faults=faults)


def test_reference_falls_back_to_unified_general(monkeypatch):
    """reference: auto uses unified_general when the unified solution fails (e.g. no stabilising Riccati
    solution of (7.294)); an explicit reference: unified reports that failure instead."""
    import fdi_cli.design.optimal.unified as U
    from fdi_cli.design.common import reference_model

    plant, _ = random_polytopic_plant(1)
    assert reference_model(plant, {})[2] == "unified"

    def fail(*a, **k):
        raise NumericsError("unified solution Riccati (7.294): no stabilising solution")

    monkeypatch.setattr(U, "design_unified", fail)
    L, V, ref = reference_model(plant, {})
    assert ref == "unified_general" and np.all(np.linalg.eigvals(plant.A - L @ plant.C).real < 0)
    with pytest.raises(NumericsError, match="7.294"):
        reference_model(plant, {"reference": "unified"})


@pytest.mark.parametrize("lyapunov", ["common", "vertex"])
def test_uncertified_design_names_the_failed_condition(monkeypatch, lyapunov):
    """When no candidate (L, V) gets a verified certificate (every LMI solve fails), refmodel-polytopic raises
    NumericsError (exit 3) naming the analysis LMI, its size, and in vertex mode the piecewise certificates."""
    import fdi_cli.analysis.robust_polytopic as robust
    import fdi_cli.design.robust.refinement as R

    def fail(*a, **k):
        raise NumericsError("solver failed")

    for mod, name in ((R, "_synth_blockdiag"), (R, "_analysis"), (robust, "robust_hinf_polytopic"),
                      (robust, "robust_hinf_polytopic_pd")):
        monkeypatch.setattr(mod, name, fail)
    plant, _ = random_polytopic_plant(1, n=3, nv=2)
    with pytest.raises(NumericsError, match=r"full-P analysis LMI \(9 states, 2 vertex system") as info:
        get_method("refmodel-polytopic").design(plant, {"lyapunov": lyapunov})
    assert (f"piecewise certificates on up to {R.PIECES} pieces" in str(info.value)) == (lyapunov == "vertex")


def test_reference_gain_examples_7_6_and_8_1():
    from fdi_cli.design.common import reference_model

    L76, V76, _ = reference_model(_lip(False), {})
    book76 = np.array([[0.0006, 0.0711, -0.0013], [0.0711, 8.8767, -0.1619], [-6.1356, -0.1619, 0.0030],
                       [84.6187, 39.4135, -0.7189]])
    assert np.allclose(L76, book76, atol=6e-4) and np.allclose(V76, np.eye(3))
    L81, V81, _ = reference_model(_lip(True), {})
    book81 = np.array([[1.1338, -0.1718, -0.3728], [-0.1718, 0.0260, 0.0565], [-6.5071, 0.0565, 0.1226],
                       [84.1928, 0.0167, 0.0362]])
    assert np.allclose(L81, book81, atol=2e-4) and np.allclose(V81, np.eye(3))
    ev = np.linalg.eigvals(_lip(True).A - L81 @ _lip(True).C)
    assert np.all(ev.real < 0)  # (the digest's "−8.20±5.35j, −1.42±0.83j" for A_ref is not reproduced here)


# ---- Example 8.3 ------------------------------------------------------------------------------------------------
def test_example_8_3_printed_solution():
    """L = P1⁻¹Y and (8.90), (8.91), (8.93) at the printed P1, P2, P3, Y, V (E_d, F_d, σ are not printed: the
    d/f columns are empty; the variance is the 5000 of Ex. 11.2)."""
    from fdi_cli.design.robust.stochastic import Alg83Data

    Ad = np.array([[0.6333, -0.0672], [2.0570, 0.6082]])
    Bd = np.array([[-0.0653], [3.4462]])
    C = np.array([[0.0, 1.0]])
    P1 = np.array([[31.2660, 0.6697], [0.6697, 0.0419]])
    P2 = np.array([[0.9343, -0.1390], [-0.1390, 0.0483]])
    P3 = np.array([[1.3667, 0.0550], [0.0550, 0.0237]])
    Y = np.array([[-2.1358], [-0.0312]])
    L = np.linalg.solve(P1, Y)
    assert np.allclose(L, [[-0.0796], [0.5288]], atol=1e-2)
    assert np.allclose(sorted(np.abs(np.linalg.eigvals(Ad - L @ C))), [0.037, 0.676], atol=1e-3)
    z = np.zeros
    plant = Plant(Ad, Bd, C, z((1, 1)), z((2, 0)), z((1, 0)), z((2, 0)), z((1, 0)), domain="discrete", ts=0.1)
    A1 = 1e-4 * np.array([[-0.0388, 0.0024], [0.1208, -0.0201]])
    B1 = 1e-4 * np.array([[0.0108], [0.3952]])
    U = Stochastic(({"A": A1, "B": B1, "C": z((1, 2)), "D": z((1, 1)), "Ed": z((2, 0)), "Fd": z((1, 0))},), (5000.0,))
    data = Alg83Data(plant, U, np.array([[0.2000], [1.4495]]), np.array([[5.7014]]))
    blocks = data.blocks(P1, P2, P3, Y, np.array([[5.7014]]), 50.0 ** 2, 0.0, 1.0, 0.0)
    for name in ("(8.90)", "(8.91)", "(8.93) corrected x-column"):
        M, sign, _ = blocks[name]
        assert np.linalg.eigvalsh(sign * (M + M.T) / 2)[0] > 0, name
    # the book's α1 = 50 is a preset just above the smallest α1 that (8.91) admits at these values
    Mc = np.hstack([5.7014 * C, -data.Cref])
    Pb = np.block([[P1, z((2, 2))], [z((2, 2)), P2]])
    assert 45 < float(np.sqrt(Mc @ np.linalg.solve(Pb, Mc.T))[0, 0]) < 50


# ---- refmodel-polytopic ----------------------------------------------------------------------------------------
# the tests sharing a cached design run on one xdist worker (make test: --dist loadgroup)
POLY1 = pytest.mark.xdist_group("ch8_polytopic_seed1")
NB3 = pytest.mark.xdist_group("ch8_normbounded_seed3")


#: the CT plant whose design the time-limit and plot tests share, the DT plant, and (FDI_SLOW_BUDGET = 1 only) a CT
#: plant with 3 vertices: the promise checked does not depend on the vertex count (8.6 s of the suite's time)
POLY_PLANTS = [pytest.param(1, "continuous", 2, marks=POLY1), (2, "discrete", 2), (4, "continuous", 3)][:scaled(3, 2)]


@pytest.mark.slow
@pytest.mark.parametrize("seed, domain, nv", POLY_PLANTS)
def test_refmodel_polytopic_promise(seed, domain, nv):
    from fdi_cli.design.robust.error_system import RefModelData
    from fdi_cli.numerics.norms import hinf_norm

    plant, U, res = _polytopic_design(seed, nv, domain)
    _assert_promise(plant, U, res)
    # γ_ref: the tracking error r_ref − r of sampled plants stays below the certificate
    c, g = res.checks, res.generator.matrices
    ts = plant.ts if plant.discrete else None
    rng = np.random.default_rng(3)
    for pv in U.sample(plant, 30, rng):
        d = {k: getattr(pv, k) - getattr(plant, k) for k in KEYS}
        e = RefModelData(plant, c["L_opt"], c["V_opt"], d).system(g["L"], g["V"], ts)
        assert hinf_norm(e) <= c["gamma_ref"] * (1 + 1e-6)
    assert c["gamma_ref_margins"] and min(c["gamma_ref_margins"].values()) > -1e-7
    assert c["worst_vertex"] in range(nv)


def test_refmodel_polytopic_with_ramos_peres_pieces(monkeypatch):
    """With the extended BRL over its size limit (forced here), the pieces are certified by the Ramos–Peres vertex
    pairs and (L, V) is re-designed at their fixed P_i: γ_ref stays below the common-P rounds, and the tracking
    error of the exported generator at the vertices and 30 sampled plants stays below γ_ref."""
    import fdi_cli.analysis.robust_polytopic as robust
    from fdi_cli.design.robust.error_system import RefModelData
    from fdi_cli.numerics.norms import hinf_norm

    monkeypatch.setattr(robust, "PD_MAX_UNKNOWNS", 0)
    plant, U = random_polytopic_plant(12, n=4, nv=4)
    res = get_method("refmodel-polytopic").design(plant, {})
    c, g = res.checks, res.generator.matrices
    assert c["lyapunov"] == "parameter-dependent (piecewise)"
    pd_rounds = [(h, v) for h, v in c["refinement"] if "parameter-dependent" in h]
    assert pd_rounds and not pd_rounds[0][0].endswith(" 0 with vertex P_i"), pd_rounds
    common = min(v for h, v in c["refinement"] if "full-P" in h or "fixed P" in h)
    assert c["gamma_ref"] < common * (1 - 1e-3)
    rng = np.random.default_rng(5)
    deltas = U.deltas(plant) + [{k: getattr(pv, k) - getattr(plant, k) for k in KEYS}
                                for pv in U.sample(plant, 30, rng)]
    for d in deltas:
        e = RefModelData(plant, c["L_opt"], c["V_opt"], d).system(g["L"], g["V"])
        assert hinf_norm(e) <= c["gamma_ref"] * (1 + 1e-6)


@POLY1
def test_refmodel_polytopic_time_limit(monkeypatch):
    """A time budget spent right after the first certified design (the book's block-diagonal LMI; marked spent
    there, so that the certificates after the refinement still run: a cap spent before any LMI refuses the design,
    tests/design/robust/test_time_cap.py) ends the refinement: the design is still certified (the tracking error at
    the vertices stays below γ_ref; the d → r certificate holds on the vertices and 40 sampled plants), the report
    says why it stopped, and the full refinement is no worse."""
    import fdi_cli.design.robust.refinement as R
    from fdi_cli.analysis.robust_generators import sampled_gains
    from fdi_cli.design.robust.error_system import RefModelData
    from fdi_cli.numerics.norms import hinf_norm

    blockdiag = R._synth_blockdiag

    def spent_after(ctx):
        out = blockdiag(ctx)
        ctx["expired"] = True  # as budget.expired marks a spent time budget
        return out

    monkeypatch.setattr(R, "_synth_blockdiag", spent_after)
    plant, U = random_polytopic_plant(1, n=3, nv=2)
    short = get_method("refmodel-polytopic").design(plant, {})
    monkeypatch.undo()
    c, g = short.checks, short.generator.matrices
    assert c["time_limit_reached"] and any("safety cap time_limit" in w for w in short.warnings)
    assert [h for h, _ in c["refinement"]] == ["Alg. 8.2 block-diagonal P"]  # the budget is checked before every solve
    for d in U.deltas(plant):
        assert hinf_norm(RefModelData(plant, c["L_opt"], c["V_opt"], d).system(g["L"], g["V"])) <= c["gamma_ref"] * (
            1 + 1e-6)
    sampled = sampled_gains(plant, U, short.generator.system, count=40)
    assert sampled["stable"].all() and sampled["max"] <= c["certified_gamma_dr"] * (1 + 1e-6)
    full = _polytopic_design(1, 2, "continuous")[2]  # the same plant, the full refinement (the promise test's)
    assert not full.checks["time_limit_reached"] and not any("safety cap" in w for w in full.warnings)
    assert full.checks["gamma_ref"] <= c["gamma_ref"] * (1 + 1e-6)


@pytest.mark.slow
def test_refmodel_polytopic_not_worse_than_unified():
    """Guaranteed: γ_ref ≤ the common-P certificate of the nominal unified design (a starting point of the
    refinement), and the vertex-dependent rounds (default) never end above the common-P rounds. Measured with the
    default options (4 pieces, solve_budget 12): γ_ref gets below even the unified design's worst *vertex* gain (an
    uncertified lower bound of its worst case) on the two smaller plants (0.853, 0.971); on the n = 3, 3-vertex plant
    it ends at 1.325 of it (1.11 with pieces 8 and solve_budget 40), which the bound below pins so that a worse
    default shows; bench/lmi_uncertain.py reports the distribution on larger plants. FDI_SLOW_BUDGET < 1 skips the
    slowest plant."""
    from fdi_cli.analysis.robust_polytopic import robust_hinf_polytopic
    from fdi_cli.design.robust.error_system import RefModelData

    ratios = {}
    for seed in (0, 2, 1)[:max(2, round(3 * SLOW))]:
        plant, U = random_polytopic_plant(10 + seed, n=2 + seed, nv=2 + seed)
        res = get_method("refmodel-polytopic").design(plant, {})
        c = res.checks
        deltas = U.deltas(plant)
        uni = robust_hinf_polytopic([RefModelData(plant, c["L_opt"], c["V_opt"], d).system(c["L_opt"], c["V_opt"])
                                     for d in deltas])["gamma"]
        assert c["gamma_ref"] <= uni * (1 + 1e-5)
        common = min(v for h, v in c["refinement"] if "full-P" in h or "fixed P" in h)
        assert c["gamma_ref"] <= common * (1 + 1e-6)
        ratios[seed] = c["gamma_ref"] / c["unified_worst_vertex_gain_ref"]
    bound = {0: 1.0, 2: 1.0, 1: 1.33}
    assert all(r < bound[s] for s, r in ratios.items()), ratios


def test_vehicle_lateral_benchmark():
    """The bundled benchmark's polytope with the norm cap: the certified d → r gain bounds 60 sampled plants and
    ‖L‖₂ ≤ κ. The common-P rounds (lyapunov: common, each (L, V) synthesis under the cap) are checked here, with a
    time budget out of reach so that they run to their end under any load (3.6 s of CPU; 9.0 s with the default's
    vertex-dependent rounds, which are checked on the random plants of test_refmodel_polytopic_promise)."""
    from fdi_cli.model.uncertainty import from_spec
    from fdi_cli.spec import load_spec

    s = load_spec("vehicle_lateral")
    U = from_spec(s.uncertainty, s.plant)
    plant = replace(s.plant, meta={"uncertainty": U})
    res = get_method("refmodel-polytopic").design(plant, {"L_bound": 200.0, "lyapunov": "common", "time_limit": 3600})
    assert res.checks["lyapunov"] == "common P"
    _assert_promise(plant, U, res, count=60)
    assert res.checks["L_norm"] <= 200.0 * (1 + 1e-6)


# ---- refmodel-normbounded ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed, domain", [pytest.param(3, "continuous", marks=NB3), (5, "discrete")])
def test_refmodel_normbounded_promise(seed, domain):
    plant, U, res = _normbounded_design(seed, domain)
    _assert_promise(plant, U, res)
    assert res.checks["gamma_ref"] > 0 and res.checks["eps"] > 0


@NB3
def test_L_bound_is_respected():
    plant, U, free = _normbounded_design(3, "continuous")  # shared with the promise test
    kappa = 0.5 * free.checks["L_norm"]
    capped = get_method("refmodel-normbounded").design(plant, {"L_bound": kappa})
    assert capped.checks["L_norm"] <= kappa * (1 + 1e-6)
    assert capped.checks["gamma_ref"] >= free.checks["gamma_ref"] * (1 - 1e-4)


@pytest.mark.slow
def test_example_8_1_smoke():
    """Ex. 8.1 is not reproducible (digest). Finding: with a full 2×3 Δ, σ_max(Δ) ≤ 1.7221, the closed loop
    (poles −3.1 … −3.4) is not robustly stable (a constant boundary Δ gives spectral abscissa ≈ +5.9 with G,
    ≈ +5.5 with G − HK), so no robust LMI can be feasible and the method says so. With a bound small enough
    for robust stability (0.2) the design is feasible and keeps its promise."""
    from scipy.signal import place_poles

    plant = _lip(True)
    K = place_poles(LIP_A, LIP_B, [-3.1, -3.2, -3.3, -3.4]).gain_matrix
    H = np.array([[0.0], [3.2], [0.0]])
    G = np.array([[0, 1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])
    E = np.array([[0, 0], [0, 0], [1.0, 0], [0, 1.0]])
    J = np.hstack([H, np.zeros((3, 3))])
    for GG in (G, G - H @ K):
        Ubad = NormBounded(E, np.zeros((3, 2)), GG, H, J, 1.7221)
        with pytest.raises(MethodNotApplicable, match="not robustly stable"):
            get_method("refmodel-normbounded").design(replace(plant, meta={"uncertainty": Ubad}), {})
    U = NormBounded(E, np.zeros((3, 2)), G, H, J, 0.2)
    plant = replace(plant, meta={"uncertainty": U})
    res = get_method("refmodel-normbounded").design(plant, {})
    assert 0.0 < res.checks["gamma_ref"] < 10.0
    _assert_promise(plant, U, res, count=int(50 * SLOW))


# ---- uncertainty-as-disturbance ---------------------------------------------------------------------------------
def test_uncertainty_as_disturbance_promise():
    plant, U = random_normbounded_plant(3)
    res = get_method("uncertainty-as-disturbance").design(plant, {})
    _assert_promise(plant, U, res)
    assert res.checks["base_method"] == "unified"
    res2 = get_method("uncertainty-as-disturbance").design(plant, {"base": "unified_general",
                                                                   "base_options": {"delta": 0.1}})
    assert res2.checks["base_method"] == "unified_general"


# ---- hminus-hinf-polytopic --------------------------------------------------------------------------------------
def test_hminus_hinf_polytopic_promise():
    from fdi_cli.model.internal import internal_form
    from fdi_cli.numerics.norms import hinf_norm

    plant, U = random_polytopic_plant(1)
    plant = replace(plant, Ff=plant.Ff + np.vstack([np.eye(2), np.zeros((0, 2))]))
    gamma = 20.0
    res = get_method("hminus-hinf-polytopic").design(plant, {"gamma": gamma})
    _assert_promise(plant, U, res, count=50)
    for pv in U.sample(plant, 30, np.random.default_rng(0)):
        form = internal_form(pv, res.generator.system)
        ud = form.system.columns(list(range(form.slices["u"].start, form.slices["d"].stop)))
        assert hinf_norm(ud) <= gamma * (1 + 1e-6)
    assert res.checks["gamma1_hminus_vertex"] > 0


# ---- stochastic-refmodel ----------------------------------------------------------------------------------------
def _vehicle_stochastic():
    A = np.array([[0.6333, -0.0672], [2.0570, 0.6082]])
    B = np.array([[-0.0653], [3.4462]])
    C = np.array([[0.0, 1.0]])
    z = np.zeros
    A1 = 1e-4 * np.array([[-0.0388, 0.0024], [0.1208, -0.0201]])
    B1 = 1e-4 * np.array([[0.0108], [0.3952]])
    # assumed E_d, F_d (not printed for Ex. 8.3): steering noise and yaw-rate sensor noise; σ_ΔC = 5000/√3
    Ed, Fd = np.hstack([0.1 * B, z((2, 1))]), np.array([[0.0, 0.05]])
    U = Stochastic(({"A": A1 * 50, "B": B1 * 50, "C": z((1, 2)), "D": z((1, 1)), "Ed": z((2, 2)),
                     "Fd": np.array([[0.0, 1e-3]])},), (5000.0 ** 2 / 3 / 2500,))
    plant = Plant(A, B, C, z((1, 1)), Ed, Fd, z((2, 1)), np.eye(1), domain="discrete", ts=0.1,
                  faults=(Fault("f_r", "sensor", 0),), meta={"uncertainty": U})
    return plant, U


def test_stochastic_refmodel_monte_carlo():
    from fdi_cli.analysis.robust_generators import reference_residual, stochastic_monte_carlo

    plant, U = _vehicle_stochastic()
    res = get_method("stochastic-refmodel").design(plant, {})
    c, g = res.checks, res.generator.matrices
    assert res.generator.system.is_stable()
    assert c["variance_bound_factor"] == 2.0  # V F_i ≠ 0: the rigorous factor
    rng = np.random.default_rng(0)
    N = 60
    u, d = rng.standard_normal((N, 1)), rng.standard_normal((N, 2))
    f = np.zeros((N, 1))
    f[30:] = 0.5
    mc = stochastic_monte_carlo(plant, U, g["L"], g["V"], u, d, f, runs=3000, seed=1)
    w = np.sum(u ** 2, 1) + np.sum(d ** 2, 1) + np.sum(f ** 2, 1)
    cum = np.concatenate([[0.0], np.cumsum(w)[:-1]])
    vbound = c["variance_bound_factor"] * (c["gamma1"] ** 2 * cum + c["gamma2"] ** 2 * w)
    assert np.all(mc["r_var"] <= 1.1 * vbound)  # 10 % for the Monte Carlo error of the sample variance
    rr = reference_residual(plant, c["L_opt"], c["V_opt"], d, f)
    wm = np.sum(d ** 2, 1) + np.sum(f ** 2, 1)
    cm = np.concatenate([[0.0], np.cumsum(wm)[:-1]])
    mbound = 2 * (c["alpha1"] ** 2 * cm + c["alpha2"] ** 2 * wm)
    err = np.sum((mc["r_mean"] - rr) ** 2, 1)
    se = 4 * np.sqrt(mc["r_var"] / 3000)  # sample-mean error allowance
    assert np.all(np.sqrt(err) <= np.sqrt(mbound) + se)
    assert c["ms_lmi_consistent"]


# ---- errors ----------------------------------------------------------------------------------------------------
def test_applies_reasons_and_errors():
    plant, U = random_polytopic_plant(1)
    bare = replace(plant, meta={})
    for name in ("refmodel-polytopic", "refmodel-normbounded", "uncertainty-as-disturbance", "stochastic-refmodel",
                 "hminus-hinf-polytopic"):
        m = get_method(name)
        assert "no model uncertainty is declared" in m.applies(bare)
        assert m.priority <= 3
    assert "needs norm_bounded" in get_method("refmodel-normbounded").applies(plant)
    assert "discrete" in get_method("stochastic-refmodel").applies(
        replace(plant, meta={"uncertainty": _vehicle_stochastic()[1]}))
    # an unstable vertex
    v = [dict(x) for x in U.vertices]
    v[1]["A"] = v[1]["A"] + 5 * np.eye(plant.n)
    bad = replace(plant, meta={"uncertainty": Polytopic(tuple(v))})
    with pytest.raises(MethodNotApplicable, match="vertex 1 of the polytope is unstable"):
        get_method("refmodel-polytopic").design(bad, {})
    # stable vertices without a common Lyapunov matrix: the LMI is infeasible, the message names the cause
    A0 = np.array([[-0.1, 1.0], [-10.0, -0.1]])
    A1 = np.array([[-0.1, 10.0], [-1.0, -0.1]])
    p2 = Plant(A0, np.ones((2, 1)), np.array([[1.0, 0.0]]), np.zeros((1, 1)), np.zeros((2, 1)), np.ones((1, 1)),
               np.zeros((2, 1)), np.ones((1, 1)), faults=(Fault("f", "sensor", 0),))
    U2 = Polytopic(({k: getattr(p2, k) for k in KEYS} | {"A": A0}, {k: getattr(p2, k) for k in KEYS} | {"A": A1}))
    p2u = replace(p2, meta={"uncertainty": U2})
    with pytest.raises(NumericsError, match="quadratic stability"):
        get_method("refmodel-polytopic").design(p2u, {"refine": 0, "lyapunov": "common"})
    # … which vertex-dependent Lyapunov matrices on pieces of the segment do certify (every convex combination
    # is stable): the design exists and keeps its promise on sampled plants
    res = get_method("refmodel-polytopic").design(p2u, {})
    assert res.checks["lyapunov"] == "parameter-dependent (piecewise)"
    _assert_promise(p2u, U2, res, count=40)
    # a plant that is not robustly stable
    pn, Un = random_normbounded_plant(3)
    big = replace(pn, meta={"uncertainty": replace(Un, bound=1e4)})
    with pytest.raises(MethodNotApplicable, match="not robustly stable"):
        get_method("refmodel-normbounded").design(big, {})


# ---- plots ---------------------------------------------------------------------------------------------------
@POLY1
def test_uncertainty_plots(tmp_path):
    from fdi_cli.report.uncertainty_plots import (
        plot_gain_histogram,
        plot_residual_band,
        uncertain_residual_runs,
    )

    plant, U, res = _polytopic_design(1, 2, "continuous")  # the promise test's design: its plots and table here
    rng = np.random.default_rng(0)
    N = 200
    u, d = rng.standard_normal((N, 1)), 0.1 * rng.standard_normal((N, plant.kd))
    f = np.zeros((N, plant.kf))
    f[120:, 0] = 1.0
    out = uncertain_residual_runs(plant, U, res.generator.system, u, d, f, ts=0.05, count=50)
    assert out["runs"].shape == (50, N, 2)
    p1 = plot_residual_band(tmp_path / "band.png", out["t"], out["runs"], out["nominal"], threshold=1.0, onset=6.0)
    sg = sampled_gains(plant, U, res.generator.system, count=50)
    p2 = plot_gain_histogram(tmp_path / "gains.png", sg["gains"], res.checks["certified_gamma_dr"])
    assert all((tmp_path / n).stat().st_size > 1000 for n in ("band.png", "gains.png")) and p1 and p2
    # the before/after table of the report: same sampled plants as sampled_gains (seed 0)
    from fdi_cli.analysis.robust_generators import robustness_table
    from fdi_cli.design.optimal.unified import fdf_generator

    c = res.checks
    ref, des = robustness_table(plant, U, {"reference": fdf_generator(plant, c["L_opt"], c["V_opt"]),
                                          "design": res.generator.system}, count=50, seed=0)
    assert des["worst_Rd"] == pytest.approx(sg["max"], rel=1e-9) and des["unstable"] == 0
    # the nominal plant of random_polytopic_plant need not lie in the polytope, so only the sampled worst case is
    # bounded by the certificate (seen with 5 common-P rounds: the nominal gain 1.917 above the sampled worst 1.556)
    assert des["worst_Rd"] <= c["certified_gamma_dr"] * (1 + 1e-6) and des["nominal_Rd"] > 0
    from fdi_cli.model.internal import internal_form
    from fdi_cli.numerics.norms import hminus_index

    worst_h = min(hminus_index(internal_form(pv, res.generator.system).block("f"))
                  for pv in U.sample(plant, 50, np.random.default_rng(0)))
    assert des["worst_Hminus"] == pytest.approx(worst_h, rel=1e-9) and ref["worst_Hminus"] > 0

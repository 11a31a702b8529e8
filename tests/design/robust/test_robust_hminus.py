"""``hminus-hinf-polytopic`` (Ding 2008, Sec. 8.4.2), CT and DT (fdi_cli.design.robust.hminus_polytopic).

* The H− vertex LMIs are checked against their derivation: with x = (pI − Â)⁻¹Ê_f w the quadratic
  form of the (Schur-reduced) matrix equals |G_rf(p) w|² − γ1²|w|², G_rf taken from the FDF composed
  with the vertex plant (p = jω CT, p = e^{jθ} DT; Thm 7.13 / Cor. 7.6 case I).
* Designs keep their promise independently of the LMI: the certified γ1 is at most the H− index of
  f → r of the exported generator at every vertex (frequency sweep and a dense grid), the generator and
  its compositions with 200 sampled plants are stable, and ‖(u, d) → r‖∞ ≤ γ(1 + 1e-6) there.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from budget import scaled
from conftest import random_polytopic_plant
from test_design_ch8 import _assert_promise

from fdi_cli.design.registry import get_method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.model.internal import internal_form
from fdi_cli.numerics.norms import hinf_norm

METHOD = "hminus-hinf-polytopic"


def _plant(seed, domain, nv=2):
    plant, U = random_polytopic_plant(seed, domain=domain, nv=nv)
    return replace(plant, Ff=plant.Ff + np.eye(2)), U  # F_f invertible (H− over the whole axis > 0)


def _grid_sigma_min(sys, discrete):
    w = np.linspace(0.0, np.pi / sys.ts, 4001) if discrete else np.concatenate([[0.0], np.logspace(-4, 5, 4000)])
    return float(np.linalg.svd(sys.at_frequencies(w), compute_uv=False)[:, -1].min())


def _check_design(plant, U, res, gamma):
    discrete = plant.discrete
    gen = res.generator.system
    assert gen.is_stable() and gen.discrete == discrete
    g1 = res.checks["gamma1_hminus_vertex"]
    assert g1 > 0
    # γ1 is a certificate at every vertex: never above the H− index of f → r of the exported generator
    for i, pv in enumerate(U.vertex_plants(plant)):
        Rf = internal_form(pv, gen).block("f")
        assert g1 <= res.checks["vertex_hminus_fr"][i] * (1 + 1e-6)
        assert g1 <= _grid_sigma_min(Rf, discrete) * (1 + 1e-6)
    _assert_promise(plant, U, res, count=200)  # stable compositions, sampled d → r ≤ certified bound
    worst = 0.0
    for pv in U.sample(plant, 200, np.random.default_rng(3)):
        form = internal_form(pv, gen)
        assert form.system.is_stable()
        ud = form.system.columns(list(range(form.slices["u"].start, form.slices["d"].stop)))
        worst = max(worst, hinf_norm(ud))
    assert worst <= gamma * (1 + 1e-6), (worst, gamma)
    return worst


@pytest.mark.parametrize("domain", ["continuous", "discrete"])
def test_hminus_lmi_matches_its_derivation(domain):
    """The LMI's quadratic form on the frequency response is exactly |G_rf w|² − γ1²|w|² (random data)."""
    from fdi_cli.design.optimal.unified import fdf_generator
    from fdi_cli.design.robust.error_system import open_loop_blocks
    from fdi_cli.design.robust.hminus_polytopic import _error_system_rows, _hminus_lmi

    plant, U = _plant(1, domain)
    d = U.deltas(plant)[0]
    pv = U.vertex_plants(plant)[0]
    rng = np.random.default_rng(5)
    n, m, kf = plant.n, plant.m, plant.kf
    Q1 = rng.standard_normal((n, n))
    Q1 = Q1 + Q1.T
    W = rng.standard_normal((n, n))
    P2 = W @ W.T + np.eye(n)
    Y = rng.standard_normal((n, m))
    V = rng.standard_normal((m, m))
    g1 = 0.37
    M = _hminus_lmi(_error_system_rows(plant, open_loop_blocks(plant, d), np.eye(n), P2, Y, V), Q1, P2, g1,
                    plant.discrete)
    k = 2 * n + kf
    if plant.discrete:  # Schur complement on the P2 block
        M = M[:k, :k] - M[:k, k:] @ np.linalg.solve(M[k:, k:], M[k:, :k])
    L = np.linalg.solve(P2, Y)
    Ah = np.block([[pv.A, np.zeros((n, n))], [d["A"] - L @ d["C"], plant.A - L @ plant.C]])
    Eh = np.vstack([plant.Ef, plant.Ef - L @ plant.Ff])
    Rf = internal_form(pv, fdf_generator(plant, L, V)).block("f")
    for w_ in (0.0, 0.3, 1.7):
        p = np.exp(1j * w_) if plant.discrete else 1j * w_
        w = rng.standard_normal(kf) + 1j * rng.standard_normal(kf)
        x = np.linalg.solve(p * np.eye(2 * n) - Ah, Eh @ w)
        v = np.concatenate([x, w])
        G = Rf.at_frequencies(np.array([w_ / plant.ts if plant.discrete else w_]))[0]
        lhs = np.real(v.conj() @ M @ v)
        rhs = np.linalg.norm(G @ w) ** 2 - g1 * np.linalg.norm(w) ** 2
        assert lhs == pytest.approx(rhs, rel=1e-8, abs=1e-8 * np.abs(M).max() * np.linalg.norm(v) ** 2)


def test_ct_regression():
    """The CT optimum γ1 is the one before the CT/DT factoring (seeds 1, 2; γ = 20). The optimal L is not unique (the
    LMI coordinates select one of them), so its d → r gain is checked against the promise: between the exact worst
    vertex gain and γ."""
    for seed, g1 in ((1, 0.7767991550291202), (2, 1.021927879459563)):
        plant, U = _plant(seed, "continuous")
        res = get_method(METHOD).design(plant, {"gamma": 20.0})
        assert res.checks["gamma1_hminus_vertex"] == pytest.approx(g1, rel=1e-4)
        assert max(res.checks["dr_vertex_gains"]) * (1 - 1e-9) <= res.checks["certified_gamma_dr"] <= 20.0
        assert not res.warnings
    _check_design(plant, U, res, 20.0)


#: FDI_SLOW_BUDGET < 1 runs the first two, one plant of each vertex count (seed 9 is a second 3-vertex plant: the
#: same LMIs and checks as seed 1)
DT_PLANTS = [(1, 3), (2, 2), (9, 3)][:scaled(3, minimum=2)]


@pytest.mark.slow
@pytest.mark.parametrize("seed,nv", DT_PLANTS)
def test_dt_design_keeps_its_promise(seed, nv):
    plant, U = _plant(seed, "discrete", nv)
    res = get_method(METHOD).design(plant, {"gamma": 20.0})
    assert not res.warnings
    assert "Lemma 7.9" in " ".join(res.checks["lmi_margins"])
    _check_design(plant, U, res, 20.0)
    # a looser robustness bound can only gain sensitivity (the feasible set grows with γ)
    loose = get_method(METHOD).design(plant, {"gamma": 40.0})
    assert loose.checks["gamma1_hminus_vertex"] >= res.checks["gamma1_hminus_vertex"] * (1 - 1e-4)
    _check_design(plant, U, loose, 40.0)


def test_dt_infeasible_names_the_cause():
    # f → y with an invariant zero at 1.996 (outside the unit circle): the Q2 = −P2 certificate cannot exist
    plant, _ = _plant(3, "discrete")
    with pytest.raises(NumericsError, match="zero dynamics") as exc:
        get_method(METHOD).design(plant, {"gamma": 20.0})
    assert "Lemma 7.9 BRL (DT)" in str(exc.value)
    # more faults than outputs: H− over the unit circle is 0
    p1, _ = random_polytopic_plant(1, m=1, domain="discrete")
    assert "more faults than outputs" in get_method(METHOD).applies(p1)
    with pytest.raises(MethodNotApplicable):
        get_method(METHOD).design(p1, {"gamma": 20.0})


@pytest.mark.slow
@pytest.mark.parametrize("seed,domain,nv", [(1, "continuous", 2), (2, "discrete", 2)])
def test_default_gamma_is_the_smallest_verified_one(seed, domain, nv):
    """No gamma given: the search ends converged (the wall-clock cap out of reach), the design keeps its promise at
    the γ found (composed independently with every vertex and 200 sampled plants), and the design at
    γ (1 − gamma_search_rtol) is refused by name."""
    from fdi_cli.numerics.defaults import defaults

    plant, U = _plant(seed, domain, nv)
    res = get_method(METHOD).design(plant, {"time_limit": 3600})
    c, rtol = res.checks, defaults["gamma_search_rtol"]
    lo, hi = c["gamma_search_bracket"]
    assert c["gamma_search_converged"] and 0 < lo < hi == c["gamma"] <= lo * (1 + rtol) * (1 + 1e-12)
    assert not res.warnings
    _check_design(plant, U, res, c["gamma"])
    with pytest.raises(NumericsError, match="Sec. 8.4.2 H−/H∞ design"):
        get_method(METHOD).design(plant, {"gamma": c["gamma"] * (1 - rtol)})


def test_default_gamma_search_refuses_by_name():
    """The DT plant whose vertex zero dynamics admit no block-diagonal certificate: no γ verifies, the search spends
    its work budget and the refusal names the search and the cause."""
    plant, _ = _plant(3, "discrete")
    with pytest.raises(NumericsError, match="no γ with a verified solution") as exc:
        get_method(METHOD).design(plant, {"time_limit": 3600, "solve_budget": 4})
    assert "zero dynamics" in str(exc.value) and "solve_budget = 4" in str(exc.value)

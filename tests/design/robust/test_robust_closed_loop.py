"""Ch. 8 designs on the declared loop (Ding 2008, Sec. 3.6 with Sec. 8.3): the reference-model error system of a
closed loop, fast refusals, the export certificate."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import pytest
from conftest import random_closed_loop_plant, static_feedback

from fdi_cli.design.registry import get_method
from fdi_cli.errors import MethodNotApplicable, NumericsError


def _fr(s, z):
    return s.C @ np.linalg.solve(z * np.eye(s.n) - s.A, s.B) + s.D


def test_closed_loop_error_system_is_reference_minus_composed_residual():
    """RefModelData on loop_vertex blocks equals r_ref − r of the generator composed with the vertex loop."""
    from fdi_cli.design.common import reference_model
    from fdi_cli.design.optimal.unified import fdf_generator
    from fdi_cli.design.robust.error_system import RefModelData, loop_blocks
    from fdi_cli.model.loop import compose_generator
    from fdi_cli.numerics.statespace import SS

    p, U, _ = random_closed_loop_plant(0, n=6, nv=5)
    K = p.meta["controller"]
    assert np.max(np.linalg.eigvals(p.A).real) > 0  # open loop unstable
    Lopt, Vopt, _ = reference_model(p, {})
    L = Lopt + 0.1 * np.random.default_rng(1).standard_normal(Lopt.shape)
    gen = fdf_generator(p, L, Vopt)
    n, kr = p.n, p.ku
    ref = SS(p.A - Lopt @ p.C, np.hstack([np.zeros((n, kr)), p.Ed - Lopt @ p.Fd, p.Ef - Lopt @ p.Ff]), Vopt @ p.C,
             np.hstack([np.zeros((Vopt.shape[0], kr)), Vopt @ p.Fd, Vopt @ p.Ff]), None)
    for pv, d in zip(U.vertex_plants(p), U.deltas(p)):
        for tracking in (False, True):
            err = RefModelData(p, Lopt, Vopt, loop=loop_blocks(p, d, K), tracking=tracking).system(L, Vopt)
            full, sl = compose_generator(pv, K, gen)
            r = full.columns(list(range(sl["ref"].start, sl["f"].stop)))
            for z in (0.3j, 2.0j, 0.1 + 5j):
                assert np.allclose(_fr(err, z), _fr(ref, z) - _fr(r, z), atol=1e-9)


def test_open_loop_unstable_plant_names_the_controller_key():
    p, U, _ = random_closed_loop_plant(0, n=6, nv=5)
    open_loop = replace(p, meta={"uncertainty": U})
    why = get_method("refmodel-polytopic").applies(open_loop)
    assert "spec key controller" in why
    assert get_method("refmodel-polytopic").applies(p) is None  # the closed loop is stable at every vertex


def test_closed_loop_unstable_vertex_refused_in_seconds():
    """10 states, 11 vertices, one vertex loop unstable: refused by name before any LMI."""
    from fdi_cli.model.uncertainty import Polytopic

    p, U, _ = random_closed_loop_plant(3, n=10, nv=11)
    v = [dict(x) for x in U.vertices]
    v[4]["A"] = v[4]["A"] + 50 * np.eye(p.n)
    bad = replace(p, meta={**p.meta, "uncertainty": Polytopic(tuple(v))})
    t = time.monotonic()
    with pytest.raises(MethodNotApplicable, match="closed loop at vertex 4 of the polytope is unstable"):
        get_method("refmodel-polytopic").design(bad, {})
    assert time.monotonic() - t < 10
    with pytest.raises(MethodNotApplicable, match=r"vertex 4 .* \(spectral abscissa [0-9.]+\); the robust LMIs over "
                                                  r"the polytope \(Alg. 8.2, \(8.50\)\)"):
        get_method("hminus-hinf-polytopic").design(bad, {})  # its own LMI named, not only the reference-model one


def test_no_common_lyapunov_matrix_refused_in_seconds_with_the_margin():
    """10 states, 11 vertex loops that are stable but (rotated copies of a strongly non-normal loop) share no
    Lyapunov matrix: lyapunov: common is refused with the missing margin; an unstable point inside the hull is
    refused in either mode."""
    from fdi_cli.model.uncertainty import Polytopic

    p, U, Kgain = random_closed_loop_plant(4, n=10, nv=11)
    BKC = p.B @ Kgain @ p.C
    rng = np.random.default_rng(0)
    verts = []
    J = np.diag(-np.linspace(0.5, 1.5, p.n)) + np.diag(30.0 * np.ones(p.n - 1), 1)
    for _ in range(11):
        Q, _r = np.linalg.qr(rng.standard_normal((p.n, p.n)))
        v = {k: np.array(getattr(p, k)) for k in ("A", "B", "C", "D", "Ed", "Fd")}
        v["A"] = Q @ J @ Q.T - BKC  # closed loop Q J Qᵀ: stable, badly non-normal, differently oriented
        verts.append(v)
    bad = replace(p, A=verts[0]["A"], meta={**p.meta, "uncertainty": Polytopic(tuple(verts))})
    for lyap in ("common", "vertex"):
        t = time.monotonic()
        with pytest.raises((NumericsError, MethodNotApplicable), match="common stability margin|inside the polytope"):
            get_method("refmodel-polytopic").design(bad, {"lyapunov": lyap})
        assert time.monotonic() - t < 10


def test_stable_hull_without_common_lyapunov_matrix_refused_in_seconds():
    """10 states, 11 vertex loops whose whole hull is stable (every loop on the segment: spectral abscissa ≤ −0.5)
    but with no common Lyapunov matrix (a 2 × 2 pair A1, A2 with A1 A2 having a negative real eigenvalue, Shorten &
    Narendra 2003, Thm 3.1 for 2 × 2 pairs; checked here), plus 8 stable decoupled states, in rotated coordinates:
    lyapunov: common is refused by name with the missing margin (the deciding number) in ≤ 10 s of CPU time (the
    bisection of the margin LMI: 2.9 s CPU, 18 s wall on a machine shared by eight workers, so CPU time is asserted)."""
    from fdi_cli.model.uncertainty import Polytopic

    A1 = np.array([[-1.07, 2.53], [-0.72, -2.49]])
    A2 = np.array([[-0.4, 1.35], [-5.15, -0.75]])
    ev = np.linalg.eigvals(A1 @ A2)
    assert np.any((np.abs(ev.imag) < 1e-12) & (ev.real < 0))  # no common quadratic Lyapunov function
    segment = [t * A1 + (1 - t) * A2 for t in np.linspace(0, 1, 11)]
    assert max(np.max(np.linalg.eigvals(t * A1 + (1 - t) * A2).real) for t in np.linspace(0, 1, 1001)) < -0.5
    p, _, Kgain = random_closed_loop_plant(4, n=10, nv=11)
    Q, _r = np.linalg.qr(np.random.default_rng(1).standard_normal((p.n, p.n)))
    verts = []
    for As in segment:
        v = {k: np.array(getattr(p, k)) for k in ("A", "B", "C", "D", "Ed", "Fd")}
        Acl = np.block([[As, np.zeros((2, 8))], [np.zeros((8, 2)), np.diag(-np.linspace(1.0, 2.0, 8))]])
        v["A"] = Q @ Acl @ Q.T - p.B @ Kgain @ p.C  # the declared controller closes it to Q Acl Qᵀ
        verts.append(v)
    bad = replace(p, A=verts[5]["A"], meta={**p.meta, "uncertainty": Polytopic(tuple(verts))})
    assert bad.n == 10 and len(verts) == 11
    t = time.process_time()
    with pytest.raises(NumericsError, match=r"no common quadratic Lyapunov matrix .* common stability margin of "
                                            r"[0-9.]+"):
        get_method("refmodel-polytopic").design(bad, {"lyapunov": "common"})
    assert time.process_time() - t < 10


def test_hminus_refusal_without_common_lyapunov_matrix_names_its_own_lmis():
    """The same 10-state, 11-vertex loops without a common Lyapunov matrix: hminus-hinf-polytopic refuses in seconds
    with the missing margin and names its own common-P LMIs (Sec. 8.4.2), not the reference-model ones of Alg. 8.2."""
    from fdi_cli.model.uncertainty import Polytopic

    p, U, Kgain = random_closed_loop_plant(4, n=10, nv=11)
    BKC = p.B @ Kgain @ p.C
    rng = np.random.default_rng(0)
    J = np.diag(-np.linspace(0.5, 1.5, p.n)) + np.diag(30.0 * np.ones(p.n - 1), 1)
    verts = []
    for _ in range(11):
        Q, _r = np.linalg.qr(rng.standard_normal((p.n, p.n)))
        verts.append({**{k: np.array(getattr(p, k)) for k in ("A", "B", "C", "D", "Ed", "Fd")}, "A": Q @ J @ Q.T - BKC})
    bad = replace(p, A=verts[0]["A"], meta={**p.meta, "uncertainty": Polytopic(tuple(verts))})
    t = time.process_time()
    with pytest.raises(NumericsError, match=r"common stability margin of [0-9.]+\), so the robustness LMIs \(8.50\) "
                                            r"of Sec. 8.4.2") as exc:
        get_method("hminus-hinf-polytopic").design(bad, {})
    assert "Alg. 8.2" not in str(exc.value)
    assert time.process_time() - t < 10


def test_hminus_hinf_polytopic_applies_to_the_closed_loop():
    p, _, _ = random_closed_loop_plant(0, n=4, nv=3)
    assert get_method("hminus-hinf-polytopic").applies(p) is None


@pytest.mark.slow
def test_hminus_hinf_polytopic_on_the_closed_loop_keeps_its_promises():
    """Sec. 8.4.2 on the declared loop: the (w, d) → r gain of the exported generator composed independently
    (model.loop.compose_generator) with every vertex loop and 200 sampled closed loops is ≤ γ (1 + 1e-6), all
    stable; the certified vertex H− bound γ1 is ≤ the swept H− index of f → r at every vertex loop."""
    from fdi_cli.model.loop import compose_generator
    from fdi_cli.numerics.norms import hinf_norm, hminus_details
    from fdi_cli.numerics.stability import is_stable

    p, U, _ = random_closed_loop_plant(1, n=3, nv=3, size=1.0)
    gamma = 30.0
    res = get_method("hminus-hinf-polytopic").design(p, {"gamma": gamma})
    gen = res.generator.system
    K = p.meta["controller"]
    rng = np.random.default_rng(2)
    plants = list(U.vertex_plants(p)) + list(U.sample(p, 200, rng, include_vertices=False))
    for i, pv in enumerate(plants):
        full, sl = compose_generator(pv, K, gen)
        assert is_stable(np.linalg.eigvals(full.A), p.discrete), i
        wd = full.columns(list(range(sl["ref"].start, sl["d"].stop)))
        assert hinf_norm(wd) <= gamma * (1 + 1e-6), i
        if i < U.count:
            fr = full.columns(list(range(sl["f"].start, sl["f"].stop)))
            assert hminus_details(fr)["value"] >= res.checks["gamma1_hminus_vertex"] * (1 - 1e-6), i


def test_certificate_for_export_names_gamma_lemma_and_loop():
    from fdi_cli.design.robust.certificates import certificate

    p, _, K = random_closed_loop_plant(0, n=4, nv=3)
    c = certificate({"certified_gamma_dr": 1.5, "certified_gamma_dr_lemma": "extended BRL, parameter-dependent P "
                     "on 2 piece(s) of the polytope (constant uncertain parameters)", "gamma_ref": 0.3}, p)
    assert c["gamma_dr"] == 1.5 and c["covers"] == "constant uncertain parameters"
    assert c["loop"].startswith("closed") and c["uncertainty"] == "polytopic"
    assert certificate({}, p) is None
    assert c["gamma_dr_missing"] is None
    why = "robust H∞ bound, Lemma 8.1 + BRL: no solver returned an optimal, verified solution"
    miss = certificate({"certified_gamma_dr": None, "certified_gamma_dr_missing": why, "gamma_ref": 0.3}, p)
    assert miss["gamma_dr"] is None and miss["gamma_dr_missing"] == why  # the export says why γ is null
    assert static_feedback(K).D.shape == K.shape


@pytest.mark.slow
def test_closed_loop_design_certificate_bounds_sampled_plants():
    """refmodel-polytopic on the closed loop of an open-loop unstable plant: the certified d → r gain of the exported
    generator bounds the gain composed with every vertex loop and 200 sampled closed loops, all stable. One round of
    (L, V) at the piecewise certificates (vertex_rounds: 1; the default 5 took 28 s of CPU, or stopped at the 60 s
    time_limit under load, against 12 s): the certificate is re-derived for whatever (L, V) the rounds end at, so the
    promise does not depend on how far they get; the time budget is set out of reach so that the same rounds run
    under any load."""
    from fdi_cli.analysis.robust_generators import sampled_gains

    p, U, _ = random_closed_loop_plant(1, n=3, nv=3, size=1.0)
    res = get_method("refmodel-polytopic").design(p, {"vertex_rounds": 1, "time_limit": 3600})
    assert res.checks["lyapunov"] == "parameter-dependent (piecewise)"  # the piecewise round did run
    g = res.checks["certified_gamma_dr"]
    s = sampled_gains(p, U, res.generator.system, 200)
    assert s["stable"].all()
    assert s["max"] <= g * (1 + 1e-6)


@pytest.mark.slow
def test_closed_loop_n6_certificate_is_useful():
    """The closed-loop n = 6 case (18-state error system, 5 vertex loops): the full-P analysis, solved in the
    output-aware coordinates (numerics.lmi.brl_coordinates), certifies the nominal unified gain, so γ_ref is within
    a factor 2 of the unified design's worst vertex gain (measured 1.38 with the common P checked here, 1.12 after
    the default's vertex-dependent rounds; before: the block-diagonal LMI's 6.0, 714 times it) and the d → r
    certificate is within a factor 2 of the worst vertex d → r gain (measured 1.0037 against 2.4586, with the common P
    1.0037 against 1.0028; before: 52411).
    The design runs with lyapunov: common (the claim is the common-P analysis's; the vertex-dependent rounds, a third
    of the CPU, are checked on the n = 3 loop below and on the open-loop plants of test_design_ch8). Checked
    independently on every vertex loop and 200 × FDI_SLOW_BUDGET sampled closed loops (own composition of the
    exported generator), all stable."""
    import os

    from fdi_cli.analysis.robust_generators import sampled_gains

    p, U, _ = random_closed_loop_plant(0, n=6, nv=5)
    res = get_method("refmodel-polytopic").design(p, {"time_limit": 3600, "lyapunov": "common"})
    c = res.checks
    assert c["gamma_ref"] <= 2 * c["unified_worst_vertex_gain_ref"]
    s = sampled_gains(p, U, res.generator.system, max(U.count, int(200 * float(os.environ.get("FDI_SLOW_BUDGET", "1")))))
    assert s["stable"].all()
    assert s["max"] <= c["certified_gamma_dr"] * (1 + 1e-6) <= 2 * max(c["dr_vertex_gains"]) * (1 + 1e-6)

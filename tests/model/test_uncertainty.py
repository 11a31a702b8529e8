"""Model uncertainty objects (fdi_cli.model.uncertainty) and robust analysis (fdi_cli.analysis.robust*):
Ding 2008, Sec. 8.1, Lemmas 8.1–8.4. Conventions: a norm bound on ΔᵀΔ ≤ δ_Δ I (Remark 8.2, Ch. 9) is
normalised to Δ̄ᵀΔ̄ ≤ I by multiplying G, H, J by √δ_Δ, as in Remark 8.2 (correction: the Step 0 of Algs 9.1,
9.3 and 9.5 prints a division; Example 9.1 reproduces only with the multiplication); the variances of stochastic
uncertainty are σ_i² (Sec. 8.5, (8.54))."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from conftest import random_plant

from fdi_cli.errors import EXIT_SPEC, NumericsError, SpecError
from fdi_cli.model.uncertainty import (
    NormBounded,
    ParametricBox,
    Polytopic,
    from_spec,
    get_uncertainty,
    unstable_vertices,
)
from fdi_cli.numerics.statespace import SS


@pytest.fixture(scope="module")
def benchmarks():
    from fdi_cli.spec import load_spec

    return {n: load_spec(n) for n in ("three_tank", "dc_motor", "inverted_pendulum", "vehicle_lateral")}


# ---- building from the spec ---------------------------------------------------------------------------------------
def test_benchmarks_convert(benchmarks):
    kinds = {n: from_spec(s.uncertainty, s.plant) for n, s in benchmarks.items()}
    assert isinstance(kinds["three_tank"], ParametricBox) and kinds["three_tank"].to_polytopic(benchmarks["three_tank"].plant).count == 8
    assert isinstance(kinds["inverted_pendulum"], Polytopic) and kinds["inverted_pendulum"].count == 2
    assert "σ_max(Δ) ≤ 100" in kinds["dc_motor"].describe()
    veh = kinds["vehicle_lateral"]
    assert isinstance(veh, Polytopic) and veh.count == 2
    plant = benchmarks["vehicle_lateral"].plant
    d = veh.deltas(plant)
    assert all(np.allclose(d[1][k], 0) for k in d[1])  # vertex 2 is the nominal
    assert d[0]["A"][1, 0] == pytest.approx(26.97749 - 29.8597)
    assert np.allclose(d[0]["Ed"], 0)  # omitted matrices are nominal
    # mapping view for code written against the raw dict
    nb = kinds["dc_motor"]
    assert nb["kind"] == "norm_bounded" and nb.get("bound") == 100.0 and np.allclose(nb["E"], nb.E)
    p = replace(benchmarks["dc_motor"].plant, meta={"uncertainty": benchmarks["dc_motor"].uncertainty})
    assert isinstance(get_uncertainty(p), NormBounded)  # a raw dict on meta is converted


def _plant():
    return random_plant(np.random.default_rng(0), n=3, m=2, ku=1, kd=2, kf=2)


@pytest.mark.parametrize("spec, key", [
    ({"kind": "norm_bounded", "E": np.ones((2, 1)), "G": np.ones((1, 3)), "bound": 1.0}, "uncertainty.norm_bounded.E"),
    ({"kind": "norm_bounded", "E": np.ones((3, 1)), "G": np.ones((1, 3)), "bound": -1.0},
     "uncertainty.norm_bounded.bound"),
    ({"kind": "norm_bounded", "E": np.ones((3, 1)), "bound": 1.0}, "uncertainty.norm_bounded"),
    ({"kind": "norm_bounded", "E": np.ones((3, 1)), "G": np.zeros((1, 3)), "bound": 1.0}, "uncertainty.norm_bounded"),
    ({"kind": "norm_bounded", "E": np.ones((3, 1)), "G": np.ones((1, 3)), "H": np.ones((2, 1)), "bound": 1.0},
     "uncertainty.norm_bounded.H"),
    ({"kind": "polytopic", "vertices": [{"A": np.eye(3)}, {"A": np.eye(2)}]}, "uncertainty.polytopic.vertices[1].A"),
    ({"kind": "polytopic", "vertices": [{"A": np.eye(3)}]}, "uncertainty.polytopic.vertices"),
    ({"kind": "stochastic", "terms": [{"A": np.eye(3)}]}, "uncertainty.stochastic.terms[0].variance"),
    ({"kind": "stochastic", "terms": [{"A": np.eye(3), "variance": -1}]}, "uncertainty.stochastic.terms[0].variance"),
    ({"kind": "stochastic", "terms": [{"A": np.eye(3), "variance": 1, "std": 1}]}, "uncertainty.stochastic.terms[0]"),
    ({"kind": "parametric", "parameters": [{"lower": 1, "upper": 0, "A": np.eye(3)}]},
     "uncertainty.parametric.parameters[0].lower"),
    ({"kind": "bogus"}, "uncertainty.bogus"),
])
def test_inconsistent_declarations_raise_spec_error(spec, key):
    with pytest.raises(SpecError) as ei:
        from_spec(spec, _plant())
    assert ei.value.path == key and ei.value.exit_code == EXIT_SPEC


def test_bound_on_DtD_is_converted():
    U = from_spec({"kind": "norm_bounded", "E": np.ones((3, 1)), "G": np.ones((1, 3)), "bound": 4.0, "bound_on": "DtD"},
                  _plant())
    assert U.bound == pytest.approx(2.0) and np.allclose(U.Gs, 2.0 * U.G)  # multiply (Remark 8.2), never divide


# ---- sampling -------------------------------------------------------------------------------------------------------
def test_normbounded_sampling():
    p = _plant()
    rng = np.random.default_rng(1)
    U = NormBounded(rng.standard_normal((3, 2)), rng.standard_normal((2, 2)), rng.standard_normal((3, 3)),
                    rng.standard_normal((3, 1)), rng.standard_normal((3, 2)), 0.7)
    D = U.sample_deltas(200, rng)
    s = np.array([np.linalg.norm(x, 2) for x in D])
    assert np.all(s <= 0.7 * (1 + 1e-12)) and np.sum(np.isclose(s, 0.7)) >= 40 and s.min() < 0.5
    pv = U.perturbed(p, D[0])
    EF = np.vstack([U.E, U.F])
    M = EF @ D[0] @ np.hstack([U.G, U.H, U.J])
    assert np.allclose(pv.A - p.A, M[:3, :3]) and np.allclose(pv.D - p.D, M[3:, 3:4])
    assert np.allclose(pv.Fd - p.Fd, M[3:, 4:])
    assert len(U.sample(p, 10, rng)) == 10


def test_polytopic_and_parametric():
    p = _plant()
    rng = np.random.default_rng(2)
    box = ParametricBox(("a", "b"), (-1.0, 0.0), (1.0, 2.0),
                        tuple({"A": 0.01 * rng.standard_normal((3, 3)), "B": np.zeros((3, 1)), "C": np.zeros((2, 3)),
                               "D": np.zeros((2, 1)), "Ed": np.zeros((3, 2)), "Fd": np.zeros((2, 2))} for _ in range(2)))
    poly = box.to_polytopic(p)
    assert poly.count == 4
    samples = poly.sample(p, 50, rng)
    assert len(samples) == 50 and all(np.allclose(samples[i].A, poly.vertices[i]["A"]) for i in range(4))
    centre, st = box.to_stochastic(p)
    assert st.variances == pytest.approx((4 / 12, 4 / 12))
    assert np.allclose(centre.A, p.A + 1.0 * box.per_unit[1]["A"])
    assert poly.contains_nominal(box.at(p, (0.0, 1.0)))  # a box point is in the hull of the corners
    assert unstable_vertices(p, poly) == []


# ---- Lemma 8.4 ------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(6))
def test_ms_stability_kronecker_vs_lmi_vs_simulation(seed):
    from fdi_cli.analysis.robust import ms_operator, ms_stability

    rng = np.random.default_rng(seed)
    A = rng.standard_normal((3, 3))
    A *= 0.8 / max(abs(np.linalg.eigvals(A)))
    A1 = rng.standard_normal((3, 3)) * 0.3
    var = float(rng.uniform(0.1, 4.0))
    r = ms_stability(A, [A1], [var])
    assert r["consistent"]
    # the second moment M(k+1) = A M Aᵀ + σ² A1 M A1ᵀ grows or decays as ρ says
    M = np.eye(3)
    with np.errstate(over="ignore", invalid="ignore"):
        for _ in range(400):
            M = A @ M @ A.T + var * A1 @ M @ A1.T
    with np.errstate(over="ignore", invalid="ignore"):
        small = bool(np.linalg.norm(M) < 1e-3)
    assert small == r["stable"] or abs(r["rho"] - 1) < 0.02
    K = ms_operator(A, [A1], [var])
    assert np.allclose(K @ np.eye(3).ravel(), (A @ A.T + var * A1 @ A1.T).ravel())


# ---- Lemmas 8.1–8.3 -------------------------------------------------------------------------------------------------
def _sys(seed, discrete=False):
    p = random_plant(np.random.default_rng(seed), n=3, m=2, kd=2, feedthrough=True,
                     domain="discrete" if discrete else "continuous")
    return SS(p.A, p.Ed, p.C, p.Fd, p.ts if discrete else None)


@pytest.mark.parametrize("discrete", [False, True])
def test_robust_hinf_polytopic(discrete):
    from fdi_cli.analysis.robust_polytopic import robust_hinf_polytopic
    from fdi_cli.numerics.norms import hinf_norm

    s = _sys(3, discrete)
    r1 = robust_hinf_polytopic([s])
    assert r1["gamma_lmi"] == pytest.approx(hinf_norm(s), rel=1e-5)  # one vertex: the BRL is exact
    rng = np.random.default_rng(4)
    s2 = SS(s.A + 0.02 * rng.standard_normal((3, 3)), s.B, s.C, s.D, s.ts)
    r2 = robust_hinf_polytopic([s, s2])
    assert r2["gamma"] >= max(hinf_norm(s), hinf_norm(s2)) * (1 - 1e-7)
    for b in np.linspace(0, 1, 7):  # constant interior points are covered
        sb = SS(b * s.A + (1 - b) * s2.A, s.B, s.C, s.D, s.ts)
        assert hinf_norm(sb) <= r2["gamma"] * (1 + 1e-6)
    bad = SS(np.eye(3) * (1.5 if discrete else 0.5), s.B, s.C, s.D, s.ts)
    with pytest.raises(NumericsError, match="vertex 1 is unstable"):
        robust_hinf_polytopic([s, bad])


@pytest.mark.parametrize("discrete", [False, True])
def test_parameter_dependent_bounds_are_valid_and_tighter(discrete):
    """Extended BRL with vertex P_i (and its piecewise version) and the Ramos–Peres pairs: exact for one vertex, an
    upper bound of every sampled interior point, never below the vertex gains, and no worse than the common-P bound
    of Lemma 8.2 (the extended BRL up to the ε line search) on a polytope where the common P is conservative."""
    from fdi_cli.analysis.robust_polytopic import (
        combine_systems,
        robust_hinf_polytopic,
        robust_hinf_polytopic_pd,
        robust_hinf_polytopic_pq,
        robust_hinf_polytopic_split,
    )
    from fdi_cli.numerics.norms import hinf_norm

    s = _sys(3, discrete)
    assert robust_hinf_polytopic_pd([s])["gamma_lmi"] == pytest.approx(hinf_norm(s), rel=1e-4)
    assert robust_hinf_polytopic_pq([s])["gamma_lmi"] == pytest.approx(hinf_norm(s), rel=1e-4)
    rng = np.random.default_rng(7)
    r = (0.3 if discrete else 0.6) * np.max(np.abs(np.linalg.eigvals(s.A).real if not discrete else 1 - np.abs(
        np.linalg.eigvals(s.A))))
    verts = [SS(s.A + r * rng.standard_normal((3, 3)) / 3, s.B, s.C * (1 + 0.3 * rng.standard_normal(s.C.shape)),
                s.D, s.ts) for _ in range(3)]
    common = robust_hinf_polytopic(verts)["gamma"]
    pd = robust_hinf_polytopic_pd(verts)
    pq = robust_hinf_polytopic_pq(verts)
    split = robust_hinf_polytopic_split(verts, max_pieces=6)
    assert pd["vertex_gamma_lower"] * (1 - 1e-9) <= split["gamma"] <= pd["gamma"] * (1 + 1e-9)
    assert pd["gamma"] <= common * (1 + 1e-4)
    assert pq["vertex_gamma_lower"] * (1 - 1e-9) <= pq["gamma"] <= common * (1 + 1e-5)
    for w in rng.dirichlet(np.ones(3), 40):
        g = hinf_norm(combine_systems(verts, w))
        assert g <= split["gamma"] * (1 + 1e-6) and g <= pq["gamma"] * (1 + 1e-6)


def _non_normal(rng, n, discrete):
    """Stable A = S Λ S⁻¹ with badly conditioned eigenvectors (entries ~10–100 for eigenvalues of order 1)."""
    S = rng.standard_normal((n, n)) * 10.0 ** rng.uniform(0, 2, n)[None, :]
    lam = rng.uniform(-0.9, 0.9, n) if discrete else -rng.uniform(0.2, 3.0, n)
    return S @ np.diag(lam) @ np.linalg.inv(S)


@pytest.mark.parametrize("discrete", [False, True])
def test_lmi_coordinates_make_the_identity_a_lyapunov_matrix(discrete):
    """numerics.lmi.lmi_coordinates: |det T| = 1 and, for a stable centre, Ãᵀ + Ã ≺ 0 (DT ‖Ã‖₂ < 1) for
    Ã = T⁻¹ Ā T; an unstable centre keeps the diagonal balancing only."""
    from fdi_cli.numerics.lmi import lmi_coordinates

    rng = np.random.default_rng(11)
    for _ in range(25):
        n = int(rng.integers(2, 9))
        A = _non_normal(rng, n, discrete)
        A2 = A + 1e-3 * rng.standard_normal((n, n))
        T = lmi_coordinates([A, A2], discrete)
        assert abs(np.linalg.det(T)) == pytest.approx(1.0, rel=1e-9)
        At = np.linalg.solve(T, (A + A2) / 2 @ T)
        if discrete:
            assert np.linalg.norm(At, 2) < 1.0
        else:
            assert np.linalg.eigvalsh(At + At.T).max() < 0
    T = lmi_coordinates([np.array([[1.0, 100.0], [0.0, -2.0]])], discrete=False)
    assert np.count_nonzero(T - np.diag(np.diag(T))) == 0


def test_lmi_coordinates_keep_the_optimum_and_fix_non_normal_plants():
    """Lemma 8.2's optimum does not depend on the coordinates (random well-conditioned polytopes: both ways agree
    to 1e-5); on the non-normal seeded plant 513 (n = 6, 5 vertices) the common-P analysis of the reference-model
    error system at the nominal unified gain, where Clarabel stopped with a numerical error in the balanced
    coordinates, is solved and verified, and its γ bounds the exact H∞ norms of the error system at every vertex."""
    from conftest import random_polytopic_plant

    from fdi_cli.analysis.robust_polytopic import robust_hinf_polytopic
    from fdi_cli.design.common import reference_model
    from fdi_cli.design.robust.error_system import RefModelData, refmodel_context
    from fdi_cli.design.robust.refmodel_lmis import _analysis
    from fdi_cli.numerics.norms import hinf_norm

    for seed in range(4):
        verts = [_sys(20 + seed, False)]
        rng = np.random.default_rng(seed)
        verts.append(SS(verts[0].A + 0.05 * rng.standard_normal((3, 3)), verts[0].B, verts[0].C, verts[0].D))
        a = robust_hinf_polytopic(verts, scale_states=True)["gamma_lmi"]
        b = robust_hinf_polytopic(verts, scale_states=False)["gamma_lmi"]
        assert a == pytest.approx(b, rel=1e-5)
    plant, U = random_polytopic_plant(513, n=6, nv=5)
    Lopt, Vopt, _ = reference_model(plant, {})
    ctx, T = refmodel_context(plant, Lopt, Vopt, {}, vertex_deltas=U.deltas(plant))
    g, P = _analysis(ctx, ctx["ref"][0], Vopt)
    assert np.linalg.eigvalsh(P).min() > 0
    gains = [hinf_norm(RefModelData(plant, Lopt, Vopt, d).system(Lopt, Vopt)) for d in U.deltas(plant)]
    # measured: γ = 10.3668 against the worst vertex gain 10.3620 (the common P is nearly tight on this polytope)
    assert max(gains) <= g * (1 + 1e-6) and g <= 1.01 * max(gains)


def test_bisect_pieces_inherit_the_parent_certificate():
    """A half whose certification fails keeps its parent's bound (valid on every subset), so splitting never makes
    the bound worse; an uncertified whole polytope is split like a loose piece."""
    from fdi_cli.analysis.robust_polytopic import bisect_pieces

    X = np.eye(3)
    calls = []

    def certify(W, parent):
        calls.append(W)
        if len(calls) == 1:
            return {"gamma": 2.0, "lower": 1.0, "tag": "root"}
        if len(calls) == 2:
            raise NumericsError("solver failed")
        return {"gamma": 1.5, "lower": 1.0, "tag": "child"}

    pieces = bisect_pieces(certify, X, max_pieces=2)
    assert sorted(p["gamma"] for p in pieces) == [1.5, 2.0]
    inherited = [p for p in pieces if p.get("inherited")]
    assert len(inherited) == 1 and inherited[0]["tag"] == "root" and inherited[0]["W"].shape == (3, 3)
    assert not np.array_equal(inherited[0]["W"], np.eye(3))

    def never(W, parent):
        raise NumericsError("no certificate")

    assert all(p["gamma"] == np.inf for p in bisect_pieces(never, X, max_pieces=3))


def test_tighten_worst_solves_costly_certificates_only_where_they_decide_the_bound():
    """Deferred pieces are tightened worst first, until the worst is final; a tightening that fails or does not
    help keeps the piece's bound (unmarked); pieces below the final worst stay deferred (never solved), and so do all
    pieces left when the time budget (``stop``) is spent."""
    from fdi_cli.analysis.robust_polytopic import tighten_worst

    def run(tight, stop_after=None):
        calls = []

        def tighten(p):
            calls.append(p["W"])
            if tight[p["W"]] is None:
                raise NumericsError("solver failed")
            return {"gamma": tight[p["W"]], "tag": "tight"}

        pieces = [{"W": w, "gamma": g, "deferred": True} for w, g in enumerate((3.0, 2.5, 2.4, 1.0))]
        stop = None if stop_after is None else (lambda: len(calls) >= stop_after)
        return calls, {p["W"]: p for p in tighten_worst(pieces, tighten, stop)}

    calls, out = run({0: 2.0, 1: 1.5, 2: None})  # helps, helps, fails: piece 2 decides with its own bound
    assert calls == [0, 1, 2]
    assert out[0]["gamma"] == 2.0 and out[0]["tag"] == "tight" and not out[0].get("deferred")
    assert out[2]["gamma"] == 2.4 and "tag" not in out[2] and not out[2].get("deferred")
    assert out[3]["deferred"] and out[3]["gamma"] == 1.0
    calls, out = run({0: 2.0, 1: 2.6})  # piece 1 does not gain: it is kept (unmarked) and is the final worst
    assert calls == [0, 1] and out[1]["gamma"] == 2.5 and "tag" not in out[1] and out[2]["deferred"]
    calls, out = run({0: 2.0, 1: 1.5}, stop_after=1)  # a spent budget: the rest keep their deferred bounds
    assert calls == [0] and out[0]["gamma"] == 2.0 and out[1]["deferred"] and out[1]["gamma"] == 2.5


def test_piece_certificate_skips_large_vertex_dependent_lmis(monkeypatch):
    """Above PD_MAX_UNKNOWNS the extended BRL is not solved (no slack G in the result): the Ramos–Peres pairs are
    tried instead up to PQ_MAX_UNKNOWNS (never worse than the common P), and above both only the common P is."""
    import fdi_cli.analysis.robust_polytopic as robust

    s = _sys(3, False)
    rng = np.random.default_rng(7)
    verts = [SS(s.A + 0.3 * rng.standard_normal((3, 3)), s.B, s.C, s.D) for _ in range(3)]
    assert robust.pd_unknowns(3, 3) == 3 * 6 + 9
    common = robust.robust_hinf_polytopic(verts)["gamma_lmi"]
    monkeypatch.setattr(robust, "PD_MAX_UNKNOWNS", robust.pd_unknowns(3, 3) - 1)
    r = robust.piece_certificate(verts)
    assert "G" not in r and r["gamma_lmi"] <= common * (1 + 1e-6)
    monkeypatch.setattr(robust, "PQ_MAX_UNKNOWNS", 3 * 6 - 1)
    r = robust.piece_certificate(verts)
    assert "P" in r and "G" not in r and "P_vertices" not in r


@pytest.mark.parametrize("discrete", [False, True])
def test_robust_hinf_normbounded_vs_sampling_and_ch9(discrete):
    from fdi_cli.analysis.robust import robust_hinf_normbounded
    from fdi_cli.evaluation.norm.lft import LFT
    from fdi_cli.evaluation.norm.lmi_gains import l2_gain_lmi
    from fdi_cli.numerics.norms import hinf_norm

    s = _sys(5, discrete)
    rng = np.random.default_rng(6)
    Bp, Cz = 0.2 * rng.standard_normal((3, 1)), 0.2 * rng.standard_normal((1, 3))
    Dp, Dzw = 0.1 * rng.standard_normal((2, 1)), 0.1 * rng.standard_normal((1, 2))
    r = robust_hinf_normbounded(s, Bp, Dp, Cz, Dzw)
    other = l2_gain_lmi(LFT(s.A, s.B, Bp, s.C, s.D, Dp, Cz, Dzw, s.ts))["gamma"]
    assert r["gamma"] == pytest.approx(other, rel=1e-4)  # same Lemma 8.1 + BRL certificate as Ch. 9's
    for delta in (-1.0, -0.5, 0.5, 1.0):
        sd = SS(s.A + delta * Bp @ Cz, s.B + delta * Bp @ Dzw, s.C + delta * Dp @ Cz, s.D + delta * Dp @ Dzw, s.ts)
        assert hinf_norm(sd) <= r["gamma"] * (1 + 1e-6)


def test_robust_hminus_vertex_heuristic():
    from fdi_cli.analysis.robust import robust_hminus_polytopic

    s = _sys(7)
    s = SS(s.A, s.B, s.C, s.D + 2 * np.eye(2), None)  # F full column rank
    s2 = SS(s.A * 1.05, s.B, s.C, s.D, None)
    r = robust_hminus_polytopic([s, s2], interior_samples=5)
    assert 0 < r["gamma"] <= min(r["vertex_hminus"]) * (1 + 1e-5)
    assert "heuristic" in r["heuristic"] or "vertex" in r["heuristic"]
    with pytest.raises(NumericsError, match="full column rank"):
        robust_hminus_polytopic([SS(s.A, s.B, s.C, np.zeros((2, 2)))])

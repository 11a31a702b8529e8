"""Lemma 8.2 (fdi_cli.analysis.robust_polytopic.robust_hinf_polytopic) on the reference-model error system of
bench/lmi_uncertain.py at n = 8 with 32 vertices: nearly unobservable (the minimal BRL solution spans 2e-11 … 0.7)
and its estimation error exactly unobservable at the unified gain, where the interior-point method stopped without
convergence (InsufficientProgress) in the coordinates of brl_coordinates rescaled to |det T| = 1."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_polytopic_plant

from fdi_cli.analysis.robust_polytopic import robust_hinf_polytopic
from fdi_cli.numerics.norms import hinf_norm

#: relative tolerance of the independent check: λ_max(BRL) ≤ BRL_RTOL · ‖BRL‖₂ at every vertex
BRL_RTOL = 1e-7


def _error_systems(n: int = 8, nv: int = 32):
    """The vertex error systems of the bench's part 1 at (n, nv) (seed 100 + n + nv), at the unified gain."""
    from fdi_cli.design.common import reference_model
    from fdi_cli.design.robust.error_system import refmodel_context

    plant, U = random_polytopic_plant(100 + n + nv, n=n, nv=nv)
    Lopt, Vopt, _ = reference_model(plant, {})
    ctx, _ = refmodel_context(plant, Lopt, Vopt, {"solver": "IPM"}, vertex_deltas=U.deltas(plant))
    return [dd.system(*ctx["ref"]) for dd in ctx["data"]]


def _brl_margin(s, P, gamma) -> float:
    """λ_max / ‖M‖₂ of the CT BRL matrix of (8.6) at (P, γ), recomputed with numpy in the original coordinates."""
    M = np.block([[s.A.T @ P + P @ s.A, P @ s.B, s.C.T],
                  [s.B.T @ P, -gamma * np.eye(s.B.shape[1]), s.D.T],
                  [s.C, s.D, -gamma * np.eye(s.C.shape[0])]])
    return float(np.linalg.eigvalsh((M + M.T) / 2)[-1] / np.linalg.norm(M, 2))


def _assert_certificate(systems, r):
    P = (r["P"] + r["P"].T) / 2
    assert np.linalg.eigvalsh(P)[0] > 0
    assert max(_brl_margin(s, P, r["gamma_lmi"]) for s in systems) <= BRL_RTOL
    assert r["gamma_lmi"] >= max(hinf_norm(s) for s in systems) * (1 - 1e-6)  # a bound: never below a vertex gain


def test_the_bench_error_system_brl_is_the_hinf_norm():
    """One vertex (the building block of the design bench): the IPM's γ is the H∞ norm (Hamiltonian bisection)
    within 1e-6 (relative), and (P, γ) satisfies the BRL, checked independently."""
    systems = _error_systems()
    for s in (systems[0], systems[31]):
        r = robust_hinf_polytopic([s], solvers=("IPM",))
        assert r["gamma_lmi"] == pytest.approx(hinf_norm(s), rel=1e-6)
        _assert_certificate([s], r)


@pytest.mark.slow
def test_the_bench_32_vertex_analysis_certifies():
    """All 32 vertices (bench part 1, the analysis row that failed): a common P certified by the IPM alone, the BRL
    of every vertex checked independently to BRL_RTOL; γ is far above the vertex gains (about 455 against 30: a
    common P over 32 vertices is conservative), not a claim of tightness."""
    systems = _error_systems()
    r = robust_hinf_polytopic(systems, solvers=("IPM",))
    _assert_certificate(systems, r)
    assert r["gamma_lmi"] < 500

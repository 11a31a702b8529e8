"""The time budget of the reference-model refinement (fdi_cli.design.robust.refinement, budget): checked before every
solve, the block-diagonal certificate kept when the analysis fails, a closed-loop design checked independently."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_closed_loop_plant

import fdi_cli.design.robust.refinement as R
from fdi_cli.design.registry import get_method
from fdi_cli.errors import NumericsError


def _counting(monkeypatch, names):
    calls = {n: 0 for n in names}
    for n in names:
        f = getattr(R, n)

        def wrapped(*a, _f=f, _n=n, **k):
            calls[_n] += 1
            return _f(*a, **k)

        monkeypatch.setattr(R, n, wrapped)
    return calls


def _independent_check(p, U, res):
    """The certified d → r gain bounds the gain of the exported generator composed (model.loop) with every vertex
    loop and 200 sampled closed loops, all stable."""
    from fdi_cli.analysis.robust_generators import sampled_gains

    g = res.checks["certified_gamma_dr"]
    assert g is not None and np.isfinite(g)
    s = sampled_gains(p, U, res.generator.system, 200)
    assert s["stable"].all()
    assert s["max"] <= g * (1 + 1e-6)


def test_spent_budget_begins_no_further_solve(monkeypatch):
    """time_limit spent after the block-diagonal LMI: no analysis, no fixed-P synthesis, no piecewise round is
    begun; the block-diagonal certificate is returned and the budget reported."""
    p, U, _ = random_closed_loop_plant(1, n=3, nv=3, size=1.0)
    calls = _counting(monkeypatch, ["_synth_blockdiag", "_analysis", "_synth_fixed", "_refine_vertex"])
    res = get_method("refmodel-polytopic").design(p, {"time_limit": 1e-6})
    assert calls == {"_synth_blockdiag": 1, "_analysis": 0, "_synth_fixed": 0, "_refine_vertex": 0}
    assert res.checks["time_limit_reached"] is True
    assert res.checks["gamma_ref"] == pytest.approx(res.checks["gamma_blockdiag_lmi"])
    assert any("time budget" in w for w in res.warnings)
    _independent_check(p, U, res)


def test_failed_analysis_keeps_the_block_diagonal_certificate(monkeypatch):
    """Every full-P analysis fails (numerically): the verified block-diagonal γ certifies the design (before, the
    start was dropped as uncertified)."""
    def fail(*a, **k):
        raise NumericsError("solver failed")

    monkeypatch.setattr(R, "_analysis", fail)
    p, U, _ = random_closed_loop_plant(1, n=3, nv=3, size=1.0)
    res = get_method("refmodel-polytopic").design(p, {"lyapunov": "common"})
    g0 = res.checks["gamma_blockdiag_lmi"]
    assert np.isfinite(g0) and res.checks["gamma_ref"] <= g0 * (1 + 1e-9)
    assert res.checks["selected_start"] == "LMI"
    _independent_check(p, U, res)


def test_budget_spent_before_any_certificate_is_refused_by_name(monkeypatch):
    def fail(*a, **k):
        raise NumericsError("solver failed")

    monkeypatch.setattr(R, "_synth_blockdiag", fail)
    monkeypatch.setattr(R, "_analysis", fail)
    p, _, _ = random_closed_loop_plant(1, n=3, nv=3, size=1.0)
    with pytest.raises(NumericsError, match="time_limit"):
        get_method("refmodel-polytopic").design(p, {"time_limit": 1e-6})


def test_ramos_peres_pairs_skipped_when_the_ipm_declines_them():
    from fdi_cli.analysis.robust_polytopic import _pq_affordable
    from fdi_cli.numerics.statespace import SS

    big = [SS(-np.eye(18), np.ones((18, 7)), np.ones((2, 18)), np.zeros((2, 7)))] * 5
    small = [SS(-np.eye(4), np.ones((4, 2)), np.ones((1, 4)), np.zeros((1, 2)))] * 3
    assert not _pq_affordable(big, ("IPM", "CLARABEL"))
    assert _pq_affordable(big, ("CLARABEL",))  # an explicit sparse solver is the user's choice
    assert _pq_affordable(small, ("IPM",))


def test_design_ends_within_its_time_limit_plus_the_stated_slack():
    """time_limit T covers the whole design; a solve whose last measured duration (a kind not yet measured: the
    costliest so far) would not end before the deadline (less one analysis, kept for the d → r certificate) is not
    begun, nor a piece of the d → r certificate's parameter-dependent split. Stated slack: the solve under way at
    the deadline (at most the longest solve recorded), the d → r certification (its common-P LMI and the split
    pieces begun in time: checks["certification_seconds"]) and 1 s of post-processing."""
    import time

    p, U, _ = random_closed_loop_plant(1, n=3, nv=3, size=1.0)
    T = 3.0
    t0 = time.monotonic()
    res = get_method("refmodel-polytopic").design(p, {"time_limit": T})
    elapsed = time.monotonic() - t0
    times, cert = res.checks["solve_times"], res.checks["certification_seconds"]
    assert times and all(k in ("block-diagonal LMI", "analysis", "fixed-P synthesis", "piece analysis",
                                "piecewise synthesis") for k, _ in times)
    assert elapsed <= T + max(dt for _, dt in times) + cert + 1.0
    _independent_check(p, U, res)


def test_whole_polytope_piece_reuses_the_full_p_analysis_only_on_equal_systems(monkeypatch):
    """The first piece of the parameter-dependent rounds (the whole polytope at the (L, V) of the common-P rounds) is
    the full-P analysis already solved on those vertex systems: Lemma 8.2 is not solved again for it, and a
    different system set is solved afresh."""
    import fdi_cli.analysis.robust_polytopic as RP
    from fdi_cli.design.common import reference_model
    from fdi_cli.design.robust.error_system import refmodel_context
    from fdi_cli.design.robust.refmodel_lmis import _analysis, _analysis_piece, _piece_data, _solved_common_p

    p, U, _ = random_closed_loop_plant(1, n=3, nv=3, size=1.0)
    Lopt, Vopt, _ = reference_model(p, {})
    ctx, _T = refmodel_context(p, Lopt, Vopt, {}, U.deltas(p), None, None)
    L, V = ctx["ref"]
    g, _P = _analysis(ctx, L, V)
    calls = []
    orig = RP.robust_hinf_polytopic
    monkeypatch.setattr(RP, "robust_hinf_polytopic", lambda *a, **k: calls.append(1) or orig(*a, **k))
    whole = _analysis_piece(ctx, L, V, _piece_data(ctx, np.eye(U.count)))
    assert calls == [] and whole["gamma"] <= g * (1 + 1e-12)  # the same LMI not solved again (a refinement may lower γ)
    half = _piece_data(ctx, np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0.5, 0.5]]))
    ts = p.ts if p.discrete else None
    assert _solved_common_p(ctx, [dd.system(L, V, ts) for dd in half]) is None
    _analysis_piece(ctx, L, V, half)
    assert calls == [1]

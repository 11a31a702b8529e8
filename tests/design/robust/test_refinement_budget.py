"""The budget of the reference-model refinement (fdi_cli.design.robust.refinement, budget): a work budget of LMI solves
(deterministic) and the wall-clock safety cap time_limit, checked before every solve and inside it, the block-diagonal certificate kept when the analysis fails, a closed-loop design checked independently."""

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
    """time_limit spent before the first LMI: the block-diagonal LMI is cut before its first iteration (the cap holds
    inside solves), no analysis, no fixed-P synthesis, no piecewise round is begun, and the design is refused by name
    (TimeLimitError, exit 3: the cap, the LMI it cut with its size, what would help). The cap spent after the
    block-diagonal LMI keeps its certificate: tests/design/robust/test_time_cap.py."""
    from fdi_cli.errors import TimeLimitError

    p, U, _ = random_closed_loop_plant(1, n=3, nv=3, size=1.0)
    calls = _counting(monkeypatch, ["_synth_blockdiag", "_analysis", "_synth_fixed", "_refine_vertex"])
    with pytest.raises(TimeLimitError) as exc:
        get_method("refmodel-polytopic").design(p, {"time_limit": 1e-6})
    assert calls == {"_synth_blockdiag": 1, "_analysis": 0, "_synth_fixed": 0, "_refine_vertex": 0}
    msg = str(exc.value)
    assert "time_limit = 1e-06 s" in msg and "It cut the block-diagonal LMI: Alg. 8.2" in msg
    assert "rows in" in msg and "unknowns" in msg and "multi-model route" in msg and exc.value.exit_code == 3


def test_failed_analysis_keeps_the_block_diagonal_certificate(monkeypatch):
    """Every full-P analysis fails (numerically): the verified block-diagonal γ certifies the design (before, the
    start was dropped as uncertified). Our interior-point method only: the promise does not depend on the solver (the
    default cascade spent 8 s of SCS on the d → r certificate's common-P analysis here before Lemma 8.2's LMI left the
    first-order solvers out)."""
    def fail(*a, **k):
        raise NumericsError("solver failed")

    monkeypatch.setattr(R, "_analysis", fail)
    p, U, _ = random_closed_loop_plant(1, n=3, nv=3, size=1.0)
    res = get_method("refmodel-polytopic").design(p, {"lyapunov": "common", "solver": "IPM"})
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


def test_same_design_on_an_idle_and_on_a_loaded_machine(monkeypatch):
    """The refinement's budget is work-based (solve_budget LMI solves): with time.monotonic running 20 times faster
    than real time (a loaded machine: every solve takes 20 times the wall seconds) the design ends with the
    same (L, V) and γ_ref, bit for bit, as long as the wall-clock safety cap time_limit is not reached; when the
    cap is spent before any LMI could end, the design is refused by name."""
    import time

    p, U, _ = random_closed_loop_plant(1, n=3, nv=3, size=1.0)
    idle = get_method("refmodel-polytopic").design(p, {"solve_budget": 6})
    real, t0 = time.monotonic, time.monotonic()
    monkeypatch.setattr(time, "monotonic", lambda: t0 + 20 * (real() - t0))
    loaded = get_method("refmodel-polytopic").design(p, {"solve_budget": 6, "time_limit": 1e4})
    assert idle.checks["refinement_solves"] == loaded.checks["refinement_solves"] <= 6
    assert not idle.checks["time_limit_reached"] and not loaded.checks["time_limit_reached"]
    assert loaded.checks["gamma_ref"] == idle.checks["gamma_ref"]
    assert np.array_equal(loaded.generator.matrices["L"], idle.generator.matrices["L"])
    with pytest.raises(NumericsError, match=r"wall-clock safety cap \(time_limit = 0.001 s\)"):
        get_method("refmodel-polytopic").design(p, {"solve_budget": 6, "time_limit": 1e-3})
    _independent_check(p, U, idle)


def test_work_budget_bounds_the_refinement_solves(monkeypatch):
    """solve_budget = k: at most k LMI solves after the block-diagonal LMI, reported in the checks."""
    calls = _counting(monkeypatch, ["_synth_blockdiag", "_analysis", "_synth_fixed"])
    p, U, _ = random_closed_loop_plant(1, n=3, nv=3, size=1.0)
    res = get_method("refmodel-polytopic").design(p, {"solve_budget": 2, "lyapunov": "common"})
    assert calls["_analysis"] + calls["_synth_fixed"] <= 2 and res.checks["refinement_solves"] <= 2
    assert res.checks["solve_budget_reached"] is True and not res.checks["time_limit_reached"]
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


def test_refinement_rounds_are_reported_on_the_progress_stream_only():
    """One line per round, with the work budget, when the command line switched progress on (a terminal without
    --json); nothing otherwise (library use, pipes, --json)."""
    import io

    from fdi_cli import progress as stream
    from fdi_cli.design.robust.budget import progress
    from fdi_cli.numerics.deadline import Deadline

    ctx = {"deadline": Deadline.after(30.0), "solves": 3, "solve_budget": 12}
    out = io.StringIO()
    progress(ctx, "polytope: common-P round", 0.125)
    stream.enable(out)
    try:
        progress(ctx, "polytope: common-P round", 0.125)
    finally:
        stream.disable()
    progress(ctx, "polytope: common-P round", 0.125)
    lines = out.getvalue().splitlines()
    assert len(lines) == 1 and "refinement: polytope: common-P round: γ = 0.125 (solve 3 of 12, " in lines[0]


@pytest.mark.parametrize("nv", [8, 32])
def test_beyond_the_interior_point_method_refused_by_size_before_any_lmi(monkeypatch, nv):
    """n = 16 with 8 and 32 vertices (bench/lmi_uncertain.py --design; Clarabel took minutes there): with solver auto
    neither the Alg. 8.2 LMI nor the full-P analysis fits the interior-point method, so the design is refused before
    any LMI solve (every solver entry point raises here), naming both LMIs' rows, blocks and unknowns (recomputed
    here from the plant's dimensions) and what would help."""
    from conftest import random_polytopic_plant

    import fdi_cli.numerics.lmi as lmi
    import fdi_cli.numerics.sdp as sdp

    def no_solve(*a, **k):
        raise AssertionError("an LMI solve was begun")

    monkeypatch.setattr(lmi, "_direct_solve", no_solve)
    monkeypatch.setattr(sdp, "solve_blocks", no_solve)
    p, _ = random_polytopic_plant(116 + nv, n=16, nv=nv)
    n, k, m = p.n, p.ku + p.kd + p.kf, p.m
    no = 3 * n  # error-system states [x_ref; x; e]
    rows = no + k + m  # one BRL block per vertex (V has m rows)
    unknowns = {"block-diagonal": 2 * n * (2 * n + 1) // 2 + n * (n + 1) // 2 + n * m + m * m + 2,
                "analysis": no * (no + 1) // 2 + 2}
    with pytest.raises(NumericsError) as exc:
        get_method("refmodel-polytopic").design(p, {})
    msg = str(exc.value)
    assert "refused by size before any LMI" in msg
    assert f"an LMI of {nv * rows + 3 * n} rows in {nv + 2} blocks (largest {rows}) with {unknowns['block-diagonal']} " \
           "unknowns" in msg
    assert f"an LMI of {nv * rows + no} rows in {nv + 1} blocks (largest {rows}) with {unknowns['analysis']} " \
           "unknowns" in msg
    assert "at most 2 vertices fit" in msg and "solver: CLARABEL" in msg

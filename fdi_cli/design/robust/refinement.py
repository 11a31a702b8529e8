"""The analysis/synthesis refinement of the reference-model designs (Ding 2008, Alg. 8.1 / Alg. 8.2 followed by
rounds at fixed Lyapunov certificates, common P then piecewise parameter-dependent)."""

from __future__ import annotations

import math

import numpy as np

from fdi_cli.design.robust.budget import TIME_LIMIT, expired, progress, round_stalled, timed
from fdi_cli.design.robust.error_system import refmodel_context
from fdi_cli.design.robust.refmodel_lmis import (
    _analysis,
    _analysis_piece,
    _piece_data,
    _synth_blockdiag,
    _synth_fixed,
    blockdiag_size,
)
from fdi_cli.errors import NumericsError, TimeLimitError

#: default ``refine`` (common-P rounds) and ``vertex_rounds`` (rounds at the piecewise certificates): at most this many
#: analysis/synthesis rounds; a round that lowers the certified γ by less than the refine_rtol tolerance (relative) ends them.
#: Measured on six seeded random polytopic plants (n = 2–8; ratio γ_ref / unified worst-vertex gain): 2 + 5 rounds
#: sum to 4.283, 2 + 2 to 4.372, 5 + 5 to 4.320 (5 common rounds can lead the vertex rounds to a worse local optimum:
#: 0.647 against 0.565 on one plant); 10 rounds gained < 0.5 % more
REFINE_ROUNDS = 2
VERTEX_ROUNDS = 5
#: default ``pieces``: at most this many sub-polytopes of the piecewise certificates (7 piece analyses for 4 pieces;
#: 8 pieces took 15 and left the work budget no round of (L, V) at them on the closed-loop multi-model test)
PIECES = 4


def _refmodel_sdp(plant, Lopt, Vopt, opts, vertex_deltas=None, nb=None, deadline=None, common=True):
    """Alg. 8.2 (``vertex_deltas``, CT/DT) or Alg. 8.1 / Remark 8.4 (``nb``: NormBounded), solved in
    scaled coordinates, followed by ``refine`` rounds of analysis/synthesis (full P at fixed (L, V),
    then (L, V) at fixed P — each step keeps the previous point feasible, so the certified γ never
    increases; the nominal unified gain is a second starting point), and, for polytopes with
    ``lyapunov: vertex``, the parameter-dependent rounds of :func:`_refine_vertex`. Returns (L, V, γ, info)
    in the original coordinates; γ is the (common or piecewise vertex-dependent) certificate of the
    returned (L, V). ``common=False`` (the vertex loops have no common Lyapunov matrix, so every common-P LMI is
    infeasible): straight to the parameter-dependent rounds from the nominal unified gain.

    The time budget (``time_limit``) is checked before every solve: once it is spent and a certified design
    exists, no further LMI is begun; when it is spent before any certificate, the design is refused by name."""
    ctx, T = refmodel_context(plant, Lopt, Vopt, opts, vertex_deltas, nb, deadline)
    Lo = ctx["ref"][0]
    rounds = int(opts.get("refine", REFINE_ROUNDS))
    history, starts = [], []
    book = f"Alg. 8.{2 if vertex_deltas is not None else 1} block-diagonal P"
    g0, info = None, {"blockdiag_error": "skipped: no common Lyapunov matrix of the vertex loops", "solver": None,
                      "status": None, "lmi_margins": {}}
    if common:
        try:
            L0, V0, g0, info = timed(ctx, "block-diagonal LMI", _synth_blockdiag, ctx)
            history.append((book, g0))
            progress(ctx, "block-diagonal LMI", g0)
            starts.append((L0, V0, "LMI", g0))
        except NumericsError as exc:
            # typically the infimum is approached with P33 → 0 (‖L‖ → ∞) and the solver stops inaccurate;
            # the refinement from the nominal unified gain still yields a certified design
            if rounds == 0:
                raise
            info = {"blockdiag_error": str(exc), "solver": None, "status": None, "lmi_margins": {}}
            history.append((f"{book}: failed", float("nan")))
        if ctx["Vfix"] is None or np.allclose(ctx["Vfix"], Vopt):
            if opts.get("L_bound") is None or np.linalg.norm(Lopt, 2) <= float(opts["L_bound"]):
                starts.append((Lo, Vopt, "unified", None))
        finals = []
        if _beyond_the_ipm(ctx):  # a sparse solver would take minutes per analysis: the starts keep their own γ
            starts = [st for st in starts if st[3] is not None]
        # the start with the lowest worst vertex gain first (a lower bound of every certificate of it): a start
        # whose lower bound is not below a certified γ cannot win and is not analysed (the book's block-diagonal
        # LMI returns ‖L‖ ~ 1e7 on the closed-loop test plants, γ 6.0 against the unified gain's 0.0084)
        for low, (L, V, label, cert) in sorted(((_vertex_lower(ctx, *s[:2]), s) for s in starts), key=lambda c: c[0]):
            best = min((f[2] for f in finals), default=math.inf)
            some = math.isfinite(best) or any(s[3] is not None for s in starts)  # a certificate exists
            if (some and expired(ctx, "analysis")) or low >= best:
                if cert is not None:  # its own verified certificate, not refined
                    finals.append((L, V, cert, label))
                continue
            finals.append(_common_rounds(ctx, L, V, label, cert, rounds, history))
        ranked = sorted(finals, key=lambda c: c[2])
    else:
        ranked = [(Lo, Vopt, math.inf, "unified")]
    best = ranked[0] if ranked else None
    if best is not None and nb is None and opts.get("lyapunov", "vertex") == "vertex" and not _beyond_the_ipm(ctx):
        for cand in ranked:  # the best common-P design; the other starts only while none is certified
            if expired(ctx, "piece analysis", reserve=math.isfinite(cand[2])):
                break
            r = _refine_vertex(ctx, *cand, int(opts.get("vertex_rounds", VERTEX_ROUNDS)), history,
                               int(opts.get("pieces", PIECES)))
            if r is not None and r[2] < best[2]:
                best = r
            if math.isfinite(best[2]):
                break
    if best is None or not math.isfinite(best[2]):
        raise (TimeLimitError if ctx["expired"] else NumericsError)(_uncertified(ctx, opts, Lopt, nb))
    L, V, gamma, label = best
    info.update({"gamma_blockdiag_lmi": g0, "refinement": [(h, float(v)) for h, v in history],
                 "selected_start": label, "state_coordinates_cond": float(np.linalg.cond(T)),
                 "time_limit_reached": ctx["expired"], "solve_budget_reached": ctx["budget_spent"],
                 "refinement_solves": ctx["solves"], "solve_times": ctx["solve_times"],
                 "lyapunov": "parameter-dependent (piecewise)" if label.endswith(VERTEX_TAG) else "common P"})
    return T @ L, V, gamma, info


def _beyond_the_ipm(ctx) -> bool:
    """Whether the full-P analysis LMI (P of the error system's order, one BRL block per vertex) is beyond the
    interior-point method's size (:func:`fdi_cli.numerics.sdp.too_large`) while the solver is ``auto``: Clarabel
    then takes minutes per analysis (n = 12 closed loop, 11 vertices: 667 unknowns, 11 blocks of 46 rows), so the
    refinement is skipped and its starts keep their own certificates (none: refused by name with the size)."""
    from fdi_cli.numerics.lmi import IPM
    from fdi_cli.numerics.sdp import too_large

    if ctx["nb"] is not None or tuple(ctx["solvers"])[:1] != (IPM,):
        return False
    ctx["beyond_ipm"] = too_large(*_analysis_size(ctx))
    return ctx["beyond_ipm"]


def _analysis_size(ctx, vertices: int | None = None) -> tuple[int, list[int]]:
    """(unknowns, PSD block sizes) of the full-P analysis LMI (Lemma 8.2 on the error system) over ``vertices``
    vertices (default: all of the context)."""
    dd, ps = ctx["data"][0], ctx["plant"]
    no = dd.order
    rows = no * (2 if ps.discrete else 1) + dd.k + ctx["kr"]
    return no * (no + 1) // 2 + 2, [no] + [rows] * (len(ctx["data"]) if vertices is None else vertices)


def size_refusal_of(plant, Lopt, Vopt, opts, vertex_deltas) -> str | None:
    """Why a polytopic reference-model design (Alg. 8.2 and its refinement) is refused by size before any LMI, or
    None: while the solver is ``auto`` (or IPM) and neither the book's block-diagonal LMI nor the full-P analysis LMI
    is within the interior-point method's size (:func:`fdi_cli.numerics.sdp.too_large`; the sparse solvers take
    minutes per solve there), both LMIs with their rows, blocks and unknowns and what would help (the largest vertex
    count that fits, a smaller model, a sparse solver by name). Costs the LMI context only (no solve).

    Parameters
    ----------
    plant, Lopt, Vopt, opts, vertex_deltas
        As for :func:`_refmodel_sdp`.

    Returns
    -------
    str or None
        The refusal message.
    """
    from fdi_cli.numerics.sdp import dense_entries, size_refusal, too_large

    ctx, _ = refmodel_context(plant, Lopt, Vopt, opts, vertex_deltas)
    if not (_beyond_the_ipm(ctx) and too_large(*blockdiag_size(ctx))):
        return None
    k, no = len(ctx["data"]), ctx["data"][0].order
    fits = next((j for j in range(k, 0, -1) if not too_large(*_analysis_size(ctx, j))), 0)  # vertices that fit
    lmis = "; ".join(f"{name}: {size_refusal(u, s, dense_entries(u, s)).removeprefix('TooLarge: ')}"
                     for name, (u, s) in (("Alg. 8.2 block-diagonal LMI", blockdiag_size(ctx)),
                                          ("full-P analysis LMI (Lemma 8.2)", _analysis_size(ctx))))
    helps = (f"at most {fits} vertices fit at this order" if fits >= 1 else
             f"no vertex count fits at this order ({no} error-system states)")
    return (f"reference-model design refused by size before any LMI ({k} vertices, {plant.n} states): {lmis}. "
            f"What would help: {helps}, a model with fewer states, the multi-model route (the nominal design with a "
            "threshold over the models), or solver: CLARABEL, which takes these LMIs at minutes per solve")


def _vertex_lower(ctx, L, V) -> float:
    """The worst vertex gain ‖r_ref − r‖∞ of (L, V): a lower bound of every certificate over the polytope."""
    from fdi_cli.numerics.norms import hinf_norm

    ps = ctx["plant"]
    return max(hinf_norm(dd.system(L, V, ps.ts if ps.discrete else None)) for dd in ctx["data"])


def _uncertified(ctx, opts, Lopt, nb) -> str:
    """The refusal when no candidate (L, V) was certified: the LMI sizes, the deciding numbers of the reference model
    (‖L_opt‖, the decay rate of its observer against the loop's, the worst vertex tracking error of the unified
    gain: a lower bound of every certificate at it) and the time budget when it ended the search."""
    ps = ctx["plant"]
    n_o, verts = ctx["data"][0].order, len(ctx["data"])
    pieces = (f", nor by the piecewise certificates on up to {int(opts.get('pieces', PIECES))} pieces"
              if nb is None and opts.get("lyapunov", "vertex") == "vertex" else "")
    size = (f" The analysis LMI ({n_o * (n_o + 1) // 2 + 2} unknowns, {verts} blocks) is beyond the interior-point "
            "method's size and was not tried with a sparse solver (minutes per solve): solver: CLARABEL runs it, "
            "fewer vertices or the multi-model route (the nominal design with a threshold over the models) avoid it."
            if ctx.get("beyond_ipm") else "")
    cut = f" It cut the {ctx['cut']}." if ctx.get("cut") else ""
    budget = size + (f" The wall-clock safety cap (time_limit = {float(opts.get('time_limit', TIME_LIMIT)):g} s) was "
              f"reached before any certificate.{cut} A larger time_limit may find one; a smaller polytope (fewer "
              "vertices, narrower parameter ranges) makes the LMIs smaller, and the multi-model route (a nominal "
              "design with a threshold over the models) needs none." if ctx["expired"] else
              f" The work budget (solve_budget = {ctx['solve_budget']} LMI solves) was spent before any certificate: "
              "a larger solve_budget may find one." if ctx["budget_spent"] else "")
    low = "" if nb is not None else f", its worst vertex ‖r_ref − r‖∞ = {_vertex_lower(ctx, *ctx['ref']):.4g}"
    why = (" within the wall-clock safety cap." if ctx.get("cut") else ": the solver stopped with a numerical error or "
           "reported infeasibility. Try solver: SCS, a smaller uncertainty, or a better-conditioned model.")
    return (f"reference-model design: no candidate (L, V) (the LMI's, the nominal unified gain "
            f"‖L_opt‖₂ = {np.linalg.norm(Lopt, 2):.3g}, whose observer decays at {_decay(ps.A - ctx['ref'][0] @ ps.C, ps):.3g} "
            f"against the loop's {_decay(ctx['data'][0].loop['A'], ps):.3g} at vertex 1{low}) could be certified by the full-P analysis "
            f"LMI ({n_o} states, {verts} vertex system(s)){pieces}{why}{_mirrored_zero(ps, ctx['ref'][0], ctx['data'][0].loop['A'])}{budget}")


def _mirrored_zero(plant, Lref, Aloop) -> str:
    """The cause of a slow reference, when it is one: the reference observer A − L_opt C decays slower than the loop
    (``Aloop``, vertex 1) and its slowest pole is the mirror image (CT −z̄, DT 1/z̄) of an invariant zero z of
    (A, E_d, C, F_d) outside the stability region (the unified solution places its poles at the mirror images of
    those zeros, Ding 2008, Sec. 7.10); "" otherwise."""
    from fdi_cli.numerics.zeros import invariant_zeros

    if _decay(plant.A - Lref @ plant.C, plant) >= _decay(Aloop, plant):
        return ""
    poles = np.linalg.eigvals(plant.A - Lref @ plant.C)
    slow = poles[np.argmax(np.abs(poles) if plant.discrete else poles.real)]
    try:
        zeros = invariant_zeros(plant.A, plant.Ed, plant.C, plant.Fd)
    except NumericsError:
        return ""
    zeros = zeros[np.abs(zeros) > 0] if plant.discrete else zeros
    mirrors = 1 / np.conj(zeros) if plant.discrete else -np.conj(zeros)
    hit = [z for z, mz in zip(zeros, mirrors) if abs(mz - slow) <= 1e-6 * (1 + abs(slow))]
    if not hit:
        return ""
    return (f" The reference observer's slowest pole {complex(slow):.4g} is the mirror image of the invariant zero "
            f"{complex(hit[0]):.4g} of (A, E_d, C, F_d) outside the stability region: the unified solution places its "
            "poles at these mirror images (Ding 2008, Sec. 7.10); a regularised reference (option reference: "
            "unified_general with a larger delta, Sec. 7.11) moves that pole.")


def _decay(A, plant) -> float:
    """Decay rate of A: minus the spectral abscissa (CT) or 1 − the spectral radius (DT)."""
    e = np.linalg.eigvals(A)
    return float(1 - np.max(np.abs(e)) if plant.discrete else -np.max(e.real))


def _common_rounds(ctx, L, V, label, cert, rounds, history) -> tuple:
    """The common-P rounds from one start (L, V): the full-P analysis, then ``rounds`` times (L, V) at the fixed P
    and re-analysis. ``cert`` = γ: the verified certificate of the start (the block-diagonal LMI's), kept when the
    analysis fails (then no round follows: a fixed-P synthesis at the block-diagonal P, whose P33 tends to 0, stops
    with a numerical error on the closed-loop test plants); the γ of (L, V) at a fixed P is itself verified, so a
    failed re-analysis keeps it. The budget is checked before every solve. Returns (L, V, γ, label); γ = ∞ when
    the start could not be certified."""
    ga, P = (math.inf if cert is None else cert), None
    if not expired(ctx, "analysis", reserve=math.isfinite(ga)):  # the budget also bounds a refusal
        try:
            ga1, P1 = timed(ctx, "analysis", _analysis, ctx, L, V)
            history.append((f"{label}: full-P analysis", ga1))
            if ga1 <= ga:
                ga, P = ga1, P1
        except NumericsError:  # no common-P certificate: the vertex-dependent refinement may still find one
            pass
    for _ in range(rounds if P is not None else 0):
        if expired(ctx, "fixed-P synthesis"):
            break
        try:
            L1, V1, g1 = timed(ctx, "fixed-P synthesis", _synth_fixed, ctx, {"P": P})
        except NumericsError:
            break
        P1 = P
        if not expired(ctx, "analysis"):
            try:
                g1, P1 = timed(ctx, "analysis", _analysis, ctx, L1, V1)
            except NumericsError:
                pass
        history.append((f"{label}: (L, V) at fixed P, re-analysed", g1))
        progress(ctx, f"{label}: common-P round", g1)
        stalled = round_stalled(g1, ga)
        if g1 <= ga:
            L, V, ga, P = L1, V1, g1, P1
        if stalled:
            break
    return L, V, ga, label


VERTEX_TAG = " + vertex P_i"


def _refine_vertex(ctx, L, V, ga, label, rounds, history, max_pieces):
    """Parameter-dependent rounds after the common-P ones, from the best common-P design.

    Analysis at fixed (L, V) per piece (:func:`fdi_cli.analysis.robust_polytopic.piece_certificate`: a common P, or the
    extended BRL with slack G and vertex P_i when that is tighter and small enough); while the worst piece's bound
    exceeds the gains at its own vertices (by 1e-3) and fewer than ``max_pieces`` exist, it is bisected along its
    longest edge (a piecewise parameter-dependent Lyapunov function); then (L, V) at the fixed certificates of all
    pieces, and re-analysis. γ never increases. Skipped when the common-P γ already equals the worst vertex gain
    (a lower bound). Returns (L, V, γ, label) or None."""
    from fdi_cli.analysis.robust_polytopic import bisect_pieces, tighten_worst

    if ga <= _vertex_lower(ctx, L, V) * (1 + 1e-6):
        return None
    vx = ctx["vertex_deltas"] if ctx["closed_loop"] is None else [dd.loop for dd in ctx["data"]]
    X = np.array([np.concatenate([np.ravel(d[k]) for k in sorted(d)]) for d in vx])

    def tighten(p):  # at the current (L, V): also in the re-analysis rounds below
        return timed(ctx, "piece analysis", _analysis_piece, ctx, L, V, _piece_data(ctx, p["W"]), tighten=True)

    def stop():
        return expired(ctx, "piece analysis", reserve=math.isfinite(ga))

    pieces = bisect_pieces(lambda W, parent: timed(ctx, "piece analysis", _analysis_piece, ctx, L, V,
                                                   _piece_data(ctx, W), eps=None if parent is None else parent.get("eps")),
                           X, max_pieces, tighten=tighten, stop=stop)
    gp = max(p["gamma"] for p in pieces)
    if not math.isfinite(gp):
        return None
    history.append((f"{label}: parameter-dependent analysis, {len(pieces)} piece(s), "
                    f"{sum('G' in p or 'P_vertices' in p for p in pieces)} with vertex P_i", gp))
    for _ in range(rounds):
        if expired(ctx, "piecewise synthesis"):
            break
        try:
            L1, V1, g1 = timed(ctx, "piecewise synthesis", _synth_fixed, ctx, {"pieces": pieces})
        except NumericsError:
            break
        history.append((f"{label}: (L, V) at the fixed certificates of the pieces", g1))
        progress(ctx, f"{label}: parameter-dependent round", g1)
        if g1 >= gp:
            break
        stalled = round_stalled(g1, gp)
        L, V, gp = L1, V1, g1
        if stalled:
            break
        try:
            pieces = tighten_worst([{"W": p["W"], **timed(ctx, "piece analysis", _analysis_piece, ctx, L, V,
                                                          _piece_data(ctx, p["W"]), eps=p.get("eps"))}
                                    for p in pieces], tighten, stop)
        except NumericsError:
            break
        gp = min(gp, max(p["gamma"] for p in pieces))  # both certify (L, V); the pieces seed the next round
    return L, V, gp, label + VERTEX_TAG

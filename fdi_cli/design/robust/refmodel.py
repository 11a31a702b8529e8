"""Residual generators robust against model uncertainty (Ding 2008, Ch. 8, Secs. 8.2–8.4).

Methods:

* ``refmodel-polytopic`` — Alg. 8.2 (CT, (8.37)–(8.39)) and its DT version (8.40)–(8.43) corrected
  (N38 = [C_refᵀ; −C_iᵀVᵀ]; the book prints the opposite sign of the second block): the FDF (L, V) minimising the L2 gain from
  d̄ = [u; d; f] to r_ref − r over every plant of the polytope, where r_ref is the unified-solution
  FDF of the nominal plant (reference model (8.21), Zhong et al.). P = blkdiag(P_xx, P33), Y = P33 L.
* ``refmodel-normbounded`` — Thm 8.1 / Alg. 8.1 (CT (8.29), linearised to a 7×7 block LMI) and the DT analogue of Remark 8.4 (BRL of Lemma 7.9 + Lemma 8.1, as Thm 9.2).

``hminus-hinf-polytopic`` (Sec. 8.4.2) lives in :mod:`fdi_cli.design.robust.hminus_polytopic` and reuses the
helpers of :mod:`~fdi_cli.design.robust.conditions`, :mod:`~fdi_cli.design.robust.error_system` and
:mod:`~fdi_cli.design.robust.certificates`.

All SDPs are solved once for the optimal γ (no bisection, γ enters linearly), with a diagonal state
scaling (on by default), and re-verified numerically (:mod:`fdi_cli.numerics.lmi`). Every design
then certifies, **independently of the design LMI**, the robust d → r gain of the exported
generator over the declared uncertainty (``checks["certified_gamma_dr"]``, Lemma 8.2 / Lemma 8.1
with a full P, :func:`fdi_cli.analysis.robust_generators.generator_hinf_bound`).

The uncertainty is read from ``plant.meta["uncertainty"]`` (a :mod:`fdi_cli.model.uncertainty`
object, or the spec dict). ``uncertainty-as-disturbance`` (Sec. 8.2) lives in
:mod:`fdi_cli.design.robust.uncertainty_as_disturbance`.
"""

from __future__ import annotations

import time

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.common import reference_model
from fdi_cli.design.registry import Method
from fdi_cli.design.robust.budget import (
    SOLVE_BUDGET,
    TIME_LIMIT,
    budget_warnings,
    capped_stop,
    deadline_of,
    fits,
)
from fdi_cli.design.robust.certificates import _common_checks, postfilter_collapse
from fdi_cli.design.robust.conditions import (
    SOLVER_CHOICES,
    _kind_defect,
    _reference_defect,
    _require_hull_stability,
    _require_quadratic_stability,
    _solvers,
    _stability_defect,
    plant_uncertainty,
)
from fdi_cli.design.robust.error_system import RefModelData, _nb_blocks, _vertex_error_gains, loop_blocks
from fdi_cli.design.robust.refinement import (
    PIECES,
    REFINE_ROUNDS,
    VERTEX_ROUNDS,
    _refmodel_sdp,
    size_refusal_of,
)
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.numerics.defaults import defaults
from fdi_cli.spec.schema import Bool, F, Map, Num, Str

COMMON_OPTIONS = {
    "V": F(Str("post-filter V: free (an LMI variable), opt (V_opt of the reference model) or identity",
               enum=["free", "opt", "identity"]), default="free"),
    "L_bound": F(Num("norm cap κ: ‖L‖₂ ≤ κ (P33 ⪰ μI, [[P33, Y], [Yᵀ, κ²μI]] ⪰ 0); robust designs tend to "
                     "large ‖L‖", exclusive_minimum=0)),
    "scale_states": F(Bool("state coordinates of the LMIs: diagonal balancing, then the Lyapunov coordinates of the "
                           "(centre) plant, numerics.lmi.lmi_coordinates; undone on L"), default=True),
    "solver": F(Str("SDP solver: IPM (the Schur-complement interior-point method of fdi_cli.numerics.sdp), CLARABEL or "
                    "SCS; auto: IPM, then Clarabel, then SCS (the refinement steps: IPM, then Clarabel)",
                    enum=SOLVER_CHOICES), default="auto"),
    "lmi_tol": F(Num("strictness margin of the LMIs, relative to the data scale", exclusive_minimum=0),
                 default=1e-8),
    "reference": F(Str("reference model: unified (Thm 7.16/7.18) or unified_general (Sec. 7.11, regularised); "
                       "auto: unified when it applies", enum=["auto", "unified", "unified_general"]), default="auto"),
    "delta": F(Num("δ of unified_general when it is the reference", exclusive_minimum=0), default=0.01),
    "refine": F(Num("at most this many rounds of full-P analysis / fixed-P synthesis after the book's block-diagonal "
                    f"LMI (0: off); a round that lowers γ by less than {defaults['refine_rtol']:.1%} ends them", minimum=0, integer=True),
                default=REFINE_ROUNDS),
    "solve_budget": F(Num("work budget of the refinement: at most this many LMI solves after the book's "
                          "block-diagonal LMI (analyses, syntheses, pieces; the d → r certificate is not counted); "
                          "deterministic: the same spec and options give the same design on any machine and load",
                          minimum=0, integer=True), default=SOLVE_BUDGET),
    "time_limit": F(Num("wall-clock safety cap in seconds of the whole design (conditions, refinement, "
                        "certificates): no round, start or piece is begun whose solve, at the last measured duration "
                        "of its kind (the costliest so far for a new kind), would end past it less one analysis kept "
                        "for the d → r certificate; the best certified design is returned (none: refused by name), "
                        "the d → r certificate keeps its valid, looser piece bounds, and a warning says the cap cut "
                        "the design (its result then depends on the machine's load); a solve under way stops at it "
                        "(the refinement's at it less the time kept for the certificates after it), and a solve "
                        "predicted from the ones measured before it to end past it is not begun",
                        exclusive_minimum=0), default=TIME_LIMIT),
}


# ---------------------------------------------------------------------------------------------
# refmodel-polytopic (Alg. 8.2)
# ---------------------------------------------------------------------------------------------
POLY_OPTIONS = Map({
    **COMMON_OPTIONS,
    "lyapunov": F(Str("Lyapunov certificate of the refinement: common (one P, the book's Alg. 8.2, valid also for "
                      "time-varying β) or vertex (vertex matrices P_i with one slack G, extended BRL: less conservative, "
                      "valid for constant β)", enum=["common", "vertex"]), default="vertex"),
    "pieces": F(Num("lyapunov: vertex — at most this many sub-polytopes (bisected along the longest edge while the "
                    "certificate of the worst exceeds its vertex gains), each with its own slack G",
                    minimum=1, integer=True), default=PIECES),
    "vertex_rounds": F(Num("lyapunov: vertex — at most this many rounds of (L, V) at the fixed piecewise certificates "
                           f"and re-analysis; a round that lowers γ by less than {defaults['refine_rtol']:.1%} ends them",
                           minimum=0, integer=True), default=VERTEX_ROUNDS),
})


def _refmodel_defect(kinds: tuple):
    """applies(plant) of a reference-model design: the uncertainty kind, the reference model's own
    conditions, robust stability of the plant — the first that fails."""
    def defect(plant) -> str | None:
        return (_kind_defect(plant, kinds) or _reference_defect(plant)
                or _stability_defect(plant, plant_uncertainty(plant)))
    return defect


_poly_defect = _refmodel_defect(("polytopic",))


def design_refmodel_polytopic(plant, opts: dict) -> DesignResult:
    """Ding 2008, Alg. 8.2 ((8.37)–(8.39), CT) and its DT version ((8.40)–(8.43)) with the sign of N38
    corrected; one SDP min γ; L = P33⁻¹Y; γ certifies
    ‖r_ref − r‖₂ < γ‖[u; d; f]‖₂ for every plant of the polytope (common P: also time-varying β). With
    ``lyapunov: vertex`` (default) the design is refined with a piecewise parameter-dependent Lyapunov function:
    per piece of the polytope a common P or vertex matrices with one slack (extended BRL,
    :func:`fdi_cli.analysis.brl.extended_brl_blocks`), which certifies constant β only and is far less
    conservative. The LMIs are solved in the coordinates of :func:`lmi_state_coordinates`."""
    from fdi_cli.analysis.robust_polytopic import robust_hinf_polytopic
    from fdi_cli.design.optimal.unified import fdf_generator
    from fdi_cli.model.uncertainty import as_polytope

    deadline = deadline_of(opts)  # the whole design: conditions, reference model, refinement, certificates
    reason = _poly_defect(plant)
    if reason:
        raise MethodNotApplicable("refmodel-polytopic", reason)
    unc = plant_uncertainty(plant)
    poly = as_polytope(unc, plant)
    from fdi_cli.model.loop import controller_of

    deltas = poly.deltas(plant)
    K = controller_of(plant)
    vertex_mode = opts.get("lyapunov", "vertex") == "vertex"
    _require_hull_stability(plant, poly)
    Lopt, Vopt, ref = reference_model(plant, opts)
    too_large = size_refusal_of(plant, Lopt, Vopt, opts, deltas)  # before any LMI (no solver takes it in seconds)
    if too_large:
        raise NumericsError(too_large)
    # seconds: the common-P LMIs need a common Lyapunov matrix; without one only the vertex-dependent rounds remain
    common = _require_quadratic_stability(plant, poly, opts, "refmodel-polytopic", refuse=not vertex_mode)
    try:
        L, V, gamma, info = _refmodel_sdp(plant, Lopt, Vopt, opts, vertex_deltas=deltas, deadline=deadline,
                                          common=common is None)
    except NumericsError as exc:
        if common is not None:
            raise NumericsError(f"refmodel-polytopic: the vertex-dependent certificates found no design either, and "
                                f"{common}") from None
        raise exc from None
    gen = fdf_generator(plant, L, V)
    ts = plant.ts if plant.discrete else None
    # independent re-certification of γ_ref with a full (unstructured) common P at the designed (L, V)
    loops = [loop_blocks(plant, d, K) for d in deltas]
    err_sys = [RefModelData(plant, Lopt, Vopt, loop=lv).system(L, V, ts) for lv in loops]
    checks = {"gamma_ref_lmi": gamma}
    gamma_ref = gamma
    if not fits(deadline, info["solve_times"], "analysis"):  # the design's own verified certificate is kept
        info["time_limit_reached"] = True
    else:
        try:
            cert = robust_hinf_polytopic(err_sys, solvers=_solvers(opts), deadline=deadline)
            checks["gamma_ref_full_P"] = cert["gamma"]
            checks["gamma_ref_margins"] = cert["margins"]
            gamma_ref = min(gamma, cert["gamma"])
        except NumericsError:  # the design's own certificate is kept (a cut solve too: the cap is reported below)
            pass
    vg = _vertex_error_gains(plant, Lopt, Vopt, L, V, loops)
    base = _vertex_error_gains(plant, Lopt, Vopt, Lopt, Vopt, loops)
    checks.update({"gamma_ref": gamma_ref, "vertex_gains_ref": vg, "worst_vertex": int(np.argmax(vg)),
                   "reference": ref, "L_opt": Lopt, "V_opt": Vopt, "vertices": poly.count,
                   "unified_worst_vertex_gain_ref": max(base), **info})
    longest = max((dt for _, dt in info["solve_times"]), default=0.0)  # no piece begun that would end past the budget
    t0 = time.monotonic()
    stop, cut = capped_stop(deadline, longest)
    more, warnings = _common_checks(plant, unc, gen, L, V, opts, stop=stop, deadline=deadline)
    info["time_limit_reached"] = info["time_limit_reached"] or cut() or deadline.passed()
    checks["time_limit_reached"] = info["time_limit_reached"]
    checks.update(more, certification_seconds=time.monotonic() - t0)
    warnings += budget_warnings(info, opts)
    if info.get("blockdiag_error"):
        warnings.append("the book's block-diagonal LMI did not return a verified solution (" + info["blockdiag_error"][:160]
                        + " …); the design was obtained by refinement from the nominal unified gain")
    lyap = ("a common P (Lemma 8.2), valid also for time-varying β" if info["lyapunov"] == "common P" else
            "a piecewise parameter-dependent Lyapunov function (per piece of the polytope a common P, or vertex "
            "matrices P_i with one slack G, extended BRL), valid for constant β")
    notes = [f"γ_ref bounds ‖r_ref − r‖₂/‖[u; d; f]‖₂ over the whole polytope, certified with {lyap} "
             "(sufficient only); r_ref is the nominal unified-solution FDF (reference model (8.21))",
             "certified_gamma_dr: robust ‖d → r‖∞ of the exported generator, re-certified independently "
             f"({checks.get('certified_gamma_dr_lemma', 'no certificate')})"]
    coll, why = postfilter_collapse(plant, gen, V, Vopt)
    checks.update(coll)
    warnings += [why] if why else []
    if gamma_ref > max(base) * (1 + 1e-9):
        warnings.append(f"the certified γ_ref = {gamma_ref:.4g} exceeds the worst vertex gain {max(base):.4g} of the "
                        "nominal unified design (a lower bound of its worst case): the polytope is not exploited better")
    names = tuple(f"r{i + 1}" for i in range(V.shape[0]))
    rg = ResidualGenerator(gen, "refmodel-polytopic", opts, names, {"L": L, "V": V, "L_opt": Lopt, "V_opt": Vopt})
    return DesignResult(rg, checks=checks, warnings=warnings, notes=notes)


# ---------------------------------------------------------------------------------------------
# refmodel-normbounded (Alg. 8.1)
# ---------------------------------------------------------------------------------------------
NB_OPTIONS = Map(dict(COMMON_OPTIONS))


_nb_defect = _refmodel_defect(("norm_bounded",))


def design_refmodel_normbounded(plant, opts: dict) -> DesignResult:
    """Ding 2008, Thm 8.1 / Alg. 8.1 ((8.29) linearised to a 7×7 block LMI,
    ΔA_o factorisation reconstructed: Ē = [0; E; E − LF], Ḡ = [0, G, 0], H̄ = [H, J, 0]); DT: Remark 8.4
    (Lemma 7.9 + Lemma 8.1, the form of Thm 9.2). G, H, J are multiplied by the σ_max bound."""
    from fdi_cli.analysis.robust import robust_hinf_normbounded
    from fdi_cli.design.optimal.unified import fdf_generator

    reason = _nb_defect(plant)
    if reason:
        raise MethodNotApplicable("refmodel-normbounded", reason)
    unc = plant_uncertainty(plant)
    Lopt, Vopt, ref = reference_model(plant, opts)
    L, V, gamma, info = _refmodel_sdp(plant, Lopt, Vopt, opts, nb=unc)
    gen = fdf_generator(plant, L, V)
    ts = plant.ts if plant.discrete else None
    from fdi_cli.model.loop import controller_of

    K = controller_of(plant)
    dd = RefModelData(plant, Lopt, Vopt, loop=loop_blocks(plant, None, K))
    err = dd.system(L, V, ts)
    n = plant.n
    checks = {"gamma_ref_lmi": gamma}
    nbl = _nb_blocks(plant, unc.E, unc.F, unc.Gs, unc.Hs, unc.Js, K)
    Ebar = np.vstack([np.zeros((n, unc.q)), nbl["Ex"], unc.E - L @ unc.F])
    Gn, Hn = nbl["Gn"], nbl["Hn"]
    try:
        cert = robust_hinf_normbounded(err, Ebar, -V @ unc.F, Gn, Hn, solvers=_solvers(opts))
        checks["gamma_ref_full_P"] = cert["gamma"]
        checks["gamma_ref_margins"] = cert["margins"]
        gamma_ref = min(gamma, cert["gamma"])
    except NumericsError:
        gamma_ref = gamma
    checks.update({"gamma_ref": gamma_ref, "reference": ref, "L_opt": Lopt, "V_opt": Vopt,
                   "delta_bound_sigma_max": unc.bound, **info})
    more, warnings = _common_checks(plant, unc, gen, L, V, opts)
    checks.update(more)
    warnings += budget_warnings(info, opts)
    coll, why = postfilter_collapse(plant, gen, V, Vopt)
    checks.update(coll)
    warnings += [why] if why else []
    if checks["L_norm"] > 1e3 * max(1.0, float(np.linalg.norm(Lopt, 2))):
        warnings.append(f"‖L‖₂ = {checks['L_norm']:.3g} is very large (typical of Alg. 8.1); "
                        "consider the option L_bound")
    notes = ["γ_ref bounds ‖r_ref − r‖₂/‖[u; d; f]‖₂ for every Δ with σ_max(Δ) ≤ bound (Thm 8.1, also time varying)"]
    names = tuple(f"r{i + 1}" for i in range(V.shape[0]))
    rg = ResidualGenerator(gen, "refmodel-normbounded", opts, names, {"L": L, "V": V, "L_opt": Lopt, "V_opt": Vopt})
    return DesignResult(rg, checks=checks, warnings=warnings, notes=notes)


METHODS = [
    Method(
        name="refmodel-polytopic",
        section="Ding 2008, Sec. 8.3.3, Alg. 8.2 ((8.37)–(8.43), CT and DT)",
        summary="reference-model FDF robust over a polytope: min ‖r_ref − r‖ (unified-solution reference), "
                "common P then vertex-dependent P_i",
        options=POLY_OPTIONS,
        conditions="polytopic (or parametric) uncertainty declared; every vertex stable; (C, A) detectable",
        applies=_poly_defect,
        design=design_refmodel_polytopic,
        priority=3,
        uses_uncertainty=True,
    ),
    Method(
        name="refmodel-normbounded",
        section="Ding 2008, Sec. 8.3.2, Thm 8.1, Alg. 8.1 ((8.29)); DT by Remark 8.4",
        summary="reference-model FDF robust against norm-bounded Δ: min ‖r_ref − r‖ by Lemma 8.1 + BRL",
        options=NB_OPTIONS,
        conditions="norm-bounded uncertainty declared; the plant robustly stable; (C, A) detectable",
        applies=_nb_defect,
        design=design_refmodel_normbounded,
        priority=2,
        uses_uncertainty=True,
    ),
]

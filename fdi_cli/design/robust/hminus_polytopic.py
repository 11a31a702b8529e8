"""H−/H∞ residual generator robust over a polytope (Ding 2008, Sec. 8.4.2, (8.44)–(8.51)).

``hminus-hinf-polytopic``: the FDF x̂' = A x̂ + B u + L(y − ŷ), r = V(y − ŷ) with the error system
x_r = [x; e] at vertex i,

    Â_i = [[A + A_i, 0], [A_i − L C_i, A − L C]],  Ê_f = [E_f; E_f − L F_f],  Ĉ_i = [V C_i, V C],  F̂_f = V F_f,

and (u, d) entering through B̂_i = [[B + B_i, E_d + E_i], [B_i − L D_i, E_d + E_i − L(F_d + F_i)]],
D̂_i = V [D_i, F_d + F_i]. Maximise γ1 subject to

* robustness ‖(u, d) → r‖∞ < γ at every vertex with a common P = blkdiag(P1, P2) ≻ 0 (quadratic
  stability, hence over the whole polytope): CT the BRL (8.47)/(8.50) (Lemma 7.8), DT the BRL of
  Lemma 7.9 (7.53) per vertex (the form of the DT refmodel design, :func:`~fdi_cli.analysis.brl.brl_blocks`);
* sensitivity ‖f → r‖− > γ1 at every vertex with a common X = blkdiag(Q1, Q2), Q1 = Q1ᵀ sign-indefinite:
  CT the corrected vertex form (Thm 7.13 case I; the printed (8.48)/(8.51) are
  infeasible); DT its analogue from Corollary 7.6 case I, (7.241) in block form,

      [Â_i Ê_f]ᵀ X [Â_i Ê_f] − blkdiag(X, γ1² I) + [Ĉ_i F̂_f]ᵀ[Ĉ_i F̂_f] ≻ 0.              (DT-H−)

  Sufficiency (derived here, the book states (7.241) without proof): for z = e^{jθ} and w ≠ 0 put
  x = (zI − Â_i)⁻¹Ê_f w, so [Â_i Ê_f][x; w] = z x; the quadratic form of (DT-H−) at [x; w] is
  |z|² x*Xx − x*Xx + |G(z)w|² − γ1²|w|² = |G(z)w|² − γ1²|w|² > 0, i.e. σ_min(G_rf,i(e^{jθ})) > γ1 for
  every θ (no sign condition on X; Â_i has no unit-circle eigenvalue since the BRL makes it Schur).

Convexification (the book's, with the sign fixed): Q2 = −P2 (the book's Q2 = P2 ≻ 0 contradicts the
H− condition for a stable error system, whose certificate X is negative definite), Y = P2 L and a fixed
V. CT: Q Â_i, Q Ê_f are then linear. DT: write [Â_i Ê_f] = [R1; R2] by state rows, R1 = [A + A_i, 0, E_f]
(data), P2 R2 = S2 = [P2 A_i − Y C_i, P2 A − Y C, P2 E_f − Y F_f] (linear); the term −R2ᵀP2R2 is
removed by a Schur complement on P2 ≻ 0, which gives the LMI

    [[R1ᵀ Q1 R1 + blkdiag(−Q1, P2, −γ1² I) + [Ĉ_i F̂_f]ᵀ[Ĉ_i F̂_f],  S2ᵀ],
     [S2,                                                         P2 ]] ≻ 0.

Limitation of the block-diagonal certificate (found while validating the DT form, see
:func:`_zero_dynamics_cause`): on the input directions where r vanishes the H− condition needs
X = blkdiag(Q1, −P2) to be a Lyapunov-type certificate of the vertex zero dynamics of f → r, which fails
for a non-minimum-phase f → y or strong vertex coupling; the design then reports that cause.

Default γ (the option gamma not given; the book leaves γ to the user): the smallest γ at which these LMIs have a
verified solution. γ enters the BRL linearly and the feasible set grows with γ, so the search
(:mod:`fdi_cli.design.robust.gamma_search`) first solves min γ over the same LMIs (an estimate, not re-verified),
then probes max γ1² at fixed γ around it (bracketing, bisection) until the bracket [lo, hi] — lo without, hi with
a verified solution — is within gamma_search_rtol; at most solve_budget solves, within time_limit. A verified
solution at γ certifies every larger γ, so no probe is repeated above a feasible one; the probes use the
interior-point solvers only (the first-order one never verified on the closed-loop multi-model test and cost 8
times as much). The search adds no new condition: the design at the γ found is the book's.

The H− bound is a vertex certificate (exact KYP sufficiency at each vertex; interior plants are not
certified since C_βᵀC_β is convex in β); the design re-computes the H− index of f → r of
the exported generator at every vertex by frequency sweep (``checks["vertex_hminus_fr"]``).
"""

from __future__ import annotations

import math

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.common import reference_model
from fdi_cli.design.registry import Method
from fdi_cli.design.robust.budget import TIME_LIMIT, timed, work_stop
from fdi_cli.design.robust.certificates import _common_checks, postfilter_collapse
from fdi_cli.design.robust.conditions import (
    _kind_defect,
    _require_quadratic_stability,
    _solvers,
    _stability_defect,
    plant_uncertainty,
)
from fdi_cli.design.robust.error_system import _scaled, _scaled_delta, lmi_state_coordinates, loop_blocks
from fdi_cli.design.robust.gamma_search import SEARCH_BUDGET
from fdi_cli.design.robust.refmodel import COMMON_OPTIONS
from fdi_cli.errors import MethodNotApplicable, NumericsError, TimeLimitError
from fdi_cli.model.loop import controller_of as plant_controller
from fdi_cli.numerics.defaults import defaults
from fdi_cli.spec.schema import F, Map, Num, Str

# ---------------------------------------------------------------------------------------------
# hminus-hinf-polytopic (Sec. 8.4.2)
# ---------------------------------------------------------------------------------------------
HH_OPTIONS = Map({
    "gamma": F(Num("robustness bound γ of (8.44): ‖(u, d) → r‖∞ < γ over the polytope; not given: the smallest γ at "
                   "which the design LMIs have a verified solution (an estimate, then bracketing and bisection to the "
                   "relative tolerance gamma_search_rtol)", exclusive_minimum=0)),
    "V": F(Str("fixed post-filter V (the H− part is bilinear in V): opt (V_opt of the unified solution) or identity",
               enum=["opt", "identity"]), default="opt"),
    "scale_states": COMMON_OPTIONS["scale_states"],
    "solver": COMMON_OPTIONS["solver"],
    "lmi_tol": COMMON_OPTIONS["lmi_tol"],
    "L_bound": COMMON_OPTIONS["L_bound"],
    "solve_budget": F(Num("work budget of the γ search (gamma not given): at most this many LMI solves, the estimate "
                          "included; deterministic: the same spec and options give the same design on any machine "
                          "and load", minimum=1, integer=True), default=SEARCH_BUDGET),
    "time_limit": F(Num("wall-clock safety cap in seconds of the γ search: no probe is begun whose solve, at the last "
                        "measured duration, would end past it; the smallest certified γ found is returned (none: "
                        "refused by name), with a warning when the bracket is wider than gamma_search_rtol; a probe "
                        "under way stops at it and ends the search",
                        exclusive_minimum=0), default=TIME_LIMIT),
})


def _hh_defect(plant) -> str | None:
    r = _kind_defect(plant, ("polytopic",))
    if r:
        return r
    if plant.kf == 0:
        return "the plant has no additive faults"
    if plant.discrete:
        if plant.kf > plant.m:
            return ("more faults than outputs: f → r is not injective, its H− index is 0 (Cor. 7.6 case I needs "
                    "k_f ≤ m)")
    else:
        sv = np.linalg.svd(plant.Ff, compute_uv=False)
        if sv.size < plant.kf or sv[-1] <= 1e-10 * max(sv[0], 1e-300):
            return ("F_f lacks full column rank: the H− index of f → r over the whole axis is 0 (Sec. 8.4.2 needs "
                    "F_f injective)")
    return _stability_defect(plant, plant_uncertainty(plant))


def _error_system_rows(ps, lv, P1, P2, Y, V) -> dict:
    """Products of the error system x_r = [x_l; e] at one vertex with P = blkdiag(P1, P2), Y = P2 L, linear in
    (P1, P2, Y) at fixed V; shared by the CT and DT conditions. ``lv``: the vertex's loop blocks
    (:func:`fdi_cli.design.robust.error_system.loop_blocks`; x_l the plant state in open loop, plant and controller
    states in the declared closed loop, Sec. 3.6), inputs ē = [ref; d; f] with ref = u in open loop, w in closed loop.

    ``PA`` = P Â_i, ``PB`` = P B̂_i (inputs [ref; d]), ``C``/``D`` = Ĉ_i/D̂_i, and for f → r:
    ``R1`` = [A_l,i, 0, B_l,f] (x_l rows of [Â_i Ê_f], data), ``S2`` = P2·(e rows of [Â_i Ê_f]),
    ``Cf`` = [Ĉ_i, F̂_f]. In open loop A_l,i = A + A_i, B_l,f = E_f: the book's (8.44)–(8.51)."""
    from fdi_cli.analysis.brl import Z, bmat

    n, nl, kf = ps.n, lv["A"].shape[0], ps.kf
    k = lv["B"].shape[1]
    ud, fc = slice(0, k - kf), slice(k - kf, k)
    X21 = P2 @ lv["Ax"] - Y @ lv["Cx"]
    X22 = P2 @ ps.A - Y @ ps.C
    Be = P2 @ lv["Be"] - Y @ lv["De"]
    return {
        "PA": bmat([[P1 @ lv["A"], Z(nl, n)], [X21, X22]]),
        "PB": bmat([[P1 @ lv["B"][:, ud]], [Be[:, ud]]]),
        "C": np.hstack([V @ lv["Cx"], V @ ps.C]),
        "D": V @ lv["De"][:, ud],
        "R1": np.hstack([lv["A"], np.zeros((nl, n)), lv["B"][:, fc]]),
        "S2": bmat([[X21, X22, Be[:, fc]]]),
        "Cf": np.hstack([V @ lv["Cx"], V @ ps.C, V @ lv["De"][:, fc]]),
    }


def _hinf_lmi(rows: dict, P1, P2, gamma: float, discrete: bool):
    """‖(u, d) → r‖∞ < γ at one vertex: (8.50) (CT, Lemma 7.8) or Lemma 7.9 (7.53) (DT); ≺ 0."""
    from fdi_cli.analysis.brl import Z, bmat, brl_blocks

    nl, n = P1.shape[0], P2.shape[0]
    P = bmat([[P1, Z(nl, n)], [Z(n, nl), P2]])
    return bmat(brl_blocks(P, rows["PA"], rows["PB"], rows["C"], rows["D"], gamma, discrete, squared=False))


def _hminus_lmi(rows: dict, Q1, P2, g1, discrete: bool):
    """‖f → r‖− > γ1 (g1 = γ1²) at one vertex with X = blkdiag(Q1, −P2); ≻ 0. CT: the corrected vertex
    form (Thm 7.13 case I); DT: (DT-H−) of the module docstring, Schur complement on P2 (Cor. 7.6 (7.241))."""
    from fdi_cli.analysis.brl import I, Z, bmat

    R1, S2, Cf = rows["R1"], rows["S2"], rows["Cf"]
    nl, n, k = R1.shape[0], S2.shape[0], R1.shape[1]
    kf = k - nl - n
    G = Cf.T @ Cf - bmat([[Z(nl + n, nl + n), Z(nl + n, kf)], [Z(kf, nl + n), g1 * I(kf)]])
    if not discrete:
        XAE = bmat([[Q1 @ R1], [-S2], [Z(kf, k)]])  # rows of X [Â_i Ê_f], padded to the f rows
        return XAE + XAE.T + G
    M0 = R1.T @ Q1 @ R1 + bmat([[-Q1, Z(nl, n + kf)], [Z(n, nl), P2, Z(n, kf)], [Z(kf, k)]]) + G
    return bmat([[M0, S2.T], [S2, P2]])


def _vertex_hminus(plant, gen, poly) -> list[float]:
    """H− index of f → r of the exported generator composed with every vertex plant (frequency sweep,
    Ding 2008, Sec. 7.2; in the declared loop, :func:`fdi_cli.analysis.robust_generators.composed_channel`), the independent
    check of the design's γ1."""
    from fdi_cli.analysis.robust_generators import composed_channel
    from fdi_cli.numerics.norms import hminus_details

    return [hminus_details(composed_channel(pv, gen, "f"))["value"] for pv in poly.vertex_plants(plant)]


def _zero_dynamics_cause(ps, ds, opts) -> str:
    """Structural diagnosis of an infeasible design (F_f square and invertible): on the subspace
    w = −F̂_f⁻¹Ĉ_i x_r, where r vanishes, the H− condition reduces to He(X A_z,i) ≻ 0 (CT) /
    A_z,iᵀ X A_z,i − X ≻ 0 (DT), with the zero dynamics of f → r at vertex i

        A_z,i = Â_i − Ê_f F̂_f⁻¹ Ĉ_i = [[A + A_i − K C_i, −K C], [A_i − K C_i, A − K C]],  K = E_f F_f⁻¹,

    independent of L, V and γ (its eigenvalues: the invariant zeros of the vertex fault system and
    eig(A)). If no X = blkdiag(Q1, −P2), P2 ≻ 0, satisfies this at every vertex, the block-diagonal
    certificate of the book's convexification cannot certify any γ1 ≥ 0 (e.g. non-minimum-phase f → y,
    or zero dynamics without a block-diagonal Lyapunov matrix). Returns the reason or ""."""
    from fdi_cli.analysis.brl import I, Z, bmat, symm
    from fdi_cli.numerics import affine as af
    from fdi_cli.numerics.lmi import solve, verify_definite

    n, kf, m = ps.n, ps.kf, ps.m
    if kf != m or np.linalg.matrix_rank(ps.Ff) < m or plant_controller(ps) is not None:  # the open-loop diagnosis
        return ""
    K = ps.Ef @ np.linalg.inv(ps.Ff)
    Q1 = af.Variable((n, n), symmetric=True)
    P2 = af.Variable((n, n), symmetric=True)
    X = bmat([[Q1, Z(n, n)], [Z(n, n), -P2]])
    Azs = [np.block([[ps.A + d["A"] - K @ d["C"], -K @ ps.C], [d["A"] - K @ d["C"], ps.A - K @ ps.C]]) for d in ds]

    def lyap(Xv, Az):
        return Az.T @ Xv @ Az - Xv if ps.discrete else Xv @ Az + Az.T @ Xv

    cons = [P2 >> I(n)] + [symm(lyap(X, Az)) >> I(2 * n) for Az in Azs]  # homogeneous: normalised strictness

    def verify():
        Xv = bmat([[Q1.value, Z(n, n)], [Z(n, n), -P2.value]])
        return {f"zero dynamics vertex {i}": verify_definite(lyap(Xv, Az), f"zero dynamics vertex {i}", 1)
                for i, Az in enumerate(Azs)}

    try:
        solve(af.Minimize(0), cons, solvers=_solvers(opts), what="zero-dynamics condition", verify=verify)
    except NumericsError:
        return ("the SDP finds no common X = blkdiag(Q1, −P2), P2 ≻ 0, for the vertex zero dynamics A_z,i = Â_i − "
                "Ê_f F̂_f⁻¹ Ĉ_i of f → r with "
                + ("A_zᵀXA_z − X ≻ 0" if ps.discrete else "He(X A_z) ≻ 0")
                + " (necessary for the H− condition with Q2 = −P2 at any γ1, L, V: e.g. f → y is not minimum "
                "phase, or the vertex coupling A_i − K C_i is too large for a block-diagonal certificate); or ")
    return ""


def _norm_cap(kappa, P2, Y, T, mg) -> list:
    """‖L‖₂ ≤ κ (option L_bound) with L = T P2⁻¹ Y: ‖L̃‖ ≤ κ/‖T‖₂ implies ‖L‖ = ‖T L̃‖ ≤ κ."""
    from fdi_cli.analysis.brl import I, bmat, symm
    from fdi_cli.numerics import affine as af

    if kappa is None:
        return []
    n, m = Y.shape
    mu = af.Variable()
    k = float(kappa) / float(np.linalg.norm(T, 2))
    return [P2 >> mu * I(n), mu >= mg, symm(bmat([[P2, Y], [Y.T, k ** 2 * mu * I(m)]])) >> 0]


def _hh_problem(plant, opts: dict) -> dict:
    """The data and LMI variables of the Sec. 8.4.2 design in the coordinates of :func:`lmi_state_coordinates` (the
    rescaling of the LMIs): the vertex loop blocks, the fixed V, the variables P1, P2, Q1, Y, g1 = γ1² and the
    strictness margin."""
    from fdi_cli.design.optimal.unified import unified_defect
    from fdi_cli.model.uncertainty import as_polytope
    from fdi_cli.numerics import affine as af

    unc = plant_uncertainty(plant)
    poly = as_polytope(unc, plant)
    _require_quadratic_stability(plant, poly, opts, "hminus-hinf-polytopic")
    use_opt = opts.get("V", "opt") == "opt" and unified_defect(plant) is None
    V = reference_model(plant, {"reference": "unified"})[1] if use_opt else np.eye(plant.m)
    deltas = poly.deltas(plant)
    T, Ti = lmi_state_coordinates(plant, opts, deltas)
    ps = _scaled(plant, T, Ti)
    ds = [_scaled_delta(d, T, Ti) for d in deltas]
    lvs = [loop_blocks(ps, d, plant_controller(plant)) for d in ds]  # per vertex, in the declared loop
    nl, n = lvs[0]["A"].shape[0], plant.n
    sc = max(float(np.max(np.abs(M))) for M in (ps.A, ps.B, ps.C, ps.Ed, ps.Ef, ps.Ff) if M.size)
    return {"plant": plant, "opts": opts, "unc": unc, "poly": poly, "use_opt": use_opt, "V": V, "T": T, "ps": ps,
            "ds": ds, "lvs": lvs, "P1": af.Variable((nl, nl), symmetric=True), "P2": af.Variable((n, n), symmetric=True),
            "Q1": af.Variable((nl, nl), symmetric=True), "Y": af.Variable((n, plant.m)), "g1": af.Variable(),
            "mg": float(opts.get("lmi_tol", 1e-8)) * sc,
            "hinf_name": "Lemma 7.9 BRL (DT)" if plant.discrete else "(8.50)",
            "hminus_name": "(DT-H−), Cor. 7.6" if plant.discrete else "H− (corrected vertex form of (8.48)/(8.51))"}


def _hh_constraints(h: dict, gamma) -> list:
    """The design LMIs at the robustness bound ``gamma`` (a number, or an LMI variable for the estimate)."""
    from fdi_cli.analysis.brl import I, neg_def, symm

    P1, P2, mg, discrete = h["P1"], h["P2"], h["mg"], h["plant"].discrete
    cons = [P1 >> mg * I(P1.shape[0]), P2 >> mg * I(P2.shape[0]), h["g1"] >= 0]
    for lv in h["lvs"]:
        rows = _error_system_rows(h["ps"], lv, P1, P2, h["Y"], h["V"])
        cons.append(neg_def(_hinf_lmi(rows, P1, P2, gamma, discrete), mg))
        M = _hminus_lmi(rows, h["Q1"], P2, h["g1"], discrete)
        cons.append(symm(M) >> mg * I(M.shape[0]))
    return cons + _norm_cap(h["opts"].get("L_bound"), P2, h["Y"], h["T"], mg)


def _hh_solve(h: dict, gamma: float, solvers, deadline=None) -> dict:
    """max γ1² at the fixed ``gamma``, re-verified; returns the solution's values (kept when a later solve overwrites
    the variables). Raises NumericsError when no solver returns a verified solution."""
    from fdi_cli.numerics import affine as af
    from fdi_cli.numerics.lmi import solve, verify_definite

    discrete, hinf_name, hminus_name = h["plant"].discrete, h["hinf_name"], h["hminus_name"]

    def verify():
        P1v, P2v, Q1v, Yv, gv = h["P1"].value, h["P2"].value, h["Q1"].value, h["Y"].value, float(h["g1"].value)
        out = {"P1 ≻ 0": verify_definite(P1v, "P1 ≻ 0", 1), "P2 ≻ 0": verify_definite(P2v, "P2 ≻ 0", 1)}
        for i, lv in enumerate(h["lvs"]):
            rows = _error_system_rows(h["ps"], lv, P1v, P2v, Yv, h["V"])
            out[f"{hinf_name} vertex {i}"] = verify_definite(_hinf_lmi(rows, P1v, P2v, gamma, discrete),
                                                             f"{hinf_name} vertex {i}", -1)
            out[f"{hminus_name} vertex {i}"] = verify_definite(_hminus_lmi(rows, Q1v, P2v, gv, discrete),
                                                               f"{hminus_name} vertex {i}", 1)
        return out

    res = solve(af.Maximize(h["g1"]), _hh_constraints(h, gamma), solvers=solvers,
                what=f"Sec. 8.4.2 H−/H∞ design, {hinf_name} + {hminus_name}, γ = {gamma:g}", verify=verify,
                deadline=deadline)
    return {"res": res, "P2": h["P2"].value, "Y": h["Y"].value, "g1": float(h["g1"].value)}


def _gamma_estimate(h: dict, deadline=None) -> float | None:
    """min γ of the design LMIs with γ a variable (it enters the BRL linearly): the first guess of the γ search,
    not trusted (not re-verified; the solver stops on the boundary). None when the solve fails; TimeLimitError when
    ``deadline`` (:func:`fdi_cli.numerics.lmi.solve`) cut it."""
    from fdi_cli.numerics import affine as af
    from fdi_cli.numerics.lmi import interior_point, solve

    g = af.Variable()
    try:
        solve(af.Minimize(g), _hh_constraints(h, g) + [g >= 0], solvers=interior_point(_solvers(h["opts"])),
              what="Sec. 8.4.2 estimate of the smallest γ", deadline=deadline)
    except TimeLimitError:
        raise
    except NumericsError:
        return None
    val = float(g.value)
    return val if math.isfinite(val) and val > 0 else None


def _search_gamma(h: dict) -> tuple[float, dict, dict]:
    """The default γ (option gamma not given): the smallest γ at which the design LMIs have a verified solution
    (:func:`fdi_cli.design.robust.gamma_search.smallest_feasible`), from the direct estimate (a bracket of
    gamma_search_rtol around it), else from the worst vertex (u, d) → r gain of the nominal unified FDF (by factors
    2, 4, 16, …). Returns (γ, the solution there, the search's checks); refused by name when no γ verified."""
    from fdi_cli.design.robust.budget import deadline_of
    from fdi_cli.design.robust.gamma_search import smallest_feasible
    from fdi_cli.numerics.lmi import interior_point

    opts, rtol = h["opts"], defaults["gamma_search_rtol"]
    ctx = {"deadline": deadline_of(opts), "expired": False, "solve_budget": int(opts.get("solve_budget", SEARCH_BUDGET)),
           "budget_spent": False, "solves": 0, "costs": {}, "solve_times": []}
    try:
        est = timed(ctx, "estimate", _gamma_estimate, h, ctx["deadline"])
    except TimeLimitError:
        est = None  # the search then ends at its first probe
    guess, step = (est * (1 + rtol / 2), 1 + rtol) if est is not None else (_unified_vertex_gain(h), 2.0)
    solvers = interior_point(_solvers(opts))  # a failed probe only narrows the bracket: no first-order solver
    s = smallest_feasible(lambda g: _hh_solve(h, g, solvers, ctx["deadline"]), guess, rtol, ctx, step=step)
    checks = {"gamma_source": "search", "gamma_search_estimate": est, "gamma_search_bracket": s["bracket"],
              "gamma_search_probes": s["probes"], "gamma_search_feasible": s["feasible"],
              "gamma_search_converged": s["converged"], "gamma_search_solves": ctx["solves"],
              "solve_budget_reached": ctx["budget_spent"], "time_limit_reached": ctx["expired"]}
    if s["result"] is None:
        cut = f": it cut the {ctx['cut']}" if ctx.get("cut") else ""
        raise (TimeLimitError if ctx["expired"] else NumericsError)(
            f"Sec. 8.4.2 H−/H∞ design: no γ with a verified solution of {h['hinf_name']} + {h['hminus_name']} among "
            f"the {len(s['probes'])} tried (largest {max(s['probes'], default=math.nan):.4g}; "
            + (f"the wall-clock safety cap time_limit{cut}" if ctx["expired"] else f"solve_budget = {ctx['solve_budget']}")
            + f" ended the search). Possible causes: {_zero_dynamics_cause(h['ps'], h['ds'], opts)}the robustness "
            "condition with the structure P = blkdiag(P1, P2), Q2 = −P2 (a larger solve_budget, or a gamma given), or "
            "the norm cap L_bound is too tight; the search uses the interior-point solvers only, solver: SCS tries a "
            "first-order one")
    return s["gamma"], s["result"], checks


def _unified_vertex_gain(h: dict) -> float:
    """The worst vertex ‖(u, d) → r‖∞ of the nominal unified FDF with the design's V (the fallback start of the γ
    search; the design's γ can be above or below it)."""
    from fdi_cli.analysis.robust_generators import composed_channel
    from fdi_cli.design.optimal.unified import fdf_generator
    from fdi_cli.numerics.norms import hinf_norm

    plant = h["plant"]
    gen = fdf_generator(plant, reference_model(plant, {"reference": "unified"})[0], h["V"])
    chans = [composed_channel(pv, gen, ch) for pv in h["poly"].vertex_plants(plant) for ch in ("u", "d")]
    return max([hinf_norm(c) for c in chans if c.B.shape[1]] + [1e-12])


def design_hminus_hinf_polytopic(plant, opts: dict) -> DesignResult:
    """Ding 2008, Sec. 8.4.2, (8.44)–(8.51): per vertex the robustness BRL ((8.50) CT, Lemma 7.9 DT) and
    the sensitivity condition (the corrected vertex form of (8.48)/(8.51) in CT; its DT
    analogue (DT-H−) from Cor. 7.6, derived in the module docstring), convexified with Q2 = −P2,
    L = P2⁻¹Y and a fixed V; maximise γ1² (a vertex certificate). Without the option gamma, γ is the smallest
    robustness bound with a verified solution (:func:`_search_gamma`; the book leaves γ to the user)."""
    from fdi_cli.design.optimal.unified import fdf_generator
    from fdi_cli.numerics.lmi import interior_point

    reason = _hh_defect(plant)
    if reason:
        raise MethodNotApplicable("hminus-hinf-polytopic", reason)
    h = _hh_problem(plant, opts)
    if opts.get("gamma") is None:
        gamma, sol, search = _search_gamma(h)
    else:
        gamma, search = float(opts["gamma"]), {"gamma_source": "given"}
        try:  # the interior-point solvers only, as in the search: SCS spent 13 s on a refusal and never verified
            sol = _hh_solve(h, gamma, interior_point(_solvers(opts)))
        except NumericsError as exc:
            raise NumericsError(f"{exc}. Possible causes: {_zero_dynamics_cause(h['ps'], h['ds'], opts)}γ = {gamma:g} "
                                f"is too small for the robustness condition {h['hinf_name']} with the structure "
                                "P = blkdiag(P1, P2), Q2 = −P2 (try a larger gamma, or leave it out: the smallest "
                                "feasible γ is searched), or the norm cap L_bound is too tight") from None
    V, res = h["V"], sol["res"]
    L = h["T"] @ np.linalg.solve(sol["P2"], sol["Y"])
    gen = fdf_generator(plant, L, V)
    gamma1 = math.sqrt(max(sol["g1"], 0.0))
    actual = _vertex_hminus(plant, gen, h["poly"])
    checks = {"gamma": gamma, **search, "gamma1_hminus_vertex": gamma1, "vertex_hminus_fr": actual,
              "solver": res.solver, "status": res.status, "lmi_margins": res.checks,
              "V_choice": "opt" if h["use_opt"] else "identity"}
    more, warnings = _common_checks(plant, h["unc"], gen, L, V, opts, stop=work_stop())
    checks.update(more)
    coll, why = postfilter_collapse(plant, gen, V, V)
    checks.update(coll)
    warnings += [why] if why else []
    warnings += _search_warnings(search)
    if min(actual) < gamma1 * (1 - 1e-6):
        warnings.append(f"the certified vertex H− bound γ1 = {gamma1:.6g} exceeds the swept H− index "
                        f"{min(actual):.6g} of f → r at a vertex (numerical trouble in the SDP)")
    names = tuple(f"r{i + 1}" for i in range(V.shape[0]))
    rg = ResidualGenerator(gen, "hminus-hinf-polytopic", opts, names, {"L": L, "V": V})
    return DesignResult(rg, checks=checks, warnings=warnings, notes=_notes(plant, h["hinf_name"], search))


def _search_warnings(search: dict) -> list[str]:
    """The warning when the γ search ended before its bracket reached gamma_search_rtol (the γ returned is
    certified, a smaller one may exist)."""
    if search["gamma_source"] != "search" or search["gamma_search_converged"]:
        return []
    lo, hi = search["gamma_search_bracket"]
    cause = "the wall-clock safety cap time_limit" if search["time_limit_reached"] else "the work budget solve_budget"
    return [f"the γ search ended at {cause} with the bracket [{lo:.6g}, {hi:.6g}] wider than "
            f"gamma_search_rtol = {defaults['gamma_search_rtol']:g}: γ = {hi:.6g} is certified, a smaller γ may be "
            "feasible (a larger solve_budget narrows the bracket)"]


def _notes(plant, hinf_name: str, search: dict) -> list[str]:
    found = ("" if search["gamma_source"] != "search" else
             f"γ = {search['gamma_search_bracket'][1]:.6g} is the smallest robustness bound found with a verified "
             f"solution (bracket {search['gamma_search_bracket']}, {search['gamma_search_solves']} LMI solves; the book "
             "leaves γ to the user); ")
    return [found + f"Sec. 8.4.2 with Q2 = −P2 and a fixed V (conservative); the H− bound γ1 is certified at the vertices "
            f"(vertex condition of Lemma 8.3; interior points not certified); ‖(u, d) → r‖∞ < γ is certified over the polytope by {hinf_name}"
            + ("; in the declared closed loop (Sec. 3.6) u is the controller's reference w and the error system is "
               "[x_l; e] with the loop state x_l per vertex" if plant_controller(plant) is not None else "")]


METHODS = [
    Method(
        name="hminus-hinf-polytopic",
        section="Ding 2008, Sec. 8.4.2, (8.44)–(8.51) (corrected H− form; DT: Lemma 7.9 + Cor. 7.6)",
        summary="max vertex H− of f → r subject to ‖(u, d) → r‖∞ < γ over a polytope (Q2 = −P2, fixed V)",
        options=HH_OPTIONS,
        conditions="polytopic uncertainty; CT: F_f of full column rank; DT: k_f ≤ m; every vertex stable",
        applies=_hh_defect,
        design=design_hminus_hinf_polytopic,
        priority=0,
        uses_uncertainty=True,
    ),
]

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
from fdi_cli.design.robust.budget import work_stop
from fdi_cli.design.robust.certificates import _common_checks, postfilter_collapse
from fdi_cli.design.robust.conditions import (
    _kind_defect,
    _require_quadratic_stability,
    _solvers,
    _stability_defect,
    plant_uncertainty,
)
from fdi_cli.design.robust.error_system import _scaled, _scaled_delta, lmi_state_coordinates, loop_blocks
from fdi_cli.design.robust.refmodel import COMMON_OPTIONS
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.model.loop import controller_of as plant_controller
from fdi_cli.spec.schema import F, Map, Num, Str

# ---------------------------------------------------------------------------------------------
# hminus-hinf-polytopic (Sec. 8.4.2)
# ---------------------------------------------------------------------------------------------
HH_OPTIONS = Map({
    "gamma": F(Num("robustness bound γ of (8.44): ‖(u, d) → r‖∞ < γ over the polytope", exclusive_minimum=0),
               required=True),
    "V": F(Str("fixed post-filter V (the H− part is bilinear in V): opt (V_opt of the unified solution) or identity",
               enum=["opt", "identity"]), default="opt"),
    "scale_states": COMMON_OPTIONS["scale_states"],
    "solver": COMMON_OPTIONS["solver"],
    "lmi_tol": COMMON_OPTIONS["lmi_tol"],
    "L_bound": COMMON_OPTIONS["L_bound"],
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


def design_hminus_hinf_polytopic(plant, opts: dict) -> DesignResult:
    """Ding 2008, Sec. 8.4.2, (8.44)–(8.51): per vertex the robustness BRL ((8.50) CT, Lemma 7.9 DT) and
    the sensitivity condition (the corrected vertex form of (8.48)/(8.51) in CT; its DT
    analogue (DT-H−) from Cor. 7.6, derived in the module docstring), convexified with Q2 = −P2,
    L = P2⁻¹Y and a fixed V; maximise γ1² (a vertex certificate)."""
    from fdi_cli.analysis.brl import I, neg_def, symm
    from fdi_cli.design.optimal.unified import fdf_generator, unified_defect
    from fdi_cli.model.uncertainty import as_polytope
    from fdi_cli.numerics import affine as af
    from fdi_cli.numerics.lmi import solve, verify_definite

    reason = _hh_defect(plant)
    if reason:
        raise MethodNotApplicable("hminus-hinf-polytopic", reason)
    unc = plant_uncertainty(plant)
    poly = as_polytope(unc, plant)
    _require_quadratic_stability(plant, poly, opts, "hminus-hinf-polytopic")
    n, m = plant.n, plant.m
    gamma = float(opts["gamma"])
    discrete = plant.discrete
    use_opt = opts.get("V", "opt") == "opt" and unified_defect(plant) is None
    V = reference_model(plant, {"reference": "unified"})[1] if use_opt else np.eye(m)
    deltas = poly.deltas(plant)
    T, Ti = lmi_state_coordinates(plant, opts, deltas)
    ps = _scaled(plant, T, Ti)
    ds = [_scaled_delta(d, T, Ti) for d in deltas]
    lvs = [loop_blocks(ps, d, plant_controller(plant)) for d in ds]  # per vertex, in the declared loop
    nl = lvs[0]["A"].shape[0]
    P1 = af.Variable((nl, nl), symmetric=True)
    P2 = af.Variable((n, n), symmetric=True)
    Q1 = af.Variable((nl, nl), symmetric=True)
    Y = af.Variable((n, m))
    g1 = af.Variable()
    sc = max(float(np.max(np.abs(M))) for M in (ps.A, ps.B, ps.C, ps.Ed, ps.Ef, ps.Ff) if M.size)
    mg = float(opts.get("lmi_tol", 1e-8)) * sc
    hinf_name = "Lemma 7.9 BRL (DT)" if discrete else "(8.50)"
    hminus_name = "(DT-H−), Cor. 7.6" if discrete else "H− (corrected vertex form of (8.48)/(8.51))"

    cons = [P1 >> mg * I(nl), P2 >> mg * I(n), g1 >= 0]
    for lv in lvs:
        rows = _error_system_rows(ps, lv, P1, P2, Y, V)
        cons.append(neg_def(_hinf_lmi(rows, P1, P2, gamma, discrete), mg))
        M = _hminus_lmi(rows, Q1, P2, g1, discrete)
        cons.append(symm(M) >> mg * I(M.shape[0]))
    cons += _norm_cap(opts.get("L_bound"), P2, Y, T, mg)

    def verify():
        P1v, P2v, Q1v, Yv, gv = P1.value, P2.value, Q1.value, Y.value, float(g1.value)
        out = {"P1 ≻ 0": verify_definite(P1v, "P1 ≻ 0", 1), "P2 ≻ 0": verify_definite(P2v, "P2 ≻ 0", 1)}
        for i, lv in enumerate(lvs):
            rows = _error_system_rows(ps, lv, P1v, P2v, Yv, V)
            out[f"{hinf_name} vertex {i}"] = verify_definite(_hinf_lmi(rows, P1v, P2v, gamma, discrete),
                                                             f"{hinf_name} vertex {i}", -1)
            out[f"{hminus_name} vertex {i}"] = verify_definite(_hminus_lmi(rows, Q1v, P2v, gv, discrete),
                                                               f"{hminus_name} vertex {i}", 1)
        return out

    try:
        res = solve(af.Maximize(g1), cons, solvers=_solvers(opts),
                    what=f"Sec. 8.4.2 H−/H∞ design, {hinf_name} + {hminus_name}, γ = {gamma:g}", verify=verify)
    except NumericsError as exc:
        raise NumericsError(f"{exc}. Possible causes: {_zero_dynamics_cause(ps, ds, opts)}γ = {gamma:g} is too small "
                            f"for the robustness condition {hinf_name} with the structure P = blkdiag(P1, P2), "
                            "Q2 = −P2 (try a larger gamma), or the norm cap L_bound is too tight") from None
    L = T @ np.linalg.solve(P2.value, Y.value)
    gen = fdf_generator(plant, L, V)
    gamma1 = math.sqrt(max(float(g1.value), 0.0))
    actual = _vertex_hminus(plant, gen, poly)
    checks = {"gamma": gamma, "gamma1_hminus_vertex": gamma1, "vertex_hminus_fr": actual, "solver": res.solver,
              "status": res.status, "lmi_margins": res.checks, "V_choice": "opt" if use_opt else "identity"}
    more, warnings = _common_checks(plant, unc, gen, L, V, opts, stop=work_stop())
    checks.update(more)
    coll, why = postfilter_collapse(plant, gen, V, V)
    checks.update(coll)
    warnings += [why] if why else []
    if min(actual) < gamma1 * (1 - 1e-6):
        warnings.append(f"the certified vertex H− bound γ1 = {gamma1:.6g} exceeds the swept H− index "
                        f"{min(actual):.6g} of f → r at a vertex (numerical trouble in the SDP)")
    names = tuple(f"r{i + 1}" for i in range(V.shape[0]))
    rg = ResidualGenerator(gen, "hminus-hinf-polytopic", opts, names, {"L": L, "V": V})
    return DesignResult(rg, checks=checks, warnings=warnings, notes=_notes(plant, hinf_name))


def _notes(plant, hinf_name: str) -> list[str]:
    return [f"Sec. 8.4.2 with Q2 = −P2 and a fixed V (conservative); the H− bound γ1 is certified at the vertices "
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

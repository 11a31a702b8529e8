"""H−/H∞ residual generator robust over a polytope (Ding 2008, Sec. 8.4.2, (8.44)–(8.51)).

``hminus-hinf-polytopic``: robustness LMI (8.50) per vertex and the sensitivity condition in the
corrected vertex form of the Ch. 8 digest §1.9 [FIX] (the printed H− LMIs are infeasible), the book's
convexification with the sign fixed (Q2 = −P2), L = P2⁻¹Y and a fixed V: max γ1 (H− of f → r, a
vertex heuristic, digest §1.3) s.t. ‖(u, d) → r‖∞ < γ over the polytope.
"""

from __future__ import annotations

import math

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.registry import Method
from fdi_cli.design.robust_uncertain import (
    COMMON_OPTIONS,
    _common_checks,
    _kind_defect,
    _reference,
    _require_quadratic_stability,
    _scaled,
    _scaled_delta,
    _solvers,
    _stability_defect,
    plant_uncertainty,
)
from fdi_cli.errors import MethodNotApplicable, NumericsError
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
    if not plant.discrete:
        sv = np.linalg.svd(plant.Ff, compute_uv=False)
        if sv.size < plant.kf or sv[-1] <= 1e-10 * max(sv[0], 1e-300):
            return ("F_f lacks full column rank: the H− index of f → r over the whole axis is 0 (Sec. 8.4.2 needs "
                    "F_f injective)")
    return _stability_defect(plant, plant_uncertainty(plant))


def design_hminus_hinf_polytopic(plant, opts: dict) -> DesignResult:
    """Ding 2008, Sec. 8.4.2: robustness LMI (8.50) per vertex and the sensitivity condition in the
    corrected vertex form of the Ch. 8 digest §1.9 [FIX], convexified with Q2 = −P2 (the book's Q2 = P2
    is infeasible for a stable error system: its H− certificate is negative definite), L = P2⁻¹Y and a
    fixed V; maximise γ1² (vertex heuristic for H−, digest §1.3)."""
    import cvxpy as cp

    from fdi_cli.analysis.robust import I, Z, bmat, neg_def, symm
    from fdi_cli.design.unified import fdf_generator
    from fdi_cli.model.uncertainty import as_polytope
    from fdi_cli.numerics.lmi import solve, verify_definite
    from fdi_cli.numerics.zeros import balance

    reason = _hh_defect(plant)
    if reason:
        raise MethodNotApplicable("hminus-hinf-polytopic", reason)
    unc = plant_uncertainty(plant)
    poly = as_polytope(unc, plant)
    deltas = poly.deltas(plant)
    _require_quadratic_stability(plant, poly, opts, "hminus-hinf-polytopic")
    n, m, ku, kd, kf = plant.n, plant.m, plant.ku, plant.kd, plant.kf
    gamma = float(opts["gamma"])
    if opts.get("V", "opt") == "opt":
        from fdi_cli.design.unified import unified_defect

        if unified_defect(plant) is None:
            Vf = _reference(plant, {"reference": "unified"})[1]
        else:
            Vf = np.eye(m)
    else:
        Vf = np.eye(m)
    t = (balance(sum([np.abs(plant.A)] + [np.abs(d["A"]) for d in deltas]))[3] if opts.get("scale_states", True)
         else np.ones(n))
    ps = _scaled(plant, t)
    ds = [_scaled_delta(d, t) for d in deltas]
    A, B, C, Ed, Fd, Ef, Ff = ps.A, ps.B, ps.C, ps.Ed, ps.Fd, ps.Ef, ps.Ff
    P1 = cp.Variable((n, n), symmetric=True)
    P2 = cp.Variable((n, n), symmetric=True)
    Q1 = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((n, m))
    g1 = cp.Variable()
    sc = max(float(np.max(np.abs(M))) for M in (A, B, C, Ed, Ef, Ff) if M.size)
    mg = float(opts.get("lmi_tol", 1e-8)) * sc
    V = Vf
    discrete = plant.discrete
    if discrete:
        raise MethodNotApplicable("hminus-hinf-polytopic", "only the continuous-time form (8.50)/(8.51) is implemented")

    def hinf_rows(P1_, P2_, Y_, d):
        Ai, Bi, Ci, Di, Ei, Fi = d["A"], d["B"], d["C"], d["D"], d["Ed"], d["Fd"]
        X21 = P2_ @ Ai - Y_ @ Ci
        N24 = P2_ @ (Ed + Ei) - Y_ @ (Fd + Fi)
        return [[P1_ @ (A + Ai) + (A + Ai).T @ P1_, X21.T, P1_ @ (B + Bi), P1_ @ (Ed + Ei), (V @ Ci).T],
                [X21, P2_ @ A - Y_ @ C + (P2_ @ A - Y_ @ C).T, P2_ @ Bi - Y_ @ Di, N24, (V @ C).T],
                [(P1_ @ (B + Bi)).T, (P2_ @ Bi - Y_ @ Di).T, -gamma * I(ku), Z(ku, kd), (V @ Di).T],
                [(P1_ @ (Ed + Ei)).T, N24.T, Z(kd, ku), -gamma * I(kd), (V @ (Fd + Fi)).T],
                [V @ Ci, V @ C, V @ Di, V @ (Fd + Fi), -gamma * I(V.shape[0])]]

    def hminus_rows(Q1_, P2_, Y_, g_, d):
        Ai, Ci = d["A"], d["C"]
        Chat = np.hstack([V @ Ci, V @ C])
        # Q2 = −P2 (the book's Q2 = P2 ≻ 0 contradicts the H− LMI for a stable error system, whose
        # Thm 7.13 certificate X is negative definite; with Q2 = −P2, Q2 L = −Y stays linear)
        QA = bmat([[Q1_ @ (A + Ai), Z(n, n)], [-(P2_ @ Ai - Y_ @ Ci), -(P2_ @ A - Y_ @ C)]])
        QE = bmat([[Q1_ @ Ef], [-(P2_ @ Ef - Y_ @ Ff)]])
        Frf = V @ Ff
        return [[QA + QA.T + Chat.T @ Chat, QE + Chat.T @ Frf],
                [QE.T + Frf.T @ Chat, Frf.T @ Frf - g_ * I(kf)]]

    cons = [P1 >> mg * I(n), P2 >> mg * I(n), g1 >= 0]
    for d in ds:
        cons.append(neg_def(bmat(hinf_rows(P1, P2, Y, d)), mg))
        cons.append(symm(bmat(hminus_rows(Q1, P2, Y, g1, d))) >> mg * I(2 * n + kf))
    kappa = opts.get("L_bound")
    if kappa is not None:
        mu = cp.Variable()
        cons += [P2 >> mu * I(n), mu >= mg, symm(bmat([[P2, Y], [Y.T, float(kappa) ** 2 * mu * I(m)]])) >> 0]

    def verify():
        P1v, P2v, Q1v, Yv, gv = P1.value, P2.value, Q1.value, Y.value, float(g1.value)
        out = {"P1 ≻ 0": verify_definite(P1v, "P1 ≻ 0", 1), "P2 ≻ 0": verify_definite(P2v, "P2 ≻ 0", 1)}
        for i, d in enumerate(ds):
            out[f"(8.50) vertex {i}"] = verify_definite(bmat(hinf_rows(P1v, P2v, Yv, d)), f"(8.50) vertex {i}", -1)
            out[f"H− vertex {i}"] = verify_definite(bmat(hminus_rows(Q1v, P2v, Yv, gv, d)), f"H− vertex {i}", 1)
        return out

    try:
        res = solve(cp.Maximize(g1), cons, solvers=_solvers(opts),
                    what=f"Sec. 8.4.2 H−/H∞ design (8.50) + corrected (8.51), γ = {gamma:g}", verify=verify)
    except NumericsError as exc:
        raise NumericsError(f"{exc}. Possible causes: γ = {gamma:g} is too small for (8.50) with the structure "
                            "P = blkdiag(P1, P2), Q2 = P2 (try a larger gamma), or a vertex is not quadratically stable") \
            from None
    L = t[:, None] * np.linalg.solve(P2.value, Y.value)
    gen = fdf_generator(plant, L, V)
    checks = {"gamma": gamma, "gamma1_hminus_vertex": math.sqrt(max(float(g1.value), 0.0)), "solver": res.solver,
              "status": res.status, "lmi_margins": res.checks, "V_choice": opts.get("V", "opt")}
    more, warnings = _common_checks(plant, unc, gen, L, V, opts)
    checks.update(more)
    notes = ["Sec. 8.4.2 with Q2 = −P2 and a fixed V (conservative); the H− bound is a vertex heuristic "
             "(digest §1.3); ‖(u, d) → r‖∞ < γ is certified over the polytope by (8.50)"]
    names = tuple(f"r{i + 1}" for i in range(V.shape[0]))
    rg = ResidualGenerator(gen, "hminus-hinf-polytopic", opts, names, {"L": L, "V": V})
    return DesignResult(rg, checks=checks, warnings=warnings, notes=notes)


METHODS = [
    Method(
        name="hminus-hinf-polytopic",
        section="Ding 2008, Sec. 8.4.2, (8.44)–(8.51) (corrected H− form)",
        summary="max vertex H− of f → r subject to ‖(u, d) → r‖∞ < γ over a polytope (Q2 = P2, fixed V)",
        options=HH_OPTIONS,
        conditions="polytopic uncertainty; continuous time; F_f of full column rank; every vertex stable",
        applies=_hh_defect,
        design=design_hminus_hinf_polytopic,
        priority=0,
        uses_uncertainty=True,
    ),
]

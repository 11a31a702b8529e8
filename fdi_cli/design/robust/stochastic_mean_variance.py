"""Alternative FDF design for stochastically uncertain discrete-time plants (Ding 2008, Sec. 8.5, Alg. 8.4).

Plant (8.52)–(8.54) with zero-mean white parameters p_i(k) of variance σ_i², FDF (8.55)–(8.56)
``x̂(k+1) = A x̂ + B u + L(y − ŷ)``, ``r = V(y − ŷ)``; reference model: the discrete unified solution
(L_opt, V_opt) of Thm 7.18. Objectives (8.96)–(8.97), zero initial conditions:

* mean:      Σ_{j≤k} ‖r̄(j) − r_ref(j)‖² ≤ α² Σ_{j≤k} ‖[d; f](j)‖²
* variance:  Σ_{j≤k} σ_r²(j)          ≤ γ² Σ_{j≤k} ‖[u; d; f](j)‖²,   σ_r² = E‖r − r̄‖²

``stochastic-refmodel-alt``: (8.98) (discrete BRL in α-form for ξ = [ē; x_ref], P = blkdiag(P1, P2), Y = P1 L,
with P2 A_ref in block (2,4), corrected) and (8.101) corrected
(P̂ = blkdiag(P̄, I_kr) in the diagonal blocks, P1 A_i − Y C_i in the x-column of P̂Ñ_i) and, by default, a
correction for rigour: the extra block row ``[0, V C, 0, 0, 0]`` that accounts for trace(C_r0ᵀC_r0 E x_r x_rᵀ), which
the printed condition drops. With it both bounds above are rigorous (the mean bound is an H∞ bound, cross terms
included; the variance bound follows from W(k) = E x_rᵀ P̄ x_r, P̄ = blkdiag(P3, P1), and
E‖C_r0 x̃_r‖² ≤ E‖C_r0 x_r‖²). ``variance_lmi: book`` uses the printed (8.101); its γ is then *not* certified.

Algorithm: γ auto = (1 + gamma_slack) × the smallest γ for which (8.98) ∧ (8.101) is feasible (one SDP,
γ² enters linearly), then one SDP min α for that γ (α enters linearly); L = P1⁻¹Y.
The data (A_ref, E_d,ref, …) and the applicability check are those of Alg. 8.3 (:mod:`fdi_cli.design.robust.stochastic`).
"""

from __future__ import annotations

import math

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.registry import Method
from fdi_cli.design.robust.stochastic import CONDITIONS, Alg83Data, _defect, _solvers
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.spec.schema import F, Map, Num, Str

NAME = "stochastic-refmodel-alt"

OPTIONS = Map({
    "gamma": F(Num("γ of (8.97)/(8.101) (the accumulated-variance bound); auto: smallest feasible × "
                   "(1 + gamma_slack)", exclusive_minimum=0)),
    "gamma_slack": F(Num("relative slack on the smallest feasible γ when gamma is auto", minimum=0), default=0.2),
    "V": F(Str("post-filter V: opt (V_opt of the reference model), identity or free (free V needs a given gamma)",
               enum=["free", "opt", "identity"]), default="opt"),
    "variance_lmi": F(Str("corrected: (8.101) plus the C_r0 row (rigorous correction of Sec. 8.5, Alg. 8.4); book: the printed "
                          "(8.101) (γ not certified)", enum=["corrected", "book"]), default="corrected"),
    "solver": F(Str("SDP solver (auto: Clarabel, then SCS)", enum=["auto", "CLARABEL", "SCS"]), default="auto"),
    "lmi_tol": F(Num("strictness margin of the LMIs, relative to the data scale", exclusive_minimum=0), default=1e-9),
})


class Alg84Data(Alg83Data):
    """Data of (8.98) and (8.101); the reference model and the stochastic terms as in Alg. 8.3."""

    def blocks(self, P1, P2, P3, Y, V, alpha, gsq, corrected: bool = True):  # noqa: D102 - see class docstring
        """name -> (matrix, sign, strict); sign −1: ≺ 0, +1: ≻ 0. Works for numpy and cvxpy operands."""
        from fdi_cli.analysis.brl import I, Z, bmat

        p = self.p
        n, ku, kd, kf = p.n, p.ku, p.kd, p.kf
        A, B, C, Ed, Fd, Ef, Ff = p.A, p.B, p.C, p.Ed, p.Fd, p.Ef, p.Ff
        kr = self.kr
        N13, N15, N16 = P1 @ A - Y @ C, P1 @ Ed - Y @ Fd, P1 @ Ef - Y @ Ff
        N75, N76 = V @ Fd - self.Fdr, V @ Ff - self.Ffr
        # (8.98), order (ē, x_ref, ē, x_ref, d, f, r)
        R = [[-P1, Z(n, n), N13, Z(n, n), N15, N16, Z(n, kr)],
             [Z(n, n), -P2, Z(n, n), P2 @ self.Aref, P2 @ self.Edr, P2 @ self.Efr, Z(n, kr)],
             [N13.T, Z(n, n), -P1, Z(n, n), Z(n, kd), Z(n, kf), (V @ C).T],
             [Z(n, n), (P2 @ self.Aref).T, Z(n, n), -P2, Z(n, kd), Z(n, kf), -self.Cref.T],
             [N15.T, (P2 @ self.Edr).T, Z(kd, n), Z(kd, n), -alpha * I(kd), Z(kd, kf), N75.T],
             [N16.T, (P2 @ self.Efr).T, Z(kf, n), Z(kf, n), Z(kf, kd), -alpha * I(kf), N76.T],
             [Z(kr, n), Z(kr, n), V @ C, -self.Cref, N75, N76, -alpha * I(kr)]]
        out = {"(8.98)": (bmat(R), -1, True)}
        # (8.101), columns of N: (x, e, u, d, f); P̄ = blkdiag(P3, P1), P̂ = blkdiag(P̄, I_kr)
        k = ku + kd + kf
        Pbar = bmat([[P3, Z(n, n)], [Z(n, n), P1]])
        PN0 = bmat([[P3 @ A, Z(n, n), P3 @ B, P3 @ Ed, P3 @ Ef],
                    [Z(n, n), N13, Z(n, ku), N15, N16]])
        PNs = [bmat([[P3 @ t["A"], Z(n, n), P3 @ t["B"], P3 @ t["Ed"], Z(n, kf)],
                     [P1 @ t["A"] - Y @ t["C"], Z(n, n), P1 @ t["B"] - Y @ t["D"], P1 @ t["Ed"] - Y @ t["Fd"],
                      Z(n, kf)],
                     [V @ t["C"], Z(kr, n), V @ t["D"], V @ t["Fd"], Z(kr, kf)]]) for t, _ in self.terms]
        Phat = bmat([[Pbar, Z(2 * n, kr)], [Z(kr, 2 * n), I(kr)]])
        Ptg = bmat([[Pbar, Z(2 * n, k)], [Z(k, 2 * n), gsq * I(k)]])
        extra = [bmat([[Z(kr, n), V @ C, Z(kr, k)]])] if corrected else []
        l, h = len(PNs), 2 * n + kr
        cols = [PN0] + PNs + extra
        sizes = [2 * n] + [h] * l + [kr] * len(extra)
        diag = [Pbar] + [Phat / v for _, v in self.terms] + [I(kr)] * len(extra)
        rows = [[Ptg] + [c.T for c in cols]]
        for i, c in enumerate(cols):
            rows.append([c] + [(diag[i] if j == i else Z(sizes[i], sizes[j])) for j in range(len(cols))])
        out["(8.101) corrected" if corrected else "(8.101) book"] = (bmat(rows), 1, True)
        return out


def _solve84(data, opts, Vfix, gsq=None, corrected=True):
    """One SDP: min α for γ² = gsq, or (gsq None) min γ² with α free."""
    import cvxpy as cp

    from fdi_cli.analysis.brl import symm
    from fdi_cli.numerics.lmi import solve, verify_definite

    p = data.p
    n, m = p.n, p.m
    P1, P2, P3 = (cp.Variable((n, n), symmetric=True) for _ in range(3))
    Y = cp.Variable((n, m))
    V = cp.Variable((data.kr, m)) if Vfix is None else Vfix
    a = cp.Variable()
    g = cp.Variable() if gsq is None else float(gsq)
    sc = max(float(np.max(np.abs(M))) for M in (p.A, p.B, p.C, p.Ed, p.Ef, data.Aref) if M.size)
    mg = float(opts.get("lmi_tol", 1e-9)) * sc
    cons = [P1 >> mg * np.eye(n), P2 >> mg * np.eye(n), P3 >> mg * np.eye(n), a >= 0]
    for M, sign, strict in data.blocks(P1, P2, P3, Y, V, a, g, corrected).values():
        cons.append(sign * symm(M) >> (mg if strict else 0.0) * np.eye(M.shape[0]))
    obj = cp.Minimize(a) if gsq is not None else cp.Minimize(g)

    def val(x):
        return x if isinstance(x, (np.ndarray, float)) else np.asarray(x.value, float)

    def verify():
        vals = data.blocks(val(P1), val(P2), val(P3), val(Y), val(V), float(a.value), float(val(g)), corrected)
        out = {nm: verify_definite(M, nm, s) for nm, (M, s, _) in vals.items()}
        for nm, X in (("P1", P1), ("P2", P2), ("P3", P3)):
            out[nm] = verify_definite(val(X), nm, 1)
        return out

    what = "Alg. 8.4 LMIs (8.98), (8.101)" + (f", γ = {math.sqrt(gsq):.4g}" if gsq is not None else ", min γ")
    res = solve(obj, cons, solvers=_solvers(opts), what=what, verify=verify)
    return {"P1": val(P1), "P2": val(P2), "P3": val(P3), "Y": val(Y), "V": val(V), "alpha": float(a.value),
            "gsq": float(val(g)), "solver": res.solver, "status": res.status, "margins": res.checks}


def design_stochastic_refmodel_alt(plant, opts: dict) -> DesignResult:
    """Ding 2008, Alg. 8.4 ((8.98), (8.101)) corrected (P2 A_ref in (8.98); P̂ = blkdiag(P̄, I) and P1A_i − YC_i in the x-column of (8.101)); L = P1⁻¹Y."""
    from fdi_cli.analysis.robust import ms_stability
    from fdi_cli.design.common import reference_model
    from fdi_cli.design.optimal.unified import fdf_generator
    from fdi_cli.model.uncertainty import get_uncertainty

    reason = _defect(plant)
    if reason:
        raise MethodNotApplicable(NAME, reason)
    unc = get_uncertainty(plant)
    Lopt, Vopt, ref = reference_model(plant, {"reference": "auto"})
    data = Alg84Data(plant, unc, Lopt, Vopt)
    choice = opts.get("V", "opt")
    Vfix = Vopt if choice == "opt" else (np.eye(plant.m) if choice == "identity" else None)
    corrected = opts.get("variance_lmi", "corrected") != "book"
    g = opts.get("gamma")
    gmin = None
    if g is None:
        if Vfix is None:
            raise MethodNotApplicable(NAME, "V: free with an automatic γ drives V → 0 (r ≡ 0); give gamma or use "
                                            "V: opt / identity")
        try:
            gmin = math.sqrt(max(_solve84(data, opts, Vfix, None, corrected)["gsq"], 0.0))
        except NumericsError as exc:
            raise NumericsError(f"Alg. 8.4: (8.98), (8.101) infeasible for every γ (is the plant MS stable?): {exc}") from exc
        g = gmin * (1 + float(opts.get("gamma_slack", 0.2)))
    g = float(g)
    sol = _solve84(data, opts, Vfix, g * g, corrected)
    L = np.linalg.solve(sol["P1"], sol["Y"])
    V = sol["V"]
    gen = fdf_generator(plant, L, V)
    ms = ms_stability(plant.A, [t["A"] for t in unc.terms], unc.variances)
    checks = {"alpha": sol["alpha"], "gamma": g, "gamma_min": gmin, "gamma_certified": corrected,
              "P1": sol["P1"], "P2": sol["P2"], "P3": sol["P3"], "Y": sol["Y"], "solver": sol["solver"],
              "status": sol["status"], "lmi_margins": sol["margins"], "L_opt": Lopt, "V_opt": Vopt,
              "reference": ref, "ms_rho_plant": ms["rho"], "ms_lmi_consistent": ms.get("consistent"),
              "eig_A_minus_LC": [complex(z) for z in np.round(np.linalg.eigvals(plant.A - L @ plant.C), 10)],
              "L_norm": float(np.linalg.norm(L, 2))}
    notes = ["Alg. 8.4 bounds (zero initial state): Σ_{j≤k}‖r̄ − r_ref‖² ≤ α² Σ_{j≤k}‖[d; f]‖² (H∞, rigorous) and "
             "Σ_{j≤k} E‖r − r̄‖² ≤ γ² Σ_{j≤k}‖[u; d; f]‖²" + ("" if corrected else " (NOT certified: printed (8.101))"),
             "corrections of the printed LMIs: P2 A_ref in (8.98); P̂ = blkdiag(P̄, I) and P1A_i − YC_i in the x-column of "
             "(8.101)" + ("; extra C_r0 row for the state-covariance term" if corrected else "")]
    warnings = [] if corrected else ["variance_lmi: book — the printed (8.101) omits trace(C_r0ᵀC_r0 E x_r x_rᵀ); "
                                     "γ is not a certified bound"]
    from fdi_cli.design.robust.certificates import mean_square_certificate, postfilter_collapse

    coll, why = postfilter_collapse(plant, gen, V, Vopt)
    checks.update(coll)
    checks["mean_square_certificate"] = mean_square_certificate(
        "mean-square, accumulated (Ding 2008, Alg. 8.4): the accumulated mean tracking error to the reference "
        "residual (an H∞ bound of the mean error system) and the accumulated residual variance; not an H∞ bound of "
        "d → r", {"alpha": sol["alpha"], "gamma": g},
        "Σ_{j≤k}‖r̄(j) − r_ref(j)‖² ≤ α² Σ_{j≤k}‖[d; f](j)‖², Σ_{j≤k} E‖r(j) − r̄(j)‖² ≤ γ² Σ_{j≤k}‖[u; d; f](j)‖²",
        () if corrected else ("gamma",))
    warnings += [why] if why else []
    names = tuple(f"r{i + 1}" for i in range(V.shape[0]))
    rg = ResidualGenerator(gen, NAME, opts, names, {"L": L, "V": V, "L_opt": Lopt, "V_opt": Vopt})
    return DesignResult(rg, checks=checks, notes=notes, warnings=warnings)


METHODS = [
    Method(
        name=NAME,
        section="Ding 2008, Sec. 8.5, Alg. 8.4 ((8.96)–(8.101), corrected)",
        summary="FDF for stochastically uncertain DT plants: min α (accumulated mean tracking error to the unified "
                "reference) for a bound γ on the accumulated residual variance",
        options=OPTIONS,
        conditions=CONDITIONS,
        applies=_defect,
        design=design_stochastic_refmodel_alt,
        priority=0,
        uses_uncertainty=True,
    ),
]

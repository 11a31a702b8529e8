"""FDF design for stochastically uncertain discrete-time plants (Ding 2008, Sec. 8.5, Alg. 8.3).

Plant (8.52)–(8.54): x(k+1) = (A + Σ p_i A_i) x + (B + Σ p_i B_i) u + (E_d + Σ p_i E_i) d + E_f f,
y = (C + Σ p_i C_i) x + (D + Σ p_i D_i) u + (F_d + Σ p_i F_i) d + F_f f, p_i zero-mean white with
variance σ_i². FDF x̂(k+1) = A x̂ + B u + L(y − ŷ), r = V(y − ŷ).

``stochastic-refmodel`` (Alg. 8.3, LMIs (8.90)–(8.95) corrected (the printed LMIs have α2 for
α2² in (8.92), and P1 A_i − Y C_i in the **x**-column of P̄N_i in (8.93)): one SDP
min w1 α1² + w2 α2² for a given γ1 (auto: the smallest feasible γ1 by bisection, times 1 + slack),
with γ2² a variable, P = blkdiag(P1, P2) for ξ = [ē; x_ref], P̄ = blkdiag(P3, P1) for x_r = [x; e] and
L = P1⁻¹Y. The certified bounds (Thms 8.2, 8.3), stated rigorously (the book drops cross terms; a factor 2 restores them, 1 for the variance when V D_i = V F_i = 0):

* mean:      ‖r̄(k) − r_ref(k)‖² ≤ 2 (α1² Σ_{j<k} ‖[d; f](j)‖² + α2² ‖[d; f](k)‖²)
* variance:  σ_r²(k) ≤ c (γ1² Σ_{j<k} ‖[u; d; f](j)‖² + γ2² ‖[u; d; f](k)‖²),  c ∈ {1, 2}

for x(0) = x̂(0) = 0. ``stochastic-refmodel-alt`` (Alg. 8.4) is not delivered (see the issue report).
"""

from __future__ import annotations

import math

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.registry import Method
from fdi_cli.errors import MethodNotApplicable, NumericsError, SpecError
from fdi_cli.spec.schema import F, Map, Num, Str

OPTIONS = Map({
    "gamma1": F(Num("γ1 of (8.86)/(8.94) (the variance bound); auto: smallest feasible × (1 + gamma1_slack)",
                    exclusive_minimum=0)),
    "gamma1_slack": F(Num("relative slack on the smallest feasible γ1 when gamma1 is auto", minimum=0), default=0.2),
    "w1": F(Num("weight of α1² (state part of the mean tracking error)", minimum=0), default=1.0),
    "w2": F(Num("weight of α2² (feedthrough part)", minimum=0), default=1.0),
    "w3": F(Num("weight of γ2² (variance feedthrough part)", minimum=0), default=1e-3),
    "V": F(Str("post-filter V: opt (V_opt of the reference model, as in Ex. 8.3), identity or free (free V with "
               "an automatic γ1 drives V → 0, the degenerate r ≡ 0)", enum=["free", "opt", "identity"]), default="opt"),
    "solver": F(Str("SDP solver (auto: Clarabel, then fdi's interior-point method IPM, then SCS)",
                    enum=["auto", "CLARABEL", "IPM", "SCS"]), default="auto"),
    "lmi_tol": F(Num("strictness margin of the LMIs, relative to the data scale", exclusive_minimum=0), default=1e-9),
})


#: why the stochastic designs refuse a declared controller (Ding 2008, Sec. 3.6 with Sec. 8.5)
CLOSED_LOOP_REFUSAL = (
    "a controller is declared: Alg. 8.3/8.4 (LMIs (8.90)–(8.101)) need the plant of (8.52)–(8.54), affine in the white "
    "parameters p_i with u a known input uncorrelated with p_i(k). In the loop u = C_c x_c + D_c y carries "
    "p_i(k) C_i x(k) whenever the controller has a feedthrough D_c: the loop then has products p_i p_j (B_i D_c C_j, "
    "whose mean σ_i² B_i D_c C_i changes the mean dynamics) and is not of the form (8.52), so the book's LMIs do not "
    "apply; with a strictly proper controller the loop is affine in p_i, but that substitution (x → [x; x_c]) is not "
    "implemented. refmodel-polytopic, refmodel-normbounded and hminus-hinf-polytopic design on the closed loop")

CONDITIONS = ("stochastic uncertainty declared; discrete time; plant mean-square stable (Lemma 8.4); (C, A) "
              "detectable; no controller declared (the loop with a controller feedthrough is not of the form (8.52))")


def _solvers(opts):
    s = opts.get("solver", "auto")
    return ("CLARABEL", "SCS") if s in (None, "auto") else (s,)


def _defect(plant) -> str | None:
    from fdi_cli.analysis.robust import ms_stability
    from fdi_cli.design.observer_parity.fdf import detectability_defect
    from fdi_cli.model.uncertainty import get_uncertainty

    try:
        unc = get_uncertainty(plant)
    except SpecError as exc:
        return f"the declared uncertainty is invalid: {exc}"
    if unc is None:
        return "no model uncertainty is declared (spec key uncertainty: stochastic)"
    if unc.kind == "multimodel":
        from fdi_cli.model.uncertainty import MULTIMODEL_REFUSAL

        return MULTIMODEL_REFUSAL
    if unc.kind != "stochastic":
        return f"the declared uncertainty is {unc.kind}; this method needs stochastic"
    if not plant.discrete:
        return "Alg. 8.3 is for discrete-time plants (discretise the plant, plant.domain: discrete)"
    if plant.m == 0:
        return "the plant has no outputs"
    if plant.meta.get("controller") is not None:
        return CLOSED_LOOP_REFUSAL
    det = detectability_defect(plant.A, plant.C, True)
    if det:
        return det
    ms = ms_stability(plant.A, [t["A"] for t in unc.terms], unc.variances, lmi=False)
    if not ms["stable"]:
        return (f"the plant is not mean-square stable (Lemma 8.4: ρ(A⊗A + Σσ_i²A_i⊗A_i) = {ms['rho']:.4g} ≥ 1); "
                "Alg. 8.3 assumes MS stability")
    return None


class Alg83Data:
    """Data of (8.90)–(8.95) for a plant, its stochastic terms and the reference model (L_opt, V_opt)."""

    def __init__(self, plant, unc, Lopt, Vopt):
        self.p, self.unc = plant, unc
        A, C, Ed, Fd, Ef, Ff = plant.A, plant.C, plant.Ed, plant.Fd, plant.Ef, plant.Ff
        self.Aref, self.Edr, self.Efr = A - Lopt @ C, Ed - Lopt @ Fd, Ef - Lopt @ Ff
        self.Cref, self.Fdr, self.Ffr = Vopt @ C, Vopt @ Fd, Vopt @ Ff
        self.terms = [(t, v) for t, v in zip(unc.terms, unc.variances) if v > 0]
        self.kr = Vopt.shape[0]

    def feedthrough_uncertain(self, V) -> bool:
        return any(np.any(V @ t["D"]) or np.any(V @ t["Fd"]) for t, _ in self.terms)

    def blocks(self, P1, P2, P3, Y, V, a1, a2, g1sq, g2):
        """name -> (matrix, sign, strict) of (8.90)–(8.95); sign +1: ≻/⪰ 0, −1: ≺/⪯ 0."""
        from fdi_cli.analysis.brl import I, Z, bmat

        p = self.p
        n, ku, kd, kf = p.n, p.ku, p.kd, p.kf
        A, B, C, Ed, Fd, Ef, Ff = p.A, p.B, p.C, p.Ed, p.Fd, p.Ef, p.Ff
        kr = self.kr
        X13 = P1 @ A - Y @ C
        X15, X16 = P1 @ Ed - Y @ Fd, P1 @ Ef - Y @ Ff
        R = [[P1, Z(n, n), X13, Z(n, n), X15, X16],
             [Z(n, n), P2, Z(n, n), P2 @ self.Aref, P2 @ self.Edr, P2 @ self.Efr],
             [X13.T, Z(n, n), P1, Z(n, n), Z(n, kd), Z(n, kf)],
             [Z(n, n), (P2 @ self.Aref).T, Z(n, n), P2, Z(n, kd), Z(n, kf)],
             [X15.T, (P2 @ self.Edr).T, Z(kd, n), Z(kd, n), I(kd), Z(kd, kf)],
             [X16.T, (P2 @ self.Efr).T, Z(kf, n), Z(kf, n), Z(kf, kd), I(kf)]]
        out = {"(8.90)": (bmat(R), 1, True)}
        out["(8.91)"] = (bmat([[P1, Z(n, n), (V @ C).T], [Z(n, n), P2, -self.Cref.T],
                               [V @ C, -self.Cref, a1 * I(kr)]]), 1, False)
        N2d, N2f = V @ Fd - self.Fdr, V @ Ff - self.Ffr
        out["(8.92) corrected α2²"] = (bmat([[I(kd), Z(kd, kf), N2d.T], [Z(kf, kd), I(kf), N2f.T],
                                          [N2d, N2f, a2 * I(kr)]]), 1, False)
        # (8.93): columns of N: (x, e, u, d, f); P̄ = blkdiag(P3, P1)
        Pbar = bmat([[P3, Z(n, n)], [Z(n, n), P1]])
        PN0 = bmat([[P3 @ A, Z(n, n), P3 @ B, P3 @ Ed, P3 @ Ef],
                    [Z(n, n), X13, Z(n, ku), X15, X16]])
        PNs = []
        for t, _ in self.terms:
            PNs.append(bmat([[P3 @ t["A"], Z(n, n), P3 @ t["B"], P3 @ t["Ed"], Z(n, kf)],
                             [P1 @ t["A"] - Y @ t["C"], Z(n, n), P1 @ t["B"] - Y @ t["D"], P1 @ t["Ed"] - Y @ t["Fd"],
                              Z(n, kf)]]))
        k = ku + kd + kf
        l = len(PNs)
        Ptil = bmat([[Pbar, Z(2 * n, k)], [Z(k, 2 * n), I(k)]])
        rows = [[-Ptil, PN0.T] + [PN.T for PN in PNs]]
        rows.append([PN0, -Pbar] + [Z(2 * n, 2 * n)] * l)
        for i, (PN, (_, v)) in enumerate(zip(PNs, self.terms)):
            rows.append([PN, Z(2 * n, 2 * n)] + [(-Pbar / v if j == i else Z(2 * n, 2 * n)) for j in range(l)])
        out["(8.93) corrected x-column"] = (bmat(rows), -1, True)
        # (8.94)
        Cr0 = bmat([[Z(kr, n), V @ C]])
        Crs = [bmat([[V @ t["C"], Z(kr, n)]]) for t, _ in self.terms]
        rows = [[-g1sq * Pbar, Cr0.T] + [Cr.T for Cr in Crs]]
        rows.append([Cr0, -I(kr)] + [Z(kr, kr)] * l)
        for i, (Cr, (_, v)) in enumerate(zip(Crs, self.terms)):
            rows.append([Cr, Z(kr, kr)] + [(-I(kr) / v if j == i else Z(kr, kr)) for j in range(l)])
        out["(8.94)"] = (bmat(rows), -1, False)
        # (8.95)
        if l:
            Trs = [bmat([[V @ t["D"], V @ t["Fd"], Z(kr, kf)]]) for t, _ in self.terms]
            rows = [[-g2 * I(k)] + [T.T for T in Trs]]
            for i, (T, (_, v)) in enumerate(zip(Trs, self.terms)):
                rows.append([T] + [(-I(kr) / v if j == i else Z(kr, kr)) for j in range(l)])
            out["(8.95)"] = (bmat(rows), -1, False)
        return out


#: the bisection on log γ1 stops when the bracket [lo, hi] has hi/lo below this ratio
GAMMA1_RATIO = 1.05
#: bracket of the smallest-γ1 bisection
GAMMA1_BRACKET = (1e-3, 1e3)
#: step down from the top of the bracket when no verified point exists there
GAMMA1_STEP_DOWN = 10.0 ** 0.5
#: bisection steps on the weight θ of the minimising (unverified) point in θ·x_opt + (1 − θ)·x_feas
BLEND_STEPS = 10
#: the variables of (8.90)–(8.95) (γ1 is a datum: the LMIs are affine in these for a fixed γ1)
_VARS = ("P1", "P2", "P3", "Y", "V", "a1", "a2", "g2")


def _cascade(opts, refine: bool = False) -> tuple:
    """Solver order: auto is Clarabel, then fdi's interior-point method (:mod:`fdi_cli.numerics.sdp`), then SCS; a
    bisection step (``refine``) leaves out the first-order SCS, whose points rarely pass the re-verification."""
    from fdi_cli.numerics.lmi import IPM, interior_point

    s = opts.get("solver", "auto")
    order = ("CLARABEL", IPM, "SCS") if s in (None, "auto") else (s,)
    return interior_point(order) if refine else order


def _verify_point(data, g1sq, x) -> dict:
    """Re-evaluate (8.90)–(8.95) and P1, P2, P3 ≻ 0 with numpy at the point ``x``; NumericsError names a failure."""
    from fdi_cli.numerics.lmi import verify_definite

    vals = data.blocks(x["P1"], x["P2"], x["P3"], x["Y"], x["V"], x["a1"], x["a2"], g1sq, x["g2"])
    out = {nm: verify_definite(M, nm, s) for nm, (M, s, _) in vals.items()}  # rtol: defaults["lmi_verify_rtol"]
    for nm in ("P1", "P2", "P3"):
        out[nm] = verify_definite(x[nm], nm, 1)
    return out


def _solve83(data, g1sq, opts, Vfix, objective=True, solvers=None):
    """One SDP of Alg. 8.3 at a fixed γ1: (point, checks, solver) on success, else NumericsError.

    Every point a solver returns (optimal or inaccurate) is kept in ``candidates`` (the NumericsError carries them as
    ``exc.candidates``), so that a minimising point that misses the re-verification can still be blended with a
    verified one (:func:`_solve_at`)."""
    import cvxpy as cp

    from fdi_cli.analysis.brl import symm
    from fdi_cli.numerics.lmi import solve

    p = data.p
    n, m = p.n, p.m
    P1, P2, P3 = (cp.Variable((n, n), symmetric=True) for _ in range(3))
    Y = cp.Variable((n, m))
    V = cp.Variable((data.kr, m)) if Vfix is None else Vfix
    a1, a2, g2 = cp.Variable(), cp.Variable(), cp.Variable()
    sc = max(float(np.max(np.abs(M))) for M in (p.A, p.B, p.C, p.Ed, p.Ef, data.Aref) if M.size)
    mg = float(opts.get("lmi_tol", 1e-9)) * sc
    blocks = data.blocks(P1, P2, P3, Y, V, a1, a2, g1sq, g2)
    cons = [P1 >> mg * np.eye(n), P2 >> mg * np.eye(n), P3 >> mg * np.eye(n), g2 >= 0]
    for M, sign, strict in blocks.values():
        k = M.shape[0]
        cons.append(sign * symm(M) >> (mg if strict else 0.0) * np.eye(k))
    w1, w2, w3 = float(opts.get("w1", 1.0)), float(opts.get("w2", 1.0)), float(opts.get("w3", 1e-3))
    obj = cp.Minimize(w1 * a1 + w2 * a2 + w3 * g2) if objective else cp.Minimize(0)
    candidates = []

    def snapshot():
        return {nm: (X if isinstance(X, np.ndarray) else (np.asarray(X.value, float) if X.value is not None else None))
                for nm, X in zip(_VARS, (P1, P2, P3, Y, V, a1, a2, g2))}

    def verify():
        x = snapshot()
        if any(v is None for v in x.values()):
            raise NumericsError("the solver returned no values")
        candidates.append(x)
        return _verify_point(data, g1sq, x)

    try:
        res = solve(obj, cons, solvers=solvers or _cascade(opts), verify=verify,
                    what=f"Alg. 8.3 LMIs (8.90)–(8.95), γ1 = {math.sqrt(g1sq):.4g}")
    except NumericsError as exc:
        exc.candidates = candidates
        raise
    return candidates[-1], res.checks, res.solver


def _blend(data, g1sq, x_opt, x_feas):
    """Largest θ ∈ [0, 1] (bisection) with θ·x_opt + (1 − θ)·x_feas verified: for a fixed γ1 the LMIs are affine in
    the variables, so the verified point x_feas (θ = 0) stays feasible and θ moves it towards the minimiser."""
    def point(t):
        return {k: t * x_opt[k] + (1 - t) * x_feas[k] for k in _VARS}

    try:
        return point(1.0), _verify_point(data, g1sq, point(1.0)), 1.0
    except NumericsError:
        pass
    lo, hi, best = 0.0, 1.0, None
    for _ in range(BLEND_STEPS):
        t = (lo + hi) / 2
        try:
            best = (point(t), _verify_point(data, g1sq, point(t)), t)
            lo = t
        except NumericsError:
            hi = t
    return best


def _solve_at(data, g1, opts, Vfix, feasible=None):
    """A verified solution of (8.90)–(8.95) at γ1, or NumericsError when no verified point exists there.

    Order: the minimisation of w1 α1² + w2 α2² + w3 γ2² (solver cascade); if no solver's point passes the
    re-verification, the best verified blend of its point with a verified feasibility point (``feasible``, or one
    solved here); else that feasibility point itself. Returns (point, checks, solver, how)."""
    g1sq = g1 * g1
    try:
        x, checks, solver = _solve83(data, g1sq, opts, Vfix)
        return x, checks, solver, "minimised"
    except NumericsError as exc:
        cands, why = exc.candidates, str(exc)
    if feasible is None:
        x_feas, c_feas, s_feas = _solve83(data, g1sq, opts, Vfix, objective=False)
    else:
        x_feas, c_feas, s_feas = feasible
    for x_opt in cands:
        got = _blend(data, g1sq, x_opt, x_feas)
        if got is not None and got[2] > 0:
            x, checks, t = got
            return x, checks, s_feas, (f"blend θ = {t:.3g} of the minimising point (not verified itself: {why}) with "
                                       "a verified feasibility point")
    return x_feas, c_feas, s_feas, f"feasibility point (α1, α2, γ2 not minimised; the minimisation failed: {why})"


def _min_gamma1(data, opts, Vfix):
    """Smallest feasible γ1 by bisection on log γ1 (γ1² multiplies the variable P̄ in (8.94)); returns
    (γ1_min, its verified feasibility solution)."""
    lo, top = GAMMA1_BRACKET
    sols = {}

    def feasible(g, refine=True):
        try:
            sols[g] = _solve83(data, g * g, opts, Vfix, objective=False, solvers=_cascade(opts, refine=refine))
            return True
        except NumericsError:
            return False

    # the top of the bracket first, then steps of √10 downwards: a numerical failure at a large γ1 does not end the search
    hi = top
    while not feasible(hi, refine=hi < top):
        hi /= GAMMA1_STEP_DOWN
        if hi <= lo:
            raise NumericsError(f"Alg. 8.3: (8.90)–(8.95) infeasible for every γ1 in [{lo:g}, {top:g}] (is the plant "
                                "MS stable and the reference model stable?)")
    for _ in range(32):
        mid = math.sqrt(lo * hi)
        if feasible(mid):
            hi = mid
        else:
            lo = mid
        if hi / lo < GAMMA1_RATIO:
            break
    return hi, sols[hi]


def _gamma1_search(data, opts, Vfix):
    """γ1 used and a verified solution, monotone in γ1 (feasibility of (8.90)–(8.95) can only grow with γ1).

    The target is the given ``gamma1`` or γ1_min·(1 + gamma1_slack). When no verified point is found at the target
    (a numerical failure: the set is feasible there whenever it is at a smaller γ1), the search keeps the last
    verified γ1 and bisects between it and the failing value, so the design ends with the largest verified γ1 found
    below the target (a variance bound certified with a smaller γ1 also holds with the target). Returns (γ1, point,
    checks, solver, how, record)."""
    given = opts.get("gamma1")
    record = {"gamma1_requested": None if given is None else float(given), "gamma1_min": None}
    g1min, feas = None, None
    if given is None:
        g1min, feas = _min_gamma1(data, opts, Vfix)
        record["gamma1_min"] = g1min
        target = g1min * (1 + float(opts.get("gamma1_slack", 0.2)))
    else:
        target = float(given)
    record["gamma1_target"] = target
    try:
        x, checks, solver, how = _solve_at(data, target, opts, Vfix)
        record["gamma1_reason"] = "the target γ1"
        return target, x, checks, solver, how, record
    except NumericsError as exc:
        failed = str(exc)
    if g1min is None:
        g1min, feas = _min_gamma1(data, opts, Vfix)
        record["gamma1_min"] = g1min
    if g1min >= target:
        raise NumericsError(f"Alg. 8.3: (8.90)–(8.95) infeasible at the requested γ1 = {target:.4g} (the smallest "
                            f"feasible γ1 is {g1min:.4g}): {failed}")
    lo, hi, best = g1min, target, None
    while hi / lo >= GAMMA1_RATIO:
        mid = math.sqrt(lo * hi)
        try:
            best = (mid, *_solve_at(data, mid, opts, Vfix))
            lo = mid
        except NumericsError:
            hi = mid
    if best is None:
        best = (g1min, *_solve_at(data, g1min, opts, Vfix, feasible=feas))
    g1, x, checks, solver, how = best
    record["gamma1_reason"] = (f"no verified solution at the target γ1 = {target:.4g} ({failed}); γ1 = {g1:.4g} is "
                               f"the largest verified value found by bisection between the verified γ1_min = "
                               f"{g1min:.4g} and the target")
    return g1, x, checks, solver, how, record


def design_stochastic_refmodel(plant, opts: dict) -> DesignResult:
    """Ding 2008, Alg. 8.3 ((8.90)–(8.95)) corrected (α2² in (8.92); P1A_i − YC_i in the x-column of (8.93)); L = P1⁻¹Y."""
    from fdi_cli.analysis.robust import ms_stability
    from fdi_cli.design.common import reference_model
    from fdi_cli.design.optimal.unified import fdf_generator
    from fdi_cli.model.uncertainty import get_uncertainty

    reason = _defect(plant)
    if reason:
        raise MethodNotApplicable("stochastic-refmodel", reason)
    unc = get_uncertainty(plant)
    Lopt, Vopt, ref = reference_model(plant, {"reference": "auto"})
    data = Alg83Data(plant, unc, Lopt, Vopt)
    choice = opts.get("V", "opt")
    Vfix = Vopt if choice == "opt" else (np.eye(plant.m) if choice == "identity" else None)
    g1, sol, margins, solver, how, record = _gamma1_search(data, opts, Vfix)
    L = np.linalg.solve(sol["P1"], sol["Y"])
    V = sol["V"]
    gen = fdf_generator(plant, L, V)
    ms = ms_stability(plant.A, [t["A"] for t in unc.terms], unc.variances)
    c_var = 2.0 if data.feedthrough_uncertain(V) else 1.0
    checks = {"alpha1": math.sqrt(max(float(sol["a1"]), 0)), "alpha2": math.sqrt(max(float(sol["a2"]), 0)),
              "gamma1": g1, **record, "gamma2": math.sqrt(max(float(sol["g2"]), 0)), "P1": sol["P1"],
              "P2": sol["P2"], "P3": sol["P3"], "Y": sol["Y"], "solver": solver, "status": how,
              "lmi_margins": margins, "L_opt": Lopt, "V_opt": Vopt, "reference": ref,
              "ms_rho_plant": ms["rho"], "ms_lmi_consistent": ms.get("consistent"),
              "mean_bound_factor": 2.0, "variance_bound_factor": c_var,
              "eig_A_minus_LC": [complex(z) for z in np.round(np.linalg.eigvals(plant.A - L @ plant.C), 10)],
              "L_norm": float(np.linalg.norm(L, 2))}
    notes = ["Thm 8.2/8.3 bounds stated rigorously: ‖r̄ − r_ref‖² ≤ 2(α1² Σ‖[d; f]‖² + α2² ‖[d; f](k)‖²), "
             f"σ_r² ≤ {c_var:g}(γ1² Σ‖[u; d; f]‖² + γ2² ‖[u; d; f](k)‖²) (the book's proofs drop the cross terms)",
             "corrections of the printed LMIs: α2² in (8.92); P1A_i − YC_i in the x-column of (8.93)"]
    notes.append(f"γ1 = {g1:.4g}: {record['gamma1_reason']}; α1, α2, γ2: {how}")
    warnings = [] if g1 >= record["gamma1_target"] else [
        f"γ1 = {g1:.4g} used instead of the target {record['gamma1_target']:.4g}: {record['gamma1_reason']}"]
    from fdi_cli.design.robust.certificates import mean_square_certificate, postfilter_collapse

    coll, why = postfilter_collapse(plant, gen, V, Vopt)
    checks.update(coll)
    checks["mean_square_certificate"] = mean_square_certificate(
        "mean-square, per sample (Ding 2008, Thms 8.2–8.3): the mean tracking error to the reference residual and "
        "the residual variance; not an H∞ bound of d → r",
        {"alpha1": checks["alpha1"], "alpha2": checks["alpha2"], "gamma1": g1, "gamma2": checks["gamma2"],
         "mean_factor": 2.0, "variance_factor": c_var}, notes[0].partition(": ")[2])
    warnings += [why] if why else []
    names = tuple(f"r{i + 1}" for i in range(V.shape[0]))
    rg = ResidualGenerator(gen, "stochastic-refmodel", opts, names, {"L": L, "V": V, "L_opt": Lopt, "V_opt": Vopt})
    return DesignResult(rg, checks=checks, notes=notes, warnings=warnings)


METHODS = [
    Method(
        name="stochastic-refmodel",
        section="Ding 2008, Sec. 8.5, Thms 8.2–8.3, Alg. 8.3 ((8.90)–(8.95), corrected)",
        summary="FDF for stochastically uncertain DT plants: min mean tracking error to the unified reference, "
                "variance bounded (γ1, γ2)",
        options=OPTIONS,
        conditions=CONDITIONS,
        applies=_defect,
        design=design_stochastic_refmodel,
        priority=1,
        uses_uncertainty=True,
    ),
]

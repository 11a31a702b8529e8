"""LMI trade-off designs of the FDF gain L (Ding 2008, Sec. 7.9.3–7.9.4).

FDF r = y − ŷ (V = I, (7.190)–(7.192)): N̂_d = F_d + C(pI − A + LC)⁻¹(E_d − LF_d), N̂_f likewise.

* ``hinf-to-hminus-lmi`` — (7.259)–(7.261), NMI (7.264)/(7.266): maximise ‖N̂_f‖_− s.t. ‖N̂_d‖∞ < γ.
* ``h2-to-hminus`` — (7.244)–(7.246), NMI (7.257): maximise ‖N̂_f‖_− s.t.
  ‖C(pI − A + LC)⁻¹(E_d − LF_d)‖₂ < γ (the dynamic part, Remark 7.7).

Both NMIs are bilinear in (L, multipliers). They are solved by alternating LMIs
(Remark 7.12, "solve iteratively"):

1. L fixed → LMIs in the multipliers: the robustness multiplier (BRL (7.264) resp. the H2 Gramian bound
   A_LᵀP + PA_L + CᵀC ≺ 0, [[Q, B_LᵀP], [PB_L, P]] ≻ 0, tr Q < γ² of (7.257), written for the full L
   instead of L₂ + ΔL — the same set) at maximal slack, and the H− multiplier X (sign-indefinite) of
   Thm 7.13 maximising g = γ₁², in the corrected Schur form (F_fᵀF_f − g I);
2. multipliers fixed → an LMI in (L, g): every block is affine in L for fixed multipliers (CT). For a
   surjective N̂_f (k_f > m, Thm 7.13 case II) the term (E_f − LF_f)(E_f − LF_f)ᵀ is replaced by its
   linearisation at the current L, a lower bound (convex–concave step), so the step stays certified.

Step 2 keeps the current L feasible, so the certified g never decreases. The returned L is the iterate
(including the start) with the best *swept* H−/robustness trade-off; its indices are re-certified by the
LMIs of :mod:`fdi_cli.numerics.hminus` (H− by Thm 7.13, H∞ by the BRL Lemma 7.8) and by frequency sweeps.
The default start is the plain ``fdf`` gain (Riccati with the default filter weights), so the result is never
worse than it; the unified solution or Alg. 7.8 as start (``start``).
Local optima only (the book: "requires advanced nonlinear optimisation"). Continuous time only: the DT
forms (7.258)/(7.265)/(7.267) are not delivered.

* ``h2-to-h2`` — Thm 7.10 / Algs 7.6–7.7 (CT and DT) in a workable formulation (not in the book): the printed
  LMI problem is unbounded, so ΔL = L − L₂ is optimised directly with exact Lyapunov H2 costs.
"""

from __future__ import annotations

import math

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.optimal.unified import claimed_indices, fdf_generator, residual_models
from fdi_cli.design.registry import Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.stability import is_stable, on_boundary
from fdi_cli.numerics.statespace import SS
from fdi_cli.numerics.timedomain import TimeDomain
from fdi_cli.spec.schema import F, Map, Num, Str

#: bound on the multipliers (keeps the SDPs bounded)
MULT_BOUND = 1e6


# ---------------------------------------------------------------------------------------------
# applicability
# ---------------------------------------------------------------------------------------------
def hminus_defect(plant, method: str) -> str | None:
    """CT only; faults and disturbances declared; (C, A) detectable; F_f of full column (k_f ≤ m,
    Thm 7.13 I) / row (k_f > m, II) rank and no invariant zero of (A, E_f, C, F_f) on the jω axis
    (else ‖N̂_f‖_− = 0 for every L and the strict LMIs are infeasible)."""
    from fdi_cli.design.observer_parity.fdf import detectability_defect
    from fdi_cli.numerics.hminus import feedthrough_rank_condition
    from fdi_cli.numerics.zeros import invariant_zeros

    if plant.m == 0:
        return "the plant has no outputs"
    if plant.kf == 0:
        return "the plant has no additive faults"
    if plant.kd == 0:
        return "the plant has no unknown inputs d: nothing to trade off (use fdf)"
    if plant.discrete:
        return (f"{method} is implemented for continuous-time plants only (the DT NMIs (7.258)/(7.267) are not "
                "delivered) — use unified or hinf-to-hminus")
    det = detectability_defect(plant.A, plant.C, False)
    if det:
        return det
    case = "injective" if plant.kf <= plant.m else "surjective"
    ok, ratio = feedthrough_rank_condition(plant.Ff, case)
    if not ok:
        need = "full column rank" if case == "injective" else "full row rank"
        return (f"F_f lacks {need} (σ_min/σ_max = {ratio:.1e}): ‖N̂_f‖_− = 0 for every L (whole axis incl. ∞, "
                "Thm 7.13) — use unified or a finite-band index")
    z = invariant_zeros(plant.A, plant.Ef, plant.C, plant.Ff)
    rho = float(np.max(np.abs(np.linalg.eigvals(plant.A)))) if plant.n else 1.0
    bad = z[on_boundary(z, False, rho)] if z.size else z
    if bad.size:
        return (f"invariant zeros of (A, E_f, C, F_f) on the jω axis ({np.array2string(bad, precision=4)}): "
                "‖N̂_f‖_− = 0 for every L")
    return None


# ---------------------------------------------------------------------------------------------
# LMI blocks (work for numpy arrays and cvxpy expressions)
# ---------------------------------------------------------------------------------------------
def _bmat(rows, numeric: bool):
    if numeric:
        return np.block(rows)
    import cvxpy as cp

    return cp.bmat(rows)


def _brl(plant, L, Y, gam, numeric):
    """(7.264): [[A_LᵀY + YA_L, Y(E_d − LF_d), Cᵀ], [·, −γI, F_dᵀ], [C, F_d, −γI]] ≺ 0."""
    AL, BL, C, D = plant.A - L @ plant.C, plant.Ed - L @ plant.Fd, plant.C, plant.Fd
    k, m = plant.kd, plant.m
    return _bmat([[AL.T @ Y + Y @ AL, Y @ BL, C.T], [BL.T @ Y, -gam * np.eye(k), D.T],
                  [C, D, -gam * np.eye(m)]], numeric)


def _h2blocks(plant, L, P, Q, numeric):
    """(7.257) for the full L: A_LᵀP + PA_L + CᵀC ≺ 0 and [[Q, B_LᵀP], [PB_L, P]] ≻ 0 (tr Q < γ²)."""
    AL, BL, C = plant.A - L @ plant.C, plant.Ed - L @ plant.Fd, plant.C
    return AL.T @ P + P @ AL + C.T @ C, _bmat([[Q, BL.T @ P], [P @ BL, P]], numeric)


def _hminus_block(plant, L, X, g, numeric, Lref=None):
    """Thm 7.13 for N̂_f = (A − LC, E_f − LF_f, C, F_f): case I [[XA_L + A_LᵀX + CᵀC, XB_L + CᵀF_f],
    [·, F_fᵀF_f − gI]] ≻ 0; case II [[A_LX + XA_Lᵀ + B_LB_Lᵀ, XCᵀ + B_LF_fᵀ], [·, F_fF_fᵀ − gI]] ≻ 0 with
    B_LB_Lᵀ linearised at ``Lref`` when L is a variable (a lower bound: (B − B₀)(B − B₀)ᵀ ⪰ 0)."""
    AL, BL, C, D = plant.A - L @ plant.C, plant.Ef - L @ plant.Ff, plant.C, plant.Ff
    if plant.kf <= plant.m:
        k = plant.kf
        return _bmat([[X @ AL + AL.T @ X + C.T @ C, X @ BL + C.T @ D], [BL.T @ X + D.T @ C, D.T @ D - g * np.eye(k)]],
                     numeric)
    m = plant.m
    if Lref is None:
        BB = BL @ BL.T
    else:
        B0 = plant.Ef - Lref @ plant.Ff
        BB = B0 @ BL.T + BL @ B0.T - B0 @ B0.T
    return _bmat([[AL @ X + X @ AL.T + BB, X @ C.T + BL @ D.T], [C @ X + D @ BL.T, D @ D.T - g * np.eye(m)]], numeric)


def _scale(M) -> float:
    return max(1.0, float(np.linalg.norm(M, 2)))


def _symv(v) -> np.ndarray:
    v = np.asarray(v, float)
    return (v + v.T) / 2


# ---------------------------------------------------------------------------------------------
# step 1: multipliers for fixed L
# ---------------------------------------------------------------------------------------------
def hminus_multiplier(plant, L, what: str) -> tuple[float, np.ndarray]:
    """max g s.t. the Thm 7.13 block at L ≻ 0 (X sign-indefinite, bounded); verified with numpy."""
    import cvxpy as cp

    from fdi_cli.numerics.lmi import solve, sym, verify_definite

    n = plant.n
    X = cp.Variable((n, n), symmetric=True)
    g = cp.Variable()
    M = _hminus_block(plant, L, X, g, False)
    cons = [sym(M) >> defaults["lmi_margin"] * np.eye(M.shape[0]), X << MULT_BOUND * np.eye(n), X >> -MULT_BOUND * np.eye(n)]

    def verify():
        Mv = _hminus_block(plant, L, _symv(X.value), float(g.value), True)
        return {"hminus": verify_definite(Mv, f"{what}: H− block (Thm 7.13)", +1, scale=_scale(Mv))}

    solve(cp.Maximize(g), cons, what=f"{what}: H− multiplier LMI (Thm 7.13)", verify=verify)
    return float(g.value), _symv(X.value)


def robust_multiplier(plant, L, bound: float, kind: str, what: str) -> dict:
    """Robustness multiplier at L with maximal slack t ∈ (0, 1]: BRL (7.264) for ‖N̂_d‖∞ < bound
    (``kind='hinf'``) or the H2 Gramian bound of (7.257) for the dynamic part (``kind='h2'``)."""
    import cvxpy as cp

    from fdi_cli.numerics.lmi import solve, sym, verify_definite

    n = plant.n
    Y = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    cons = [Y >> t * np.eye(n), Y << MULT_BOUND * np.eye(n), t <= 1.0]
    if kind == "hinf":
        N = _brl(plant, L, Y, bound, False)
        cons.append(sym(N) << -t * np.eye(N.shape[0]))
        Q = None
    else:
        Q = cp.Variable((plant.kd, plant.kd), symmetric=True)
        G, S = _h2blocks(plant, L, Y, Q, False)
        cons += [sym(G) << -t * np.eye(n), sym(S) >> t * np.eye(S.shape[0]), cp.trace(Q) <= bound ** 2 - t]

    def verify():
        Yv = _symv(Y.value)
        out = {"Y": verify_definite(Yv, f"{what}: multiplier ≻ 0", +1, scale=_scale(Yv))}
        if kind == "hinf":
            Nv = _brl(plant, L, Yv, bound, True)
            out["brl"] = verify_definite(Nv, f"{what}: BRL (7.264)", -1, scale=_scale(Nv))
        else:
            Gv, Sv = _h2blocks(plant, L, Yv, _symv(Q.value), True)
            out["gramian"] = verify_definite(Gv, f"{what}: H2 Gramian inequality", -1, scale=_scale(Gv))
            out["trace_block"] = verify_definite(Sv, f"{what}: H2 trace block", +1, scale=_scale(Sv))
        return out

    res = solve(cp.Maximize(t), cons, what=f"{what}: robustness multiplier LMI", verify=verify)
    if float(t.value) <= 0:
        raise NumericsError(f"{what}: the robustness bound {bound:.6g} is not met by the current gain (slack "
                            f"{float(t.value):.2e})")
    return {"Y": _symv(Y.value), "slack": float(t.value), "checks": res.checks}


# ---------------------------------------------------------------------------------------------
# step 2: gain for fixed multipliers
# ---------------------------------------------------------------------------------------------
def gain_step(plant, Lk, Y, X, bound: float, kind: str, what: str) -> tuple[np.ndarray, float]:
    """max g over (L, g) with the multipliers fixed (all blocks affine in L); L_k is feasible."""
    import cvxpy as cp

    from fdi_cli.numerics.lmi import solve, sym, verify_definite

    n, m = plant.n, plant.m
    L = cp.Variable((n, m))
    g = cp.Variable()
    H = _hminus_block(plant, L, X, g, False, Lref=Lk)
    cons = [sym(H) >> defaults["lmi_margin"] * np.eye(H.shape[0]),
            cp.norm(L - Lk, "fro") <= 10.0 * (1.0 + float(np.linalg.norm(Lk)))]  # trust region
    Q = None
    if kind == "hinf":
        N = _brl(plant, L, Y, bound, False)
        cons.append(sym(N) << -defaults["lmi_margin"] * _scale(Y) * np.eye(N.shape[0]))
    else:
        Q = cp.Variable((plant.kd, plant.kd), symmetric=True)
        G, S = _h2blocks(plant, L, Y, Q, False)
        cons += [sym(G) << -defaults["lmi_margin"] * _scale(Y) * np.eye(n), sym(S) >> defaults["lmi_margin"] * np.eye(S.shape[0]),
                 cp.trace(Q) <= bound ** 2 * (1 - 1e-6)]

    def verify():
        Lv = np.asarray(L.value, float)
        Hv = _hminus_block(plant, Lv, X, float(g.value), True)
        out = {"hminus": verify_definite(Hv, f"{what}: H− block at the new L", +1, scale=_scale(Hv))}
        if kind == "hinf":
            Nv = _brl(plant, Lv, Y, bound, True)
            out["brl"] = verify_definite(Nv, f"{what}: BRL at the new L", -1, scale=_scale(Nv))
        else:
            Gv, Sv = _h2blocks(plant, Lv, Y, _symv(Q.value), True)
            out["gramian"] = verify_definite(Gv, f"{what}: H2 Gramian at the new L", -1, scale=_scale(Gv))
        return out

    solve(cp.Maximize(g), cons, what=f"{what}: gain LMI (multipliers fixed)", verify=verify)
    return np.asarray(L.value, float), float(g.value)


# ---------------------------------------------------------------------------------------------
# evaluation and the alternating loop
# ---------------------------------------------------------------------------------------------
def h2_dynamic(plant, L) -> float:
    """‖C(pI − A + LC)⁻¹(E_d − LF_d)‖₂ (Lyapunov), the H2 cost of (7.244)."""
    from fdi_cli.numerics.norms import h2_norm

    return h2_norm(SS(plant.A - L @ plant.C, plant.Ed - L @ plant.Fd, plant.C, np.zeros((plant.m, plant.kd))))


def evaluate(plant, L, kind: str) -> dict:
    """Swept indices of the FDF (L, V = I): robustness (‖N̂_d‖∞ or H2 of the dynamic part) and H−."""
    from fdi_cli.numerics.norms import hinf_norm, hminus_index

    if not is_stable(np.linalg.eigvals(plant.A - L @ plant.C), False):
        return {"stable": False}
    Nd, Nf = residual_models(plant, L, np.eye(plant.m))
    hm = hminus_index(Nf)
    rob = hinf_norm(Nd) if kind == "hinf" else h2_dynamic(plant, L)
    return {"stable": True, "hminus": hm, "robust": rob, "ratio": hm / rob if rob > 0 else math.inf}


def start_gains(plant, start: str) -> list[tuple[str, np.ndarray]]:
    """The plain fdf gain first (the baseline the design never falls below), then the requested start."""
    from fdi_cli.design.observer_parity.fdf import observer_gain

    out = [("fdf", observer_gain(plant, {})[0])]
    try:
        if start == "unified":
            from fdi_cli.design.optimal.unified import design_unified

            out.insert(0, ("unified", design_unified(plant, {}).generator.matrices["L"]))
        elif start == "alg78":
            from fdi_cli.design.optimal.hinf_hminus import design_hinf_to_hminus

            out.insert(0, ("alg78", design_hinf_to_hminus(plant, {}).generator.matrices["L"]))
        elif start == "h2_observer":
            from fdi_cli.design.optimal.h2 import design_h2_observer

            out.insert(0, ("h2_observer", design_h2_observer(plant, {}).generator.matrices["L"]))
    except (MethodNotApplicable, NumericsError):
        pass
    return out


def alternate(plant, L0, kind: str, gamma, iterations: int, tol: float, growth: float, what: str) -> dict:
    """Alternating LMIs from L0. ``gamma`` None: adaptive bound γ_k = (1 + growth)·robust(L_k); the
    returned iterate maximises H−/robustness (fixed γ: maximises H− among the iterates meeting γ)."""
    hist = []
    L = L0
    ev = evaluate(plant, L, kind)
    if not ev["stable"]:
        raise NumericsError(f"{what}: the start gain is not stabilising")
    hist.append({"L": L, **ev, "g_cert": None})
    stall = 0
    for _ in range(iterations):
        bound = gamma if gamma is not None else (1 + growth) * ev["robust"]
        if gamma is not None and ev["robust"] >= gamma:
            raise MethodNotApplicable(what, f"the start gain violates the robustness bound: {ev['robust']:.6g} ≥ "
                                      f"γ = {gamma:.6g} (raise gamma or choose another start)")
        try:
            g0, X = hminus_multiplier(plant, L, what)
            rob = robust_multiplier(plant, L, bound, kind, what)
            Lnew, g = gain_step(plant, L, rob["Y"], X, bound, kind, what)
        except NumericsError as exc:
            hist[-1]["stopped"] = str(exc)[:200]
            break
        evn = evaluate(plant, Lnew, kind)
        if not evn["stable"]:
            hist[-1]["stopped"] = "new gain not stabilising"
            break
        hist.append({"L": Lnew, **evn, "g_cert": g, "g_start": g0, "bound": bound})
        key = "ratio" if gamma is None else "hminus"
        rel = (evn[key] - ev[key]) / max(abs(ev[key]), 1e-300)
        L, ev = Lnew, evn
        stall = stall + 1 if rel < tol else 0
        if stall >= 2:
            break
    return {"history": hist}


def design_tradeoff(plant, opts: dict, method: str, kind: str) -> DesignResult:
    """Shared driver of hinf-to-hminus-lmi and h2-to-hminus (see the module docstring)."""
    from fdi_cli.numerics.hminus import hinf_lmi, hminus_lmi

    reason = hminus_defect(plant, method)
    if reason:
        raise MethodNotApplicable(method, reason)
    gamma = opts.get("gamma")
    gamma = float(gamma) if gamma is not None else None
    iters, tol = int(opts.get("iterations", 10)), float(opts.get("tolerance", 1e-3))
    default_start = "unified" if kind == "hinf" else "h2_observer"
    starts = start_gains(plant, opts.get("start") or default_start)
    runs = []
    for name, L0 in starts:
        try:
            res = alternate(plant, L0, kind, gamma, iters, tol, float(opts.get("growth", 0.05)), method)
        except MethodNotApplicable as exc:
            runs.append((name, None, exc.condition))
            continue
        runs.append((name, res, None))
    cands = [(name, h) for name, res, _ in runs if res for h in res["history"]
             if gamma is None or h["robust"] < gamma]
    if not cands:
        why = "; ".join(f"{n}: {e}" for n, _, e in runs if e)
        raise MethodNotApplicable(method, f"no start gain meets the robustness bound γ ({why})")
    key = "ratio" if gamma is None else "hminus"
    start_name, best = max(cands, key=lambda c: c[1][key])
    L = best["L"]
    V = np.eye(plant.m)
    gen = fdf_generator(plant, L, V)
    # re-certification of the returned design by the numerics LMIs (Thm 7.13, Lemma 7.8) and sweeps
    Nd, Nf = residual_models(plant, L, V)
    cert_h = hminus_lmi(Nf)
    checks = {"start": start_name, "iterations_run": {n: len(r["history"]) - 1 for n, r, _ in runs if r},
              "history": {n: [{"hminus": h["hminus"], "robust": h["robust"], "ratio": h["ratio"],
                               "g_certified": h["g_cert"]} for h in r["history"]] for n, r, _ in runs if r},
              "stopped": {n: r["history"][-1].get("stopped") for n, r, _ in runs if r and r["history"][-1].get("stopped")},
              "gamma": gamma, "lmi_hminus": cert_h["value"], "lmi_hminus_verification": cert_h["verification"],
              **claimed_indices(plant, L, V)}
    sw = checks["claimed_Sf_hminus"]
    if cert_h["value"] > sw * (1 + 1e-4) + 1e-12:
        raise NumericsError(f"{method}: the LMI-certified H− index {cert_h['value']:.6g} exceeds the swept value "
                            f"{sw:.6g}")
    checks["lmi_hminus_relative_gap"] = (sw - cert_h["value"]) / max(sw, 1e-300)
    if kind == "hinf":
        cert_d = hinf_lmi(Nd)
        checks["lmi_Rd_hinf"] = cert_d["value"]
        if cert_d["value"] < checks["claimed_Rd_hinf"] * (1 - 1e-4):
            raise NumericsError(f"{method}: the BRL bound {cert_d['value']:.6g} is below the swept ‖N̂_d‖∞ "
                                f"{checks['claimed_Rd_hinf']:.6g}")
        checks["lmi_Rd_relative_gap"] = (cert_d["value"] - checks["claimed_Rd_hinf"]) / checks["claimed_Rd_hinf"]
    else:
        h2 = h2_dynamic(plant, L)
        checks["claimed_h2_dynamic"] = h2
        checks["claimed_J_h2"] = sw / h2 if h2 > 0 else math.inf
    names = tuple(f"r{i + 1}" for i in range(plant.m))
    rg = ResidualGenerator(gen, method, opts, names, {"L": L, "V": V})
    sec = "(7.264)/(7.266)" if kind == "hinf" else "(7.257)"
    notes = [f"alternating LMIs for the NMI {sec} (Ding 2008, Sec. {'7.9.4' if kind == 'hinf' else '7.9.3'}): "
             "local optimum; the best iterate over the starts " + ", ".join(n for n, _ in starts) + " is returned",
             "indices are re-certified by the H− LMI (Thm 7.13)" + (" and the BRL (Lemma 7.8)" if kind == "hinf" else "")
             + " and by frequency sweeps"]
    warnings = []
    if start_name == "fdf" and len(starts) > 1:
        warnings.append(f"{method}: the iteration from {starts[0][0]} did not improve on the plain fdf gain")
    return DesignResult(rg, checks=checks, notes=notes, warnings=warnings)


def design_hinf_to_hminus_lmi(plant, opts: dict) -> DesignResult:
    """Ding 2008, Sec. 7.9.4, (7.259)–(7.261) with the NMI (7.264)/(7.266), alternating LMIs."""
    return design_tradeoff(plant, opts, "hinf-to-hminus-lmi", "hinf")


def design_h2_to_hminus(plant, opts: dict) -> DesignResult:
    """Ding 2008, Sec. 7.9.3, (7.244)–(7.246) with the NMI (7.257) (corrected (1,1) block F_fᵀF_f − γ₂²I,
    corrected), alternating LMIs (Remark 7.12)."""
    return design_tradeoff(plant, opts, "h2-to-hminus", "h2")


def _options(kind: str) -> Map:
    rob = "‖N̂_d‖∞ < γ (7.260)" if kind == "hinf" else "‖C(pI − A + LC)⁻¹(E_d − LF_d)‖₂ < γ (7.245)"
    starts = ["fdf", "unified", "alg78", "h2_observer"]
    return Map({
        "gamma": F(Num(f"robustness bound: {rob}; omitted: the H−/robustness ratio is maximised with an adaptive "
                       "bound", exclusive_minimum=0)),
        "iterations": F(Num("maximum number of alternating LMI steps", integer=True, minimum=0), default=10),
        "tolerance": F(Num("stop when the relative improvement stays below this twice", exclusive_minimum=0),
                       default=1e-3),
        "growth": F(Num("adaptive bound (no gamma): γ_k = (1 + growth)·robustness(L_k)", exclusive_minimum=0,
                        maximum=1), default=0.05),
        "start": F(Str(enum=starts, doc="start gain of the iteration (the plain fdf gain is always tried too)"),
                   default="unified" if kind == "hinf" else "h2_observer"),
    })


COND = ("continuous time; k_d > 0, k_f > 0; (C, A) detectable; F_f full column (k_f ≤ m) / row (k_f > m) rank; "
        "no invariant zeros of (A, E_f, C, F_f) on the jω axis")
METHODS = [
    Method(name="hinf-to-hminus-lmi", section="Ding 2008, Sec. 7.9.4, (7.259)–(7.267)",
           summary="H∞/H− trade-off FDF gain by alternating LMIs (NMI (7.266)), V = I",
           options=_options("hinf"), conditions=COND,
           applies=lambda p: hminus_defect(p, "hinf-to-hminus-lmi"), design=design_hinf_to_hminus_lmi, priority=2, aliases=("hinf_to_hminus_lmi",)),
    Method(name="h2-to-hminus", section="Ding 2008, Sec. 7.9.3, (7.244)–(7.258)",
           summary="H2/H− trade-off FDF gain by alternating LMIs (NMI (7.257)), V = I",
           options=_options("h2"), conditions=COND,
           applies=lambda p: hminus_defect(p, "h2-to-hminus"), design=design_h2_to_hminus, priority=2, aliases=("h2_to_hminus",),
           invariance="depends on the output units: V = I in the LMIs of (7.257) weighs the outputs as given"),
]


# ---------------------------------------------------------------------------------------------
# h2-to-h2 (Thm 7.10 with ΔL optimised directly, not in the book)
# ---------------------------------------------------------------------------------------------
def _h2_dyn_sq(A, B, C, discrete: bool) -> float:
    """‖C(pI − A)⁻¹B‖₂² = tr(BᵀW_oB), W_o the observability Gramian (∞ if A is not stable)."""
    domain = TimeDomain.of(discrete)
    if not domain.is_stable(np.linalg.eigvals(A)):
        return math.inf
    Wo = domain.lyapunov(A.T, C.T @ C)[0]
    return float(np.trace(B.T @ Wo @ B))


def _h2h2_defect(plant) -> str | None:
    """Thm 7.9 assumptions A1–A3 (for L₂) and declared faults."""
    from fdi_cli.design.optimal.h2 import _h2obs_defect

    if plant.kf == 0:
        return "the plant has no additive faults"
    return _h2obs_defect(plant)


def design_h2_to_h2(plant, opts: dict) -> DesignResult:
    """Ding 2008, Sec. 7.9.1, Thm 7.10 / Alg. 7.6 (CT), 7.7 (DT), in the workable formulation (b) of the
    The printed LMI problem (7.213)–(7.218) is unbounded (W only bounds the Gramian), so
    ΔL = L − L₂ is optimised directly (scipy SLSQP from ΔL = 0) with the *exact* H2 costs from Lyapunov
    equations: maximise ‖C(pI − A_L)⁻¹(E_f − LF_f)‖₂ s.t. ‖C(pI − A_L)⁻¹(E_d − LF_d)‖₂ ≤ γ, A_L = A − LC
    stable (the split (7.199) with γ₁ = γ² − tr(CXCᵀ) is this constraint when F_dF_dᵀ = I)."""
    from scipy.optimize import minimize

    from fdi_cli.design.optimal.h2 import design_h2_observer
    from fdi_cli.numerics.norms import h2_norm

    method = "h2-to-h2"
    reason = _h2h2_defect(plant)
    if reason:
        raise MethodNotApplicable(method, reason)
    try:
        L2 = design_h2_observer(plant, {}).generator.matrices["L"]
    except NumericsError as exc:
        raise MethodNotApplicable(method, f"Thm 7.9 (H2-optimal L₂) failed: {exc}") from None
    A, C, n, m, dt = plant.A, plant.C, plant.n, plant.m, plant.discrete

    def costs(x):
        L = L2 + x.reshape(n, m)
        AL = A - L @ C
        return _h2_dyn_sq(AL, plant.Ed - L @ plant.Fd, C, dt), _h2_dyn_sq(AL, plant.Ef - L @ plant.Ff, C, dt)

    d0, f0 = costs(np.zeros(n * m))
    h2min = math.sqrt(d0)
    gamma = opts.get("gamma")
    gamma = float(gamma) if gamma is not None else float(opts.get("gamma_factor", 1.2)) * h2min
    if gamma <= h2min * (1 + 1e-9):
        raise MethodNotApplicable(method, f"γ = {gamma:.6g} must exceed the H2 optimum tr(CXCᵀ)^½ = {h2min:.6g} "
                                  "(Thm 7.9): γ₁ = γ² − tr(CXCᵀ) ≤ 0")
    sf = max(f0, 1e-300)

    def obj(x):
        d, f = costs(x)
        return -f / sf if np.isfinite(f) and np.isfinite(d) else 1e6

    def con(x, margin=1e-6):
        d, _ = costs(x)
        return (gamma ** 2 * (1 - margin) - d) / gamma ** 2 if np.isfinite(d) else -1e6

    x = np.zeros(n * m)
    for _ in range(int(opts.get("restarts", 1))):
        r = minimize(obj, x, method="SLSQP", constraints=[{"type": "ineq", "fun": con}],
                     options={"maxiter": int(opts.get("iterations", 200)), "ftol": 1e-10})
        if con(r.x, 0.0) >= 0 and obj(r.x) <= obj(x):
            x = r.x
        last = r
    d, f = costs(x)
    if not (np.isfinite(d) and d <= gamma ** 2 * (1 + 1e-8)):
        x = np.zeros(n * m)  # fall back to L₂ (always feasible)
        d, f = costs(x)
    L = L2 + x.reshape(n, m)
    V = np.eye(m)
    gen = fdf_generator(plant, L, V)
    ts = plant.ts if dt else None
    AL = A - L @ C
    hd = h2_norm(SS(AL, plant.Ed - L @ plant.Fd, C, np.zeros((m, plant.kd)), ts))
    hf = h2_norm(SS(AL, plant.Ef - L @ plant.Ff, C, np.zeros((m, plant.kf)), ts))
    for a, b, nm in ((hd, math.sqrt(d), "disturbance"), (hf, math.sqrt(f), "fault")):
        if abs(a - b) > 1e-6 * max(a, b, 1e-300):
            raise NumericsError(f"{method}: {nm} H2 norm {a:.6g} differs from the Gramian value {b:.6g}")
    checks = {"L2": L2, "h2_optimum_tr_CXCt": h2min ** 2, "gamma": gamma, "gamma1": gamma ** 2 - h2min ** 2,
              "claimed_h2_dynamic_d": hd, "claimed_h2_dynamic_f": hf, "claimed_J_h2": hf / hd if hd > 0 else math.inf,
              "start_h2_dynamic_f": math.sqrt(f0), "optimizer": str(last.message), "dL_norm": float(np.linalg.norm(x)),
              "split_7_199_residual": (hd ** 2 - h2min ** 2 - _h2_dyn_sq(AL, x.reshape(n, m), C, dt))
              if np.allclose(plant.Fd @ plant.Fd.T, np.eye(m)) else None}
    rg = ResidualGenerator(gen, method, opts, tuple(f"r{i + 1}" for i in range(m)), {"L": L, "V": V, "dL": x.reshape(n, m)})
    notes = ["the LMIs of Thm 7.10 as printed are unbounded (W only bounds the Gramian and can be inflated); ΔL is "
             "optimised directly with the exact H2 costs from Lyapunov equations (not in the book); local optimum from ΔL = 0 (L = L₂ of Thm 7.9)",
             "H2 costs are those of the dynamic parts C(pI − A + LC)⁻¹(· − L·) (Remark 7.7)"]
    return DesignResult(rg, checks=checks, notes=notes)


METHODS.append(Method(
    name="h2-to-h2", section="Ding 2008, Sec. 7.9.1, Thm 7.10, Algs 7.6/7.7",
    summary="H2/H2 trade-off FDF gain L = L₂ + ΔL: max fault H2 s.t. disturbance H2 ≤ γ (exact costs)",
    options=Map({
        "gamma": F(Num("bound γ on ‖C(pI − A + LC)⁻¹(E_d − LF_d)‖₂ (> tr(CXCᵀ)^½)", exclusive_minimum=0)),
        "gamma_factor": F(Num("γ = factor·tr(CXCᵀ)^½ when gamma is omitted", exclusive_minimum=1), default=1.2),
        "iterations": F(Num("SLSQP iterations", integer=True, minimum=1), default=200),
        "restarts": F(Num("SLSQP restarts from the last point", integer=True, minimum=1), default=1),
    }),
    conditions="as h2-observer (Thm 7.9 A1–A3); additive faults declared",
    applies=lambda p: _h2h2_defect(p),
    design=design_h2_to_h2, priority=2, aliases=("h2_to_h2",)))

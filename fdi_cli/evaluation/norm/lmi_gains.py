"""Norm-based threshold gains by LMIs: nominal, norm-bounded and polytopic uncertainty (Ding 2008, Ch. 9).

Every gain is computed for the uncertain residual dynamics written as a linear fractional transformation
(:class:`fdi_cli.evaluation.norm.lft.LFT`, eqs. 9.21–9.22 and 9.35) or for the vertex systems of a polytope.
Each returns the smallest certified γ and re-verifies the LMI numerically and against the exact gains at
sampled Δ (:mod:`fdi_cli.evaluation.norm.gain_checks`); NumericsError if infeasible or not verified:

* :func:`l2_gain_lmi` / :func:`l2_gain_polytopic` — ‖r‖₂ < γ ‖w‖₂: Theorem 9.1 (9.34, continuous), Theorem 9.2
  (9.37, discrete), polytopic Theorems 9.3/9.4 (9.40/9.42, common P). Used by J_th,RMS,2 (Algs 9.1/9.2).
* :func:`peak_gain_lmi` / :func:`peak_gain_polytopic` — ‖r‖_peak < γ ‖w‖_peak: Theorem 9.5 (9.43–9.44) / 9.6
  (9.45–9.46) with the correction D_p F for the printed γ^{1/2} D_p F in (9.44), polytopic 9.7/9.8 (9.53–9.56);
  λ by a line search (grid + golden section). Used by J_th,peak,peak (Algs 9.3/9.4).
* :func:`peak2_gains_lmi` / :func:`peak2_gains_polytopic` — (γ1, γ2) with ‖r‖_peak < γ1 ‖w‖₂ + γ2 ‖w‖_peak:
  Theorem 9.9/9.10 (9.58–9.61) for the strictly proper part and (9.57) for the feedthrough; polytopic 9.11/9.12
  (9.67–9.70, with the corrected γ1² in (9.68)) and (9.66). γ2 is reported in the rigorous unit (a gain, √ of
  the book's squared bound); ``book_gamma2=True`` reproduces the book's linear use of the squared bound.
  Used by J_th,peak,2 (Algs 9.5/9.6).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from fdi_cli.errors import NumericsError
from fdi_cli.evaluation.norm.gain_checks import check_sampled, check_vertices, sampled_exact_max
from fdi_cli.evaluation.norm.lft import LFT, minimal_lft, reduce_lft, reduce_vertices
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.statespace import SS

# ---- LMI helpers ------------------------------------------------------------------------------------

def _Z(r, c):
    return np.zeros((r, c))


def _I(k):
    return np.eye(k)


def _solve_min(obj, cons, mats, what, solvers=("CLARABEL", "SCS")):
    """Solve; re-verify every LMI matrix (name, cvxpy expr, sign) numerically; return the objective."""
    from fdi_cli.numerics.lmi import solve, verify_definite

    def verify():
        out = {}
        for name, expr, sign, _strict in mats:
            M = np.asarray(expr.value, float)
            out[name] = verify_definite(M, name, sign, rtol=defaults["lmi_verify_rtol_coarse"])
        return out

    res = solve(obj, cons, solvers=solvers, what=what, verify=verify)
    return res


# ---- L2 gain (Thms 9.1–9.4) ---------------------------------------------------------------------------

def l2_gain_lmi(lft: LFT, margin: float = 1e-9) -> dict:
    """min γ with ‖r‖₂ < γ‖w‖₂ for all Δᵀ Δ ≤ I (Theorem 9.1 eq. 9.34 / Theorem 9.2 eq. 9.37).

    The S-procedure multiplier ε > 0 enters linearly, γ² is the objective: one SDP.
    """
    import cvxpy as cp

    L = minimal_lft(reduce_lft(lft))
    # output scaling: r → r/g0 with g0 the largest exact gain at sampled admissible Δ, so that the SDP
    # solves for γ/g0 = O(1). Without it a small gain (γ² ~ 1e-6, the DC motor's u channel) sits at the
    # level of the strictness margin and the solver tolerances: γ_u came out 0.00278 ("optimal_inaccurate")
    # against the exact robust gain 0.00159 (conservative, never unsafe: the certificate is re-verified).
    g0 = sampled_exact_max(L, "l2")
    so = 1.0 / g0 if g0 > 0 and math.isfinite(g0) else 1.0
    L = replace(L, C=L.C * so, Dw=L.Dw * so, Dp=L.Dp * so)
    n, nw, q, nr, p = L.n, L.nw, L.q, L.nr, L.p
    P = cp.Variable((n, n), symmetric=True)
    g = cp.Variable(nonneg=True)
    eps = cp.Variable(nonneg=True) if q else None
    cons = []
    Bt = np.hstack([L.Bw, L.Bp])  # inputs [w, φ]
    Dt = np.hstack([L.Dw, L.Dp])
    Nz = np.hstack([L.Cz, L.Dzw, _Z(p, q)])  # z in terms of [x, w, φ]
    Wd = cp.bmat([[g * _I(nw), _Z(nw, q)], [_Z(q, nw), eps * _I(q)]]) if q else g * _I(nw)
    cons.append(P >> margin * _I(n))
    if not L.discrete:
        M = cp.bmat([[L.A.T @ P + P @ L.A, P @ Bt], [(P @ Bt).T, -Wd]])
        if q:
            M = M + eps * (Nz.T @ Nz)
        CD = np.hstack([L.C, Dt])
        big = cp.bmat([[M, CD.T], [CD, -_I(nr)]])
    else:
        PA = P @ np.hstack([L.A, Bt])
        inner = -Wd
        if q:
            inner = inner + eps * (Nz[:, n:].T @ Nz[:, n:])
        inner = cp.bmat([[-P + (eps * (L.Cz.T @ L.Cz) if q else 0), (eps * (L.Cz.T @ Nz[:, n:]) if q else _Z(n, nw + q))],
                         [(eps * (Nz[:, n:].T @ L.Cz) if q else _Z(nw + q, n)), inner]])
        CD = np.hstack([L.C, Dt])
        big = cp.bmat([[-P, PA, _Z(n, nr)], [PA.T, inner, CD.T], [_Z(nr, n), CD, -_I(nr)]])
    big = (big + big.T) / 2
    cons.append(-big >> margin * _I(big.shape[0]))
    if q:
        cons.append(eps >= margin)
    what = ("Theorem 9.2 (9.37)" if L.discrete else "Theorem 9.1 (9.34)") if q else "bounded real lemma (Lemma 7.8/7.9)"
    res = _solve_min(cp.Minimize(g), cons, [("(9.34)/(9.37)", big, -1, True)], f"L2 gain: {what}")
    gamma = math.sqrt(max(float(g.value), 0.0)) / so
    check_sampled(lft, gamma, "l2")
    return {"gamma": gamma, "lmi": what, "solver": res.solver, "status": res.status,
            "margin": min(res.checks.values()) if res.checks else None,
            "eps": float(eps.value) if q else None, "output_scaling": so}


def l2_gain_polytopic(vertices: list[SS], margin: float = 1e-9) -> dict:
    """min γ over a common P for every vertex (Theorem 9.3 eq. 9.40 / Theorem 9.4 eq. 9.42, γ-form)."""
    import cvxpy as cp

    vs = reduce_vertices(vertices)
    n = vs[0].n
    P = cp.Variable((n, n), symmetric=True)
    g = cp.Variable(nonneg=True)
    cons = [P >> margin * _I(n)]
    mats = []
    for i, v in enumerate(vs):
        nw, nr = v.n_inputs, v.n_outputs
        if not v.discrete:
            M = cp.bmat([[v.A.T @ P + P @ v.A, P @ v.B, v.C.T], [(P @ v.B).T, -g * _I(nw), v.D.T],
                         [v.C, v.D, -g * _I(nr)]])
        else:
            M = cp.bmat([[-P, P @ v.A, P @ v.B, _Z(n, nr)], [(P @ v.A).T, -P, _Z(n, nw), v.C.T],
                         [(P @ v.B).T, _Z(nw, n), -g * _I(nw), v.D.T], [_Z(nr, n), v.C, v.D, -g * _I(nr)]])
        M = (M + M.T) / 2
        cons.append(-M >> margin * _I(M.shape[0]))
        mats.append((f"vertex {i + 1}", M, -1, True))
    what = "Theorem 9.4 (9.42)" if vs[0].discrete else "Theorem 9.3 (9.40)"
    res = _solve_min(cp.Minimize(g), cons, mats, f"polytopic L2 gain: {what}")
    gamma = float(g.value)
    check_vertices(vertices, gamma, "l2")
    return {"gamma": gamma, "lmi": what, "solver": res.solver, "status": res.status, "vertices": len(vs)}



# ---- peak-to-peak (Thms 9.5–9.8) --------------------------------------------------------------------------

def _peak_fixed_lambda(L: LFT, lam: float, margin: float):
    import cvxpy as cp

    n, nw, q, nr, p = L.n, L.nw, L.q, L.nr, L.p
    P = cp.Variable((n, n), symmetric=True)
    mu = cp.Variable(nonneg=True)
    gam = cp.Variable(nonneg=True)
    cons = [P >> margin * _I(n)]
    Nz = np.hstack([L.Cz, L.Dzw])
    e1 = cp.Variable(nonneg=True) if q else None
    e2 = cp.Variable(nonneg=True) if q else None
    if not L.discrete:
        M1 = cp.bmat([[L.A.T @ P + P @ L.A + lam * P, P @ L.Bw] + ([P @ L.Bp] if q else []),
                      [(P @ L.Bw).T, -mu * _I(nw)] + ([_Z(nw, q)] if q else [])]
                     + ([[(P @ L.Bp).T, _Z(q, nw), -e1 * _I(q)]] if q else []))
        if q:
            NN = np.hstack([Nz, _Z(p, q)])
            M1 = M1 + e1 * (NN.T @ NN)
        M1 = (M1 + M1.T) / 2
        c1 = -M1 >> margin * _I(M1.shape[0])
        s1 = ("(9.43)", M1, -1)
    else:
        M1 = cp.bmat([[P, P @ L.A, P @ L.Bw] + ([P @ L.Bp] if q else []),
                      [(P @ L.A).T, (1 - lam) * P, _Z(n, nw)] + ([_Z(n, q)] if q else []),
                      [(P @ L.Bw).T, _Z(nw, n), mu * _I(nw)] + ([_Z(nw, q)] if q else [])]
                     + ([[(P @ L.Bp).T, _Z(q, n), _Z(q, nw), e1 * _I(q)]] if q else []))
        if q:
            NN = np.hstack([_Z(p, n), Nz, _Z(p, q)])
            M1 = M1 - e1 * (NN.T @ NN)
        M1 = (M1 + M1.T) / 2
        c1 = M1 >> margin * _I(M1.shape[0])
        s1 = ("(9.45)", M1, 1)
    R = cp.bmat([[lam * P, _Z(n, nw)], [_Z(nw, n), (gam - mu) * _I(nw)]])
    CD = np.hstack([L.C, L.Dw])
    if q:
        R = R - e2 * (Nz.T @ Nz)
        M2 = cp.bmat([[gam * _I(nr), CD, L.Dp], [CD.T, R, _Z(n + nw, q)], [L.Dp.T, _Z(q, n + nw), e2 * _I(q)]])
    else:
        M2 = cp.bmat([[gam * _I(nr), CD], [CD.T, R]])
    M2 = (M2 + M2.T) / 2
    cons += [c1, M2 >> 0]
    if q:
        cons += [e1 >= margin, e2 >= margin]
    return cp.Minimize(gam), cons, [(s1[0], s1[1], s1[2], True), ("(9.44)/(9.46)", M2, 1, False)], gam


def _peak_fixed_lambda_poly(vs, lam, margin):
    import cvxpy as cp

    n = vs[0].n
    P = cp.Variable((n, n), symmetric=True)
    mu = cp.Variable(nonneg=True)
    gam = cp.Variable(nonneg=True)
    cons = [P >> margin * _I(n)]
    mats = []
    for i, v in enumerate(vs):
        nw, nr = v.n_inputs, v.n_outputs
        if not v.discrete:
            M1 = cp.bmat([[v.A.T @ P + P @ v.A + lam * P, P @ v.B], [(P @ v.B).T, -mu * _I(nw)]])
            M1 = (M1 + M1.T) / 2
            cons.append(-M1 >> margin * _I(M1.shape[0]))
            mats.append((f"(9.53) vertex {i + 1}", M1, -1, True))
        else:
            M1 = cp.bmat([[P, P @ v.A, P @ v.B], [(P @ v.A).T, (1 - lam) * P, _Z(n, nw)],
                          [(P @ v.B).T, _Z(nw, n), mu * _I(nw)]])
            M1 = (M1 + M1.T) / 2
            cons.append(M1 >> margin * _I(M1.shape[0]))
            mats.append((f"(9.55) vertex {i + 1}", M1, 1, True))
        M2 = cp.bmat([[lam * P, _Z(n, nw), v.C.T], [_Z(nw, n), (gam - mu) * _I(nw), v.D.T], [v.C, v.D, gam * _I(nr)]])
        M2 = (M2 + M2.T) / 2
        cons.append(M2 >> 0)
        mats.append((f"(9.54) vertex {i + 1}", M2, 1, False))
    return cp.Minimize(gam), cons, mats, gam


def _lambda_range(A_list, discrete):
    if discrete:
        rho = max(float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0 for A in A_list)
        return 1e-4, max(1.0 - rho ** 2, 2e-4) * 0.999
    a = min(float(np.min(-np.linalg.eigvals(A).real)) if A.size else 1.0 for A in A_list)
    return 1e-4 * a, 2 * a * 0.999


def _line_search(f, lo, hi, grid: int = 12, golden: int = 14):
    """min over λ of f(λ) (inf when infeasible): log grid, then golden section around the best point."""
    lams = np.geomspace(lo, hi, grid)
    vals = np.array([f(x) for x in lams])
    if not np.isfinite(vals).any():
        raise NumericsError(f"peak-to-peak LMI infeasible for every λ in [{lo:.3g}, {hi:.3g}] (Lemma 9.2/Thm 9.5 "
                            "line search): the residual dynamics are not (robustly) stable")
    k = int(np.nanargmin(vals))
    a = lams[max(k - 1, 0)]
    b = lams[min(k + 1, grid - 1)]
    best = (vals[k], lams[k])
    gr = (math.sqrt(5) - 1) / 2
    x1, x2 = b - gr * (b - a), a + gr * (b - a)
    f1, f2 = f(x1), f(x2)
    for _ in range(golden):
        if f1 < f2:
            b, x2, f2 = x2, x1, f1
            x1 = b - gr * (b - a)
            f1 = f(x1)
        else:
            a, x1, f1 = x1, x2, f2
            x2 = a + gr * (b - a)
            f2 = f(x2)
        for fv, xv in ((f1, x1), (f2, x2)):
            if fv < best[0]:
                best = (fv, xv)
    return best


def peak_gain_lmi(lft: LFT, margin: float = 1e-9, grid: int = 12, golden: int = 12) -> dict:
    """min γ with ‖r‖_peak < γ‖w‖_peak for all Δ (Lemma 9.2, Theorems 9.5/9.6 with the D_p F correction).

    λ (bilinear with P) is fixed per SDP and found by a line search over its feasible range
    (0, 2 min|Re λ(A)|) continuous or (0, 1 − ρ(A)²) discrete. Solver errors count as infeasible.
    """
    from fdi_cli.numerics.lmi import solve, verify_definite

    L = reduce_lft(lft)
    lo, hi = _lambda_range([L.A], L.discrete)

    def f(lam):
        obj, cons, mats, gam = _peak_fixed_lambda(L, lam, margin)
        try:
            solve(obj, cons, what="peak LMI", verify=lambda: {m[0]: verify_definite(np.asarray(m[1].value), m[0], m[2], defaults["lmi_verify_rtol_coarse"])
                                                              for m in mats})
        except NumericsError:
            return math.inf
        return float(gam.value)

    gamma, lam = _line_search(f, lo, hi, grid, golden)
    check_sampled(lft, gamma, "peak")
    what = "Theorem 9.6 (9.45)-(9.46)" if L.discrete else "Theorem 9.5 (9.43)-(9.44), D_p F correction"
    if not L.q:
        what = "Lemma 9.2 (peak-to-peak LMI)" + (" , discrete form" if L.discrete else "")
    return {"gamma": float(gamma), "lambda": float(lam), "lmi": what, "lambda_range": [lo, hi]}


def peak_gain_polytopic(vertices: list[SS], margin: float = 1e-9, grid: int = 12, golden: int = 12) -> dict:
    """Polytopic peak-to-peak bound: Theorems 9.7/9.8 (9.53–9.56), common P, λ, μ; λ by line search."""
    from fdi_cli.numerics.lmi import solve, verify_definite

    vs = reduce_vertices(vertices)
    lo, hi = _lambda_range([v.A for v in vs], vs[0].discrete)

    def f(lam):
        obj, cons, mats, gam = _peak_fixed_lambda_poly(vs, lam, margin)
        try:
            solve(obj, cons, what="peak LMI", verify=lambda: {m[0]: verify_definite(np.asarray(m[1].value), m[0], m[2], defaults["lmi_verify_rtol_coarse"])
                                                              for m in mats})
        except NumericsError:
            return math.inf
        return float(gam.value)

    gamma, lam = _line_search(f, lo, hi, grid, golden)
    check_vertices(vertices, gamma, "peak")
    return {"gamma": float(gamma), "lambda": float(lam), "lmi": "Theorem 9.8 (9.55)-(9.56)" if vs[0].discrete
            else "Theorem 9.7 (9.53)-(9.54)", "vertices": len(vs)}


# ---- generalised H2 + feedthrough (Thms 9.9–9.12, eq. 9.57, 9.66) -----------------------------------------

def peak2_gains_lmi(lft: LFT, margin: float = 1e-9, book_gamma2: bool = False) -> dict:
    """(γ1, γ2): ‖r‖_peak < γ1‖w‖₂ + γ2‖w‖_peak for all Δ (Algorithm 9.5).

    γ1: Theorem 9.9 (9.58–9.59) continuous / 9.10 (9.60–9.61) discrete, γ1² linear;
    γ2: (9.57), the bound on (D_w + D_p Δ D_zw)ᵀ(·) ≤ γ2' I; γ2 = √γ2' (rigorous) or γ2' (book).
    """
    import cvxpy as cp

    L = reduce_lft(lft)
    n, nw, q, nr, p = L.n, L.nw, L.q, L.nr, L.p
    # γ2 from (9.57)
    g2 = cp.Variable(nonneg=True)
    cons2 = []
    if q:
        e3 = cp.Variable(nonneg=True)
        M = cp.bmat([[_I(nr), L.Dw, L.Dp], [L.Dw.T, g2 * _I(nw) - e3 * (L.Dzw.T @ L.Dzw), _Z(nw, q)],
                     [L.Dp.T, _Z(q, nw), e3 * _I(q)]])
        cons2 += [e3 >= margin]
    else:
        M = cp.bmat([[_I(nr), L.Dw], [L.Dw.T, g2 * _I(nw)]])
    M = (M + M.T) / 2
    cons2.append(M >> 0)
    if np.abs(L.Dw).max(initial=0) < 1e-14 and (not q or np.abs(L.Dp).max(initial=0) < 1e-14 or
                                                  np.abs(L.Dzw).max(initial=0) < 1e-14):
        gamma2_sq = 0.0
    else:
        _solve_min(cp.Minimize(g2), cons2, [("(9.57)", M, 1, False)], "feedthrough bound (9.57)")
        gamma2_sq = max(float(g2.value), 0.0)
    if not L.discrete and gamma2_sq > 1e-14:
        feed = True
    else:
        feed = gamma2_sq > 1e-14
    # γ1
    P = cp.Variable((n, n), symmetric=True)
    g1 = cp.Variable(nonneg=True)
    cons = [P >> margin * _I(n)]
    e1 = cp.Variable(nonneg=True) if q else None
    e2 = cp.Variable(nonneg=True) if q else None
    if not L.discrete:
        M1 = cp.bmat([[L.A.T @ P + P @ L.A, P @ L.Bw] + ([P @ L.Bp] if q else []),
                      [(P @ L.Bw).T, -g1 * _I(nw)] + ([_Z(nw, q)] if q else [])]
                     + ([[(P @ L.Bp).T, _Z(q, nw), -e1 * _I(q)]] if q else []))
        if q:
            NN = np.hstack([L.Cz, L.Dzw, _Z(p, q)])
            M1 = M1 + e1 * (NN.T @ NN)
        M1 = (M1 + M1.T) / 2
        cons.append(-M1 >> margin * _I(M1.shape[0]))
        lbl = "(9.58)"
    else:
        M1 = cp.bmat([[-P, P @ L.A, P @ L.Bw] + ([P @ L.Bp] if q else []),
                      [(P @ L.A).T, -P, _Z(n, nw)] + ([_Z(n, q)] if q else []),
                      [(P @ L.Bw).T, _Z(nw, n), -g1 * _I(nw)] + ([_Z(nw, q)] if q else [])]
                     + ([[(P @ L.Bp).T, _Z(q, n), _Z(q, nw), -e1 * _I(q)]] if q else []))
        if q:
            NN = np.hstack([_Z(p, n), L.Cz, L.Dzw, _Z(p, q)])
            M1 = M1 + e1 * (NN.T @ NN)
        M1 = (M1 + M1.T) / 2
        cons.append(-M1 >> margin * _I(M1.shape[0]))
        lbl = "(9.60)"
    if q:
        M2 = cp.bmat([[P - e2 * (L.Cz.T @ L.Cz), L.C.T, _Z(n, q)], [L.C, _I(nr), L.Dp], [_Z(q, n), L.Dp.T, e2 * _I(q)]])
        cons += [e1 >= margin, e2 >= margin]
    else:
        M2 = cp.bmat([[P, L.C.T], [L.C, _I(nr)]])
    M2 = (M2 + M2.T) / 2
    cons.append(M2 >> 0)
    res = _solve_min(cp.Minimize(g1), cons, [(lbl, M1, -1, True), ("(9.59)/(9.61)", M2, 1, False)],
                     "generalised H2 bound (Thm 9.9/9.10)")
    gamma1 = math.sqrt(max(float(g1.value), 0.0))
    gamma2 = gamma2_sq if book_gamma2 else math.sqrt(gamma2_sq)
    check_sampled(lft, gamma1, "genh2")
    return {"gamma1": gamma1, "gamma2": gamma2, "gamma2_squared_bound": gamma2_sq,
            "gamma2_convention": "book (squared bound used linearly)" if book_gamma2 else "rigorous (sqrt of (9.57))",
            "feedthrough": bool(feed), "lmi": ("Thm 9.10 (9.60)-(9.61)" if L.discrete else "Thm 9.9 (9.58)-(9.59)")
            + " and (9.57)", "solver": res.solver}


def peak2_gains_polytopic(vertices: list[SS], margin: float = 1e-9, book_gamma2: bool = False) -> dict:
    """Polytopic (γ1, γ2): Theorems 9.11/9.12 (9.67–9.70, γ1² in 9.68) and γ2 from (9.66)."""
    import cvxpy as cp

    vs = reduce_vertices(vertices)
    n = vs[0].n
    g2sq = max(float(np.linalg.norm(v.D, 2)) ** 2 for v in vs)
    P = cp.Variable((n, n), symmetric=True)
    g1 = cp.Variable(nonneg=True)
    cons = [P >> margin * _I(n)]
    mats = []
    for i, v in enumerate(vs):
        nw, nr = v.n_inputs, v.n_outputs
        if not v.discrete:
            M1 = cp.bmat([[v.A.T @ P + P @ v.A, P @ v.B], [(P @ v.B).T, -_I(nw)]])
        else:
            M1 = cp.bmat([[-P, P @ v.A, P @ v.B], [(P @ v.A).T, -P, _Z(n, nw)], [(P @ v.B).T, _Z(nw, n), -_I(nw)]])
        M1 = (M1 + M1.T) / 2
        M2 = cp.bmat([[P, v.C.T], [v.C, g1 * _I(nr)]])
        M2 = (M2 + M2.T) / 2
        cons += [-M1 >> margin * _I(M1.shape[0]), M2 >> 0]
        mats += [(f"(9.67)/(9.69) vertex {i + 1}", M1, -1, True), (f"(9.68)/(9.70) vertex {i + 1}", M2, 1, False)]
    _solve_min(cp.Minimize(g1), cons, mats, "polytopic generalised H2 bound (Thm 9.11/9.12)")
    gamma1 = math.sqrt(max(float(g1.value), 0.0))
    gamma2 = g2sq if book_gamma2 else math.sqrt(g2sq)
    return {"gamma1": gamma1, "gamma2": gamma2, "gamma2_squared_bound": g2sq, "vertices": len(vs),
            "lmi": "Thm 9.12 (9.69)-(9.70)" if vs[0].discrete else "Thm 9.11 (9.67)-(9.68)"}


# ---- a-posteriori checks -----------------------------------------------------------------------------------


__all__ = ["l2_gain_lmi", "l2_gain_polytopic", "peak2_gains_lmi", "peak2_gains_polytopic", "peak_gain_lmi",
           "peak_gain_polytopic"]

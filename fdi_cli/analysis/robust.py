"""Robust analysis over model uncertainty (Ding 2008, Sec. 8.1, Lemmas 8.1, 8.3, 8.4).

* :func:`robust_hinf_normbounded` — Lemma 8.1 + BRL (the form of Theorem 8.1 (8.29) / Theorem 9.1–9.2)
  for ``ΔA = Ē Δ Ḡ``, ``ΔB = Ē Δ H̄``, ``ΔC = F Δ Ḡ``, ``ΔD = F Δ H̄``.
* :func:`robust_hminus_polytopic` — Lemma 8.3 corrected (the printed (8.7) is
  infeasible; the corrected vertex condition is the 2×2 Riccati form of Thm 7.13 case I). Vertex
  positivity does not imply positivity inside the polytope (C_βᵀC_β is convex in β): reported as a
  *vertex heuristic*, validated by sampling interior points.
* :func:`quadratic_stability`, :func:`common_lyapunov_margin` — whether the vertices of a polytope have a
  common quadratic Lyapunov matrix, the condition of every common-P LMI of Ch. 8, and the deciding margin.
* :func:`ms_stability` — Lemma 8.4: mean-square stability of x(k+1) = (A + Σ p_i A_i) x by the
  Kronecker spectral radius ρ(A⊗A + Σ σ_i² A_i⊗A_i) < 1 (exact) and by the LMI
  A P Aᵀ − P + Σ σ_i² A_i P A_iᵀ < 0, cross-checked.

The polytopic H∞ bounds of Lemma 8.2 are in :mod:`fdi_cli.analysis.robust_polytopic`, the BRL blocks in
:mod:`fdi_cli.analysis.brl`, residual generators composed with uncertain plants in
:mod:`fdi_cli.analysis.robust_generators`. cvxpy/scipy are imported inside the functions only.
"""

from __future__ import annotations

import math

import numpy as np

from fdi_cli.analysis.brl import (
    I,
    bmat,
    brl_blocks,
    data_scale,
    domain,
    neg_def,
    robustify,
    strict_input_weight,
    symm,
    to_original_coordinates,
    verify_all,
)
from fdi_cli.errors import NumericsError
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.lmi import DEFAULT_SOLVERS, lmi_coordinates, solve, verify_definite
from fdi_cli.numerics.statespace import SS


def robust_hinf_normbounded(sys: SS, Bp: np.ndarray, Dp: np.ndarray, Cz: np.ndarray, Dzw: np.ndarray,
                            solvers=DEFAULT_SOLVERS, scale_states: bool = True, deadline=None) -> dict:
    """min γ with ‖r‖₂ < γ‖w‖₂ for the system ``x' = (A + Bp Δ Cz) x + (B + Bp Δ Dzw) w``,
    ``r = (C + Dp Δ Cz) x + (D + Dp Δ Dzw) w`` and every ΔᵀΔ ≤ I (also time varying).

    Lemma 8.1 (a) applied to the BRL in the γ²-form of Theorem 8.1 (8.29) (CT) and Theorem 9.2 (9.37)
    (DT, the multiplier on the Ḡ, H̄ side). One SDP in (P, ε, γ²). ``Cz``, ``Dzw`` must already be
    normalised (multiplied by the σ_max bound).
    """
    from fdi_cli.numerics import affine as af

    discrete = sys.discrete
    n = sys.n
    T = (lmi_coordinates([sys.A], discrete, np.abs(Bp) @ np.ones((Bp.shape[1], Cz.shape[0])) @ np.abs(Cz))
         if scale_states and n else np.eye(n))
    Ti = np.linalg.inv(T)
    A, B, C = Ti @ sys.A @ T, Ti @ sys.B, sys.C @ T
    Bp_, Cz_ = Ti @ Bp, Cz @ T
    # balance the φ channel: Δ is invariant under φ → sφ, z → z/s
    a, b = np.linalg.norm(np.vstack([Bp_, Dp])), np.linalg.norm(np.hstack([Cz_, Dzw]))
    if a > 0 and b > 0:
        s = math.sqrt(b / a)
        Bp_, Dp_, Cz_, Dzw_ = Bp_ * s, Dp * s, Cz_ / s, Dzw / s
    else:
        Dp_, Dzw_ = Dp, Dzw
    sc = data_scale(A, B, C, sys.D, Bp_, Dp_, Cz_, Dzw_)
    mg = defaults["lmi_margin"] * sc
    P = af.Variable((n, n), symmetric=True)
    g = af.Variable()
    eps = af.Variable()

    def rows_of(Pv, gv, ev):
        rows = brl_blocks(Pv, Pv @ A, Pv @ B, C, sys.D, gv, discrete, squared=True)
        if not (np.any(Bp_) or np.any(Dp_)) or not (np.any(Cz_) or np.any(Dzw_)):
            return rows
        # φ enters with the input w (block row of P B, output row of D), z = Cz x + Dzw w (block columns of x, w):
        # the first and last block rows, the last-but-two and last-but-one columns, in either domain
        k = len(rows)
        Lm = [Pv @ Bp_] + [None] * (k - 2) + [Dp_]
        Nm = [None] * (k - 3) + [Cz_, Dzw_, None]
        return robustify(rows, Lm, Nm, ev)

    M = bmat(rows_of(P, g, eps))
    cons = [P >> mg * I(n), neg_def(M, mg), eps >= mg]

    def verify():
        Pv, gv, ev = P.value, float(g.value), float(eps.value)
        return verify_all({"P": (Pv, 1), "(8.29)/(9.37) robust BRL": (bmat(rows_of(Pv, gv, ev)), -1)})

    what = "robust H∞ bound, Lemma 8.1 + BRL (Thm 8.1 (8.29) / Thm 9.2 (9.37) form)"
    res = solve(af.Minimize(g), cons, solvers=solvers, what=what, verify=verify, deadline=deadline)
    gv, ev = float(g.value), float(eps.value)
    if min(res.checks.values()) < 0:  # verified within the tolerance only: γ raised until the LMI holds strictly
        if res.checks["P"] < 0:
            raise NumericsError(f"{what}: the returned P is not positive definite (within the verification tolerance "
                                "only), so it certifies no bound")
        wstart = (2 if discrete else 1) * n
        gv = strict_input_weight(bmat(rows_of(P.value, 0.0, ev)), slice(wstart, wstart + B.shape[1]), gv)
    gamma = math.sqrt(max(gv, 0.0))
    return {"gamma": gamma, "eps": ev, "P": to_original_coordinates(T, P.value), "solver": res.solver, "status": res.status,
            "margins": res.checks}


# ------------------------------------------------------------------------------------------------
# Lemma 8.3 (corrected): robust H− over a polytope (vertex heuristic)
# ------------------------------------------------------------------------------------------------
def robust_hminus_polytopic(systems: list[SS], solvers=DEFAULT_SOLVERS, interior_samples: int = 0,
                            seed: int = 0) -> dict:
    """Lemma 8.3 corrected: max γ² with X = Xᵀ (sign-indefinite) and

    CT: ``[[A_iᵀX + XA_i + C_iᵀC_i, XE_i + C_iᵀF_i], [·, F_iᵀF_i − γ²I]] ≻ 0``,
    DT: ``[[A_iᵀXA_i − X + C_iᵀC_i, A_iᵀXE_i + C_iᵀF_i], [·, F_iᵀF_i + E_iᵀXE_i − γ²I]] ≻ 0``

    for every vertex. Needs F_i of full column rank (CT). **Vertex heuristic**: with
    ``interior_samples`` > 0 the H− index of systems at random convex combinations of the vertex
    data is computed by frequency sweep and its minimum reported (``interior_min``).
    """
    from fdi_cli.numerics import affine as af
    from fdi_cli.numerics.norms import hminus_index

    discrete = systems[0].discrete
    n, k = systems[0].n, systems[0].n_inputs
    if not discrete:
        for i, s in enumerate(systems):
            sv = np.linalg.svd(s.D, compute_uv=False)
            if sv.size < k or sv[-1] <= 1e-10 * max(sv[0], 1e-300):
                raise NumericsError(f"robust H− (Lemma 8.3): vertex {i}: F lacks full column rank, the H− index "
                                    "over the whole axis is 0 (ill posed)")
    sc = data_scale(*[M for s in systems for M in (s.A, s.B, s.C, s.D)])
    mg = defaults["lmi_margin"] * sc
    X = af.Variable((n, n), symmetric=True)
    g = af.Variable()

    def mat(Xv, gv, s):
        A, E, C, F = s.A, s.B, s.C, s.D
        if discrete:
            return bmat([[A.T @ Xv @ A - Xv + C.T @ C, A.T @ Xv @ E + C.T @ F],
                         [E.T @ Xv @ A + F.T @ C, F.T @ F + E.T @ Xv @ E - gv * I(k)]])
        return bmat([[A.T @ Xv + Xv @ A + C.T @ C, Xv @ E + C.T @ F],
                     [E.T @ Xv + F.T @ C, F.T @ F - gv * I(k)]])

    cons = [symm(mat(X, g, s)) >> mg * I(n + k) for s in systems] + [g >= 0]

    def verify():
        return verify_all({f"Lemma 8.3 (corrected) vertex {i}": (mat(X.value, float(g.value), s), 1)
                            for i, s in enumerate(systems)})

    res = solve(af.Maximize(g), cons, solvers=solvers, what="robust H− bound, Lemma 8.3 (corrected, vertex check)",
                verify=verify)
    out = {"gamma": math.sqrt(max(float(g.value), 0.0)), "solver": res.solver, "status": res.status,
           "margins": res.checks, "heuristic": "vertex condition; interior points not certified (Lemma 8.3)",
           "vertex_hminus": [hminus_index(s) for s in systems]}
    if interior_samples:
        rng = np.random.default_rng(seed)
        vals = []
        for _ in range(interior_samples):
            b = rng.dirichlet(np.ones(len(systems)))
            s = SS(*(sum(bi * getattr(si, key) for bi, si in zip(b, systems)) for key in "ABCD"), systems[0].ts)
            vals.append(hminus_index(s))
        out["interior_min"] = float(min(vals))
    return out


def quadratic_stability(As, discrete: bool, solvers=DEFAULT_SOLVERS) -> bool:
    """Whether the vertex matrices have a common quadratic Lyapunov matrix P ⪰ I:
    A_iᵀP + PA_i ⪯ −I (CT) / A_iᵀPA_i − P ⪯ −I (DT). Necessary for every common-P robust LMI here."""
    from fdi_cli.numerics import affine as af

    n, td = As[0].shape[0], domain(discrete)
    T = lmi_coordinates(As, discrete)
    Ti = np.linalg.inv(T)
    As = [Ti @ A @ T for A in As]
    P = af.Variable((n, n), symmetric=True)
    cons = [P >> I(n)]
    for A in As:
        M = td.lyapunov_operator(A, P)
        cons.append(symm(M) << -I(n))

    def verify():
        out = {}
        for i, A in enumerate(As):
            Pv = P.value
            M = td.lyapunov_operator(A, Pv)
            out[f"vertex {i}"] = verify_definite(M, f"Lyapunov vertex {i}", -1, rtol=1e-9)
        return out

    try:
        solve(af.Minimize(af.trace(P)), cons, solvers=solvers, what="quadratic stability", verify=verify)
        return True
    except NumericsError:
        return False


#: bisection steps of :func:`common_lyapunov_margin` (the deciding number to about 3 significant digits)
COMMON_P_BISECTIONS = 10


def common_lyapunov_margin(As, discrete: bool, solvers=DEFAULT_SOLVERS) -> dict:
    """Whether the vertex matrices have a common quadratic Lyapunov matrix (:func:`quadratic_stability`, one small
    LMI), and if not the deciding number: CT the smallest shift α* with a common P for every A_i − α I (the
    vertices lack the stability margin α* ≥ 0), DT the smallest ρ* with a common P for every A_i/ρ (ρ* ≥ 1), by
    bisection between the largest vertex spectral abscissa (radius), a lower bound, and the value at which P = I
    works. Necessary for every common-P LMI of Ch. 8 (Lemma 8.2, Alg. 8.2, Sec. 8.4.2). Returns {exists,
    margin, deciding}."""
    As = [np.asarray(A, float) for A in As]
    if quadratic_stability(As, discrete, solvers):
        return {"exists": True, "margin": None, "deciding": "a common Lyapunov matrix exists"}
    n = As[0].shape[0]
    if discrete:
        lo = max(float(np.max(np.abs(np.linalg.eigvals(A)))) for A in As)
        hi = max(float(np.linalg.norm(A, 2)) for A in As) * (1 + 1e-6)
        lo = max(lo, 1.0)

        def ok(x):
            return quadratic_stability([A / x for A in As], True, solvers)
    else:
        lo = max(max(float(np.max(np.linalg.eigvals(A).real)) for A in As), 0.0)
        hi = max(float(np.max(np.linalg.eigvalsh(A + A.T))) / 2 for A in As) + 1e-6 * max(
            1.0, max(float(np.linalg.norm(A, 2)) for A in As))

        def ok(x):
            return quadratic_stability([A - x * np.eye(n) for A in As], False, solvers)
    for _ in range(COMMON_P_BISECTIONS):
        mid = (lo + hi) / 2
        if ok(mid):
            hi = mid
        else:
            lo = mid
    what = (f"common P only for A_i/ρ with ρ ≥ {hi:.4g} > 1: the vertices would need spectral radius below "
            f"1/{hi:.4g} of their own" if discrete else
            f"common P only for A_i − αI with α ≥ {hi:.4g} > 0: the vertices lack a common stability margin of "
            f"{hi:.4g}")
    return {"exists": False, "margin": hi, "deciding": what}


# ------------------------------------------------------------------------------------------------
# Lemma 8.4: mean-square stability
# ------------------------------------------------------------------------------------------------
def ms_operator(A: np.ndarray, As, variances) -> np.ndarray:
    """A⊗A + Σ σ_i² A_i⊗A_i: vec(M(k+1)) = this · vec(M(k)) for M = E[x xᵀ] (Def. 8.1)."""
    K = np.kron(A, A)
    for Ai, v in zip(As, variances):
        K = K + v * np.kron(Ai, Ai)
    return K


def ms_stability(A: np.ndarray, As, variances, lmi: bool = True, solvers=DEFAULT_SOLVERS) -> dict:
    """Lemma 8.4: MS stability of x(k+1) = (A + Σ p_i(k) A_i) x(k), E p_i² = ``variances[i]``.

    Primary test: ρ(A⊗A + Σ σ_i² A_i⊗A_i) < 1 (exact). Cross-check (``lmi``): feasibility of
    P ⪰ I, A P Aᵀ − P + Σ σ_i² A_i P A_iᵀ ⪯ −I (homogeneous, so this normalisation is no loss).
    Returns ``{"stable", "rho", "lmi_feasible", "consistent"}``.
    """
    A = np.atleast_2d(np.asarray(A, float))
    n = A.shape[0]
    rho = float(np.max(np.abs(np.linalg.eigvals(ms_operator(A, As, variances))))) if n else 0.0
    out = {"stable": rho < 1.0, "rho": rho}
    if lmi and n:
        from fdi_cli.numerics import affine as af

        P = af.Variable((n, n), symmetric=True)
        M = A @ P @ A.T - P
        for Ai, v in zip(As, variances):
            M = M + v * (Ai @ P @ Ai.T)
        cons = [P >> I(n), symm(M) << -I(n)]

        def verify():
            Pv = P.value
            Mv = A @ Pv @ A.T - Pv + sum(v * (Ai @ Pv @ Ai.T) for Ai, v in zip(As, variances))
            return verify_all({"P": (Pv, 1), "Lemma 8.4 LMI": (Mv, -1)}, tol=defaults["lmi_verify_rtol_coarse"])

        try:
            solve(af.Minimize(af.trace(P)), cons, solvers=solvers, what="Lemma 8.4 MS-stability LMI", verify=verify)
            feas = True
        except NumericsError:
            feas = False
        out["lmi_feasible"] = feas
        # near ρ = 1 the LMI is ill conditioned: only flag an inconsistency away from the boundary
        out["consistent"] = feas == out["stable"] or abs(rho - 1.0) < 1e-3
    return out


__all__ = ["common_lyapunov_margin", "ms_operator", "ms_stability", "quadratic_stability", "robust_hinf_normbounded",
           "robust_hminus_polytopic"]

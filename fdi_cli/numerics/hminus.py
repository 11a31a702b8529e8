"""H− index and H∞ norm by LMIs, and a finite-band H− index (clearly labelled as an extension).

* H− index (Ding 2008, Def. 7.4, (7.220)–(7.221)): ‖G‖_− = inf over the *whole* axis (ω ∈ [0, ∞],
  DT θ ∈ [0, 2π]) of σ_k(G) (injective, k = #inputs) or σ_m(G) (surjective, m = #outputs).
  LMIs of Thm 7.13 (CT) and Cor. 7.6 (DT) in Schur-complement form
  (the printed (7.240)–(7.243) contain typos): maximise g = γ² subject to

  - CT, case I (injective):   [[XA + AᵀX + CᵀC, XB + CᵀD], [BᵀX + DᵀC, DᵀD − gI]] ≻ 0
  - CT, case II (surjective): [[YAᵀ + AY + BBᵀ, YCᵀ + BDᵀ], [CY + DBᵀ, DDᵀ − gI]] ≻ 0
  - DT, case I:  [[AᵀXA − X + CᵀC, AᵀXB + CᵀD], [BᵀXA + DᵀC, DᵀD + BᵀXB − gI]] ≻ 0
  - DT, case II: [[AYAᵀ − Y + BBᵀ, AYCᵀ + BDᵀ], [CYAᵀ + DBᵀ, DDᵀ + CYCᵀ − gI]] ≻ 0

  with X, Y symmetric and *sign-indefinite*. Conditions (Thms 7.11–7.13): D of full column rank
  (I) / full row rank (II) in CT (the index includes ω = ∞), and no zeros on the jω axis / unit
  circle (else the index is 0 and the strict LMI is infeasible for every γ > 0).
* H∞ norm by the Bounded Real Lemma (Lemma 7.8 (7.52), Lemma 7.9 (7.53)): minimise γ.
* Finite-band H− index min over ω ∈ [ω1, ω2] of σ_min(G(jω)) — **not in Ding 2008 Ch. 7**; evaluated by a frequency grid with local refinement, no LMI certificate.

Every LMI result is re-verified with numpy (eigenvalues of the constraint matrices at the returned
variables, relative margin) and the solver status is checked (:mod:`fdi_cli.numerics.lmi`).
"""

from __future__ import annotations

import math

import numpy as np

from fdi_cli.errors import NumericsError
from fdi_cli.numerics.balancing import balance_ss, gramian_balance
from fdi_cli.numerics.defaults import defaults, resolve
from fdi_cli.numerics.lmi import DEFAULT_SOLVERS, solve, sym, verify_definite
from fdi_cli.numerics.statespace import SS


def _normalised(sys: SS):
    """Balanced and (CT) time-scaled copy with the same H∞/H− values up to the returned output gain.

    CT: s = α ŝ gives Â = T⁻¹AT/α, B̂ = T⁻¹B/√α, Ĉ = CT/√α (the transfer on the whole axis is only
    re-parametrised in frequency). Output gain c: the data are divided by c = max(‖D‖, ‖C B̂-part‖)
    so that the optimal γ is O(1); values are multiplied back by c.
    """
    b = balance_ss(sys)
    A, B, C, D = b.A, b.B, b.C, b.D
    if sys.n and sys.is_stable():
        A, B, C = gramian_balance(A, B, C, sys.discrete)
    alpha = 1.0
    if sys.n and not sys.discrete:
        rho = float(np.max(np.abs(np.linalg.eigvals(A))))
        alpha = rho if rho > 0 and np.isfinite(rho) else 1.0
        A, B, C = A / alpha, B / math.sqrt(alpha), C / math.sqrt(alpha)
    c = max(float(np.linalg.norm(D, 2)) if D.size else 0.0,
            float(np.sqrt(np.linalg.norm(B, 2) * np.linalg.norm(C, 2))) if sys.n else 0.0)
    if c <= 0 or not np.isfinite(c):
        c = 1.0
    return A, B / math.sqrt(c), C / math.sqrt(c), D / c, c, alpha


def feedthrough_rank_condition(D: np.ndarray, case: str) -> tuple[bool, float]:
    """(holds, σ_min/σ_max of D) for the full column (I) / row (II) rank requirement."""
    D = np.atleast_2d(D)
    if D.size == 0:
        return False, 0.0
    sv = np.linalg.svd(D, compute_uv=False)
    need = D.shape[1] if case == "injective" else D.shape[0]
    if sv.size < need:
        return False, 0.0
    ratio = float(sv[need - 1] / sv[0]) if sv[0] > 0 else 0.0
    return ratio > defaults["rank_rtol"], ratio


def hminus_case(sys: SS) -> str:
    """'injective' if #inputs ≤ #outputs (Def. 7.4 (7.221)) else 'surjective' ((7.220))."""
    return "injective" if sys.n_inputs <= sys.n_outputs else "surjective"


def hminus_lmi(sys: SS, case: str = "auto", solvers=DEFAULT_SOLVERS, margin: float | None = None,
               cross_check: bool = False) -> dict:
    """H− index by the LMI of Thm 7.13 (CT) / Cor. 7.6 (DT), Ding 2008 Sec. 7.9.2, in the corrected
    Schur-complement form.

    Parameters
    ----------
    sys : SS
    case : 'auto' | 'injective' | 'surjective'
        'auto' picks injective when #inputs ≤ #outputs (Def. 7.4).
    solvers : solver order (Clarabel, then SCS)
    margin : relative strictness margin of ``≻ 0``
    cross_check : also compute the frequency-sweep value (:func:`fdi_cli.numerics.norms.hminus_index`)
        and report the relative difference (no error is raised on disagreement here).

    Returns
    -------
    dict with ``value`` (the index), ``g`` (= value²), ``case``, ``domain``, ``solver``, ``status``,
    ``verification`` (relative eigenvalue margin of the constraint at the returned X),
    ``rank_ratio`` (σ_min/σ_max of D), and, with ``cross_check``, ``sweep`` and ``relative_difference``.

    Raises
    ------
    NumericsError
        If the feedthrough rank condition fails in CT (the whole-axis index is then 0 and the strict
        LMI infeasible; use :func:`hminus_band`), if no solver succeeds, or if the returned matrices
        do not verify.
    """
    import cvxpy as cp

    if case == "auto":
        case = hminus_case(sys)
    if case not in ("injective", "surjective"):
        raise ValueError(f"case must be 'injective', 'surjective' or 'auto', got {case!r}")  # programming error (caller)
    ok, ratio = feedthrough_rank_condition(sys.D, case)
    if not ok and sys.domain.boundary_at_infinity:
        cond = "full column rank (injective)" if case == "injective" else "full row rank (surjective)"
        raise NumericsError(f"H− index LMI (Thm 7.13, case {'I' if case == 'injective' else 'II'}): D lacks {cond} "
                            f"(σ_min/σ_max = {ratio:.2e}); the whole-axis H− index is 0 and the strict LMI is "
                            "infeasible — use the finite-band H− index (hminus_band)")
    A, B, C, D, c, alpha = _normalised(sys)
    n, k, m = A.shape[0], B.shape[1], C.shape[0]
    if case == "surjective":  # dual: G surjective <=> G^T injective (same singular values)
        A, B, C, D = A.T, C.T, B.T, D.T
        n, k, m = n, m, k
    label = (f"H− index LMI ({'Cor. 7.6' if sys.discrete else 'Thm 7.13'}, case "
             f"{'I' if case == 'injective' else 'II'})")
    g = cp.Variable()
    if n == 0:
        sv = np.linalg.svd(D, compute_uv=False)
        val = float(sv[k - 1]) if sv.size >= k else 0.0
        return {"value": val * c, "g": (val * c) ** 2, "case": case, "domain": sys.domain.name,
                "solver": "none (static)", "status": "optimal", "verification": 0.0, "rank_ratio": ratio}
    X = cp.Variable((n, n), symmetric=True)

    def lmi_matrix(Xv, gv, blk):  # the LMI's matrix, of the cvxpy variables (cp.bmat) or of their values (np.block)
        if sys.discrete:
            return blk([[A.T @ Xv @ A - Xv + C.T @ C, A.T @ Xv @ B + C.T @ D],
                        [B.T @ Xv @ A + D.T @ C, D.T @ D + B.T @ Xv @ B - gv * np.eye(k)]])
        return blk([[Xv @ A + A.T @ Xv + C.T @ C, Xv @ B + C.T @ D],
                    [B.T @ Xv + D.T @ C, D.T @ D - gv * np.eye(k)]])

    M = lmi_matrix(X, g, cp.bmat)
    margin = resolve("lmi_margin", margin)
    cons = [sym(M) >> margin * np.eye(n + k)]
    # keep X bounded (the optimum is approached with finite X when the conditions hold)
    bound = 1e8
    cons += [X << bound * np.eye(n), X >> -bound * np.eye(n)]
    bound_hit = []

    def matrices():
        gv = float(g.value)
        Xv = (np.asarray(X.value) + np.asarray(X.value).T) / 2
        return gv, Xv, lmi_matrix(Xv, gv, np.block)

    def verify():
        gv, Xv, Mv = matrices()
        ver = verify_definite(Mv, f"{label} matrix", +1, scale=max(1.0, float(np.linalg.norm(Mv, 2))))
        if np.max(np.abs(np.linalg.eigvalsh(Xv))) > 0.99 * bound:
            bound_hit.append(True)
        return {"verification": ver}

    res = solve(cp.Maximize(g), cons, solvers, what=label, verify=verify)
    gv, Xv, _ = matrices()
    ver = res.checks["verification"]
    if bound_hit:
        raise NumericsError(f"{label}: the multiplier X hit its bound {bound:g} — the rank/zero condition "
                            "(no zeros on the jω axis / unit circle) is probably violated")
    gv = max(gv, 0.0)
    out = {"value": math.sqrt(gv) * c, "g": gv * c * c, "case": case,
           "domain": sys.domain.name, "solver": res.solver, "status": res.status,
           "verification": ver, "rank_ratio": ratio, "attempts": res.attempts}
    if cross_check:
        from fdi_cli.numerics.norms import hminus_index

        sw = hminus_index(sys)
        out["sweep"] = sw
        out["relative_difference"] = abs(out["value"] - sw) / max(abs(sw), 1e-300)
    return out


def hinf_lmi(sys: SS, solvers=DEFAULT_SOLVERS, margin: float | None = None) -> dict:
    """H∞ norm by the Bounded Real Lemma, Ding 2008 Lemma 7.8 (7.52) (CT) / Lemma 7.9 (7.53) (DT):
    minimise γ s.t. Y ≻ 0 and the BRL matrix ≺ 0 (γ enters linearly).

    The system must be stable (Y ≻ 0 with the BRL implies it); data are balanced, time-scaled and
    normalised first. Returns dict(value, solver, status, verification_brl, verification_Y).
    Raises NumericsError on an unstable system, a solver failure or a failed re-verification.
    """
    import cvxpy as cp

    if not sys.is_stable():
        raise NumericsError("H∞ norm by the BRL LMI: the system is not stable (no Y ≻ 0 exists)")
    A, B, C, D, c, alpha = _normalised(sys)
    n, k, m = A.shape[0], B.shape[1], C.shape[0]
    if n == 0:
        return {"value": float(np.linalg.norm(sys.D, 2)), "solver": "none (static)", "status": "optimal"}
    label = f"H∞ norm by the BRL ({'Lemma 7.9' if sys.discrete else 'Lemma 7.8'})"
    Y = cp.Variable((n, n), symmetric=True)
    gam = cp.Variable()
    Ik, Im = np.eye(k), np.eye(m)

    def brl(Yv, gv, lib):
        blk = lib.bmat if lib is cp else np.block
        if sys.discrete:
            Z = np.zeros  # noqa: N806
            return blk([[-Yv, Yv @ A, Yv @ B, Z((n, m))],
                        [A.T @ Yv, -Yv, Z((n, k)), C.T],
                        [B.T @ Yv, Z((k, n)), -gv * Ik, D.T],
                        [Z((m, n)), C, D, -gv * Im]])
        return blk([[A.T @ Yv + Yv @ A, Yv @ B, C.T],
                    [B.T @ Yv, -gv * Ik, D.T],
                    [C, D, -gv * Im]])

    N = brl(Y, gam, cp)
    size = N.shape[0]
    margin = resolve("lmi_margin", margin)
    cons = [sym(N) << -margin * np.eye(size), Y >> margin * np.eye(n)]  # (an upper bound on Y hurts Clarabel)
    def verify():
        Yv = (np.asarray(Y.value) + np.asarray(Y.value).T) / 2
        Nv = brl(Yv, float(gam.value), np)
        v1 = verify_definite(Nv, f"{label} matrix", -1, scale=max(1.0, float(np.linalg.norm(Nv, 2))))
        v2 = verify_definite(Yv, f"{label}: Y", +1, scale=max(1.0, float(np.linalg.norm(Yv, 2))))
        return {"brl": v1, "Y": v2}

    res = solve(cp.Minimize(gam), cons, solvers, what=label, verify=verify)
    gv = float(gam.value)
    v1, v2 = res.checks["brl"], res.checks["Y"]
    return {"value": gv * c, "solver": res.solver, "status": res.status, "verification_brl": v1,
            "verification_Y": v2, "attempts": res.attempts}


def hminus_band(sys: SS, band: tuple[float, float], points: int = 800) -> dict:
    """**Finite-band** H− index min over ω ∈ [ω1, ω2] of σ_min(G(jω)) (DT: G(e^{jωts})).

    Not in Ding 2008 Ch. 7 ("(not in the book)"): offered where the whole-axis index is 0
    (F_f rank deficient, strictly proper N̂_f). Evaluated on a log grid over the band (linear if
    ω1 = 0) with a bounded local refinement around the grid minimum; it is a grid value (an upper
    bound of the true band infimum), not LMI-certified (that would need the generalised KYP lemma).
    """
    from fdi_cli.numerics.norms import _sigma, refine_sigma_min

    w1, w2 = float(band[0]), float(band[1])
    if not (0 <= w1 < w2):
        raise ValueError(f"band must satisfy 0 <= ω1 < ω2, got {band}")  # programming error (caller)
    if w2 > sys.domain.nyquist * (1 + 1e-12):
        raise ValueError(f"band upper edge {w2} exceeds the Nyquist frequency {sys.domain.nyquist:.6g}")  # programming error (caller)
    b = balance_ss(sys)
    w = np.linspace(w1, w2, points) if w1 == 0 else np.logspace(math.log10(w1), math.log10(w2), points)
    w = np.unique(np.concatenate([w, [w1, w2]]))
    with np.errstate(all="ignore"):
        G = b.at_frequencies(w)
    sv = _sigma(G)[:, -1] if min(b.D.shape) else np.zeros(w.size)
    sv = np.where(np.isfinite(sv), sv, np.inf)
    i = int(np.argmin(sv))
    val, wmin = refine_sigma_min(b, w, i, float(sv[i]), float(w[i]))
    return {"value": val, "omega": wmin, "band": [w1, w2], "method": "frequency sweep (finite band)",
            "label": "finite-band H− index (extension, not in Ding 2008 Ch. 7)", "points": int(w.size)}


__all__ = ["feedthrough_rank_condition", "hinf_lmi", "hminus_band", "hminus_case", "hminus_lmi"]

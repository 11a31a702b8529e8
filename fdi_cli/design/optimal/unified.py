"""The unified solution (Ding 2008, Sec. 7.10, Thms 7.15–7.18) and its regularised general form
(Sec. 7.11, regularised by F_d → [F_d, δI], E_d → [E_d, 0]).

``unified``: FDF with L_opt, V_opt from the filter Riccati equation of the disturbance model
(E_d, F_d); V_opt N̂_d is co-inner, so ‖V N̂_d‖∞ = 1 and every H_i/H∞ index
J_{i,ω} = σ_i(R Ḡ_f(jω))/‖R Ḡ_d‖∞ (7.282) attains its supremum σ_i(V_opt N̂_f(jω)) simultaneously
(Thm 7.15, (7.295)). CT: Thm 7.16 (7.293)–(7.294); DT: Thm 7.18 in explicit form
(the printed optimality statement has ‖VN̂_f‖∞ in the denominator — it is ‖VN̂_d‖∞).

``unified-general``: when (7.292) fails (rank F_d < m: zeros at ∞; zeros on the jω axis; k_d < m or
rank G_d < m), the disturbance is augmented by δ-weighted fictitious sensor noise,
E_d,e = [E_d, 0], F_d,e = [F_d, δ I_m] ("practical regularized implementation", not in
the book), and the standard solution applied; directions/frequencies where d is blind get gain
≈ 1/δ, the effect of (7.306) with one parameter. **J_∞ ≈ 1/δ is then set by the user's δ.**
"""

from __future__ import annotations

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.registry import Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.numerics.statespace import SS
from fdi_cli.numerics.timedomain import TimeDomain
from fdi_cli.spec.schema import F, Map, Num


# ---------------------------------------------------------------------------------------------
# shared helpers (used by the other Ch. 7 method modules)
# ---------------------------------------------------------------------------------------------
def fdf_generator(plant, L: np.ndarray, V: np.ndarray) -> SS:
    """FDF (7.290) in implementation form [u; y] → r: (A − LC, [B − LD, L], −VC, [−VD, V])."""
    A, B, C, D = plant.A, plant.B, plant.C, plant.D
    ts = plant.time_domain.ts
    return SS(A - L @ C, np.hstack([B - L @ D, L]), -V @ C, np.hstack([-V @ D, V]), ts)


def residual_models(plant, L: np.ndarray, V: np.ndarray) -> tuple[SS, SS]:
    """(V N̂_d, V N̂_f) of the FDF (7.291), from the design's own matrices (for the claimed values)."""
    A, C = plant.A, plant.C
    ts = plant.time_domain.ts
    Ao = A - L @ C
    Nd = SS(Ao, plant.Ed - L @ plant.Fd, V @ C, V @ plant.Fd, ts)
    Nf = SS(Ao, plant.Ef - L @ plant.Ff, V @ C, V @ plant.Ff, ts)
    return Nd, Nf


def boundary_rank_defect(A, E, C, F, discrete: bool, name: str = "d") -> str | None:
    """Rank condition rank [A − pI, E; C, F] = n + m on the stability boundary (Ding 2008 (7.292),
    Lemma 7.4/7.5, Thm 7.14), checked as (i) rank F = m at ∞ (CT), (ii) no invariant zero of
    (A, E, C, F) on the jω axis / unit circle. Returns None or the failed condition."""
    from fdi_cli.numerics.zeros import invariant_zeros

    n, m = A.shape[0], C.shape[0]
    domain = TimeDomain.of(discrete)
    if domain.boundary_at_infinity:
        sv = np.linalg.svd(F, compute_uv=False) if F.size else np.zeros(0)
        if sv.size < m or sv[m - 1] <= 1e-10 * max(sv[0], 1e-300):
            return (f"F_{name} lacks full row rank (rank < m = {m}): the {name}-model has zeros at infinity, "
                    f"rank [A − jωI, E_{name}; C, F_{name}] < n + m as ω → ∞")
    if n == 0:
        return None
    z = invariant_zeros(A, E, C, F)
    rho = float(np.max(np.abs(np.linalg.eigvals(A)))) if n else 1.0
    bad = z[domain.on_boundary(z, rho)] if z.size else z
    if bad.size:
        return (f"rank [A − pI, E_{name}; C, F_{name}] < n + m on {domain.boundary_name}: invariant zeros "
                f"{np.array2string(bad, precision=4)} (e.g. a mode not excited by {name})")
    return None


def disturbance_rank(plant) -> int:
    from fdi_cli.numerics.zeros import normal_rank

    if plant.kd == 0:
        return 0
    return normal_rank(SS(plant.A, plant.Ed, plant.C, plant.Fd)).rank


def unified_defect(plant) -> str | None:
    """Conditions of Thms 7.16/7.18 and the routing between them."""
    from fdi_cli.design.observer_parity.fdf import detectability_defect

    if plant.m == 0:
        return "the plant has no outputs"
    if plant.kd == 0:
        return "the plant has no unknown inputs d: nothing to be robust against (use fdf)"
    rk = disturbance_rank(plant)
    if rk < plant.m:
        return (f"normal rank of G_yd is {rk} < m = {plant.m}: perfect unknown-input decoupling is solvable — "
                "use an exact-decoupling method of Ch. 6 (e.g. uido) or unified-general (Sec. 7.11)")
    det = detectability_defect(plant.A, plant.C, plant.discrete)
    if det:
        return det
    bad = boundary_rank_defect(plant.A, plant.Ed, plant.C, plant.Fd, plant.discrete, "d")
    if bad:
        return bad + " — use unified-general (Sec. 7.11, regularised)"
    return None


#: above this order the claimed H∞/H− values are not computed at design time (the pipeline's
#: achieved indices remain); slycot ab13dd and the 1200-point sweep dominate the design time
CLAIM_MAX_ORDER = 60


def claimed_indices(plant, L, V, Nd_true: SS | None = None) -> dict:
    """Claimed optimum from the design's own matrices: ‖VN̂_d‖∞, ‖VN̂_f‖∞, H− of VN̂_f and ratios."""
    from fdi_cli.numerics.norms import hinf_norm, hminus_index

    if plant.n > CLAIM_MAX_ORDER:
        return {"claimed_indices": f"skipped for n = {plant.n} > {CLAIM_MAX_ORDER} (see the achieved indices)"}
    Nd, Nf = residual_models(plant, L, V)
    if Nd_true is not None:
        Nd = Nd_true
    rd = hinf_norm(Nd) if plant.kd else 0.0
    out = {"claimed_Rd_hinf": rd}
    if plant.kf:
        sp, sm = hinf_norm(Nf), hminus_index(Nf)
        out.update({"claimed_Sf_hinf": sp, "claimed_Sf_hminus": sm,
                    "claimed_J_inf": sp / rd if rd > 0 else np.inf,
                    "claimed_J_0": sm / rd if rd > 0 else np.inf})
    return out


def j_curves(plant, L, V, npts: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """σ_i(V N̂_f(jω)) on a grid (numerators of J_{i,ω}, Fig. 7.4)."""
    from fdi_cli.numerics.norms import frequency_grid, sigma_over_frequency

    _, Nf = residual_models(plant, L, V)
    w = np.concatenate([[0.0], frequency_grid(Nf, npts)])
    return w, sigma_over_frequency(Nf, w)


# ---------------------------------------------------------------------------------------------
# unified
# ---------------------------------------------------------------------------------------------
def design_unified(plant, opts: dict) -> DesignResult:
    """Ding 2008, Thm 7.16 (CT) / Thm 7.18 (DT), corrected
    (denominator ‖VN̂_d‖∞ in Thm 7.18; DT gain L = (AXCᵀ + E_dF_dᵀ)(CXCᵀ + F_dF_dᵀ)⁻¹)."""
    from fdi_cli.numerics.factorization import coinner_error, filter_riccati

    reason = unified_defect(plant)
    if reason:
        raise MethodNotApplicable("unified", reason)
    try:
        ric = filter_riccati(plant.A, plant.C, plant.Ed, plant.Fd, plant.discrete,
                             "unified solution Riccati (7.294)" if not plant.discrete else "unified solution DTARS (7.299)")
    except NumericsError as exc:
        raise MethodNotApplicable("unified", str(exc)) from None
    L, V = ric.L, ric.V
    gen = fdf_generator(plant, L, V)
    Nd, _ = residual_models(plant, L, V)
    checks = {**ric.checks(), "coinner_error_VNd": coinner_error(Nd), **claimed_indices(plant, L, V)}
    if checks["coinner_error_VNd"] > 1e-6:
        raise NumericsError(f"unified: V N̂_d is not co-inner (max ‖V N̂_d V N̂_d* − I‖ = "
                            f"{checks['coinner_error_VNd']:.2e})")
    w, sig = j_curves(plant, L, V, 200 if plant.n <= CLAIM_MAX_ORDER else 50)
    notes = ["J_{i,ω} = σ_i(V N̂_f(jω)) / ‖V N̂_d‖∞ with ‖V N̂_d‖∞ = 1 is optimal for every i and ω at once "
             "(Ding 2008, Thm 7.15)"]
    if plant.discrete:
        notes.append("DT: L is the one-step predictor (FDF) gain, L = (A X Cᵀ + E_d F_dᵀ)(C X Cᵀ + F_d F_dᵀ)⁻¹")
    names = tuple(f"r{i + 1}" for i in range(plant.m))
    rg = ResidualGenerator(gen, "unified", opts, names,
                           {"L": L, "V": V, "riccati_solution": ric.P, "J_omega": w, "J_sigma": sig})
    return DesignResult(rg, checks=checks, notes=notes)


# ---------------------------------------------------------------------------------------------
# unified-general
# ---------------------------------------------------------------------------------------------
GENERAL_OPTIONS = Map({
    "delta": F(Num("weight δ of the fictitious sensor noise F_d,e = [F_d, δ I]; J_∞ ≈ 1/δ where d is blind",
                   exclusive_minimum=0), default=0.01),
    "epsilon": F(Num("weight ε of a fictitious process noise [.., ε I_n] for modes on the stability boundary not "
                     "excited by d (0: none)", minimum=0), default=0.0),
})


def _general_defect(plant) -> str | None:
    from fdi_cli.design.observer_parity.fdf import detectability_defect

    if plant.m == 0:
        return "the plant has no outputs"
    if plant.kf == 0:
        return "the plant has no additive faults"
    return detectability_defect(plant.A, plant.C, plant.discrete)


def design_unified_general(plant, opts: dict) -> DesignResult:
    """Ding 2008, Sec. 7.11 ((7.303)–(7.309)) by the regularised route:
    E_d,e = [E_d, 0, ε I], F_d,e = [F_d, δ I, 0], then Thm 7.16/7.18. Indices are evaluated with the
    *true* N̂_d."""
    from fdi_cli.numerics.factorization import filter_riccati

    reason = _general_defect(plant)
    if reason:
        raise MethodNotApplicable("unified-general", reason)
    delta, eps = float(opts.get("delta", 0.01)), float(opts.get("epsilon", 0.0))
    n, m = plant.n, plant.m
    Ede = np.hstack([plant.Ed, np.zeros((n, m))])
    Fde = np.hstack([plant.Fd, delta * np.eye(m)])
    if eps > 0:
        Ede = np.hstack([Ede, eps * np.eye(n)])
        Fde = np.hstack([Fde, np.zeros((m, n))])
    else:
        lam = np.linalg.eigvals(plant.A) if n else np.zeros(0)
        rho = float(np.max(np.abs(lam))) if n else 1.0
        for z in lam[plant.time_domain.on_boundary(lam, rho)]:
            M = np.hstack([plant.A - z * np.eye(n), Ede])
            sv = np.linalg.svd(M, compute_uv=False)
            if sv[-1] <= 1e-9 * max(sv[0], 1e-300):
                raise MethodNotApplicable("unified-general", f"the mode λ = {z:.4g} on the stability boundary is not "
                                          "excited by d: no stabilising Riccati solution — set option epsilon > 0")
    try:
        ric = filter_riccati(plant.A, plant.C, Ede, Fde, plant.discrete, "regularised unified Riccati")
    except NumericsError as exc:
        raise MethodNotApplicable("unified-general", f"{exc} — try a larger epsilon") from None
    L, V = ric.L, ric.V
    gen = fdf_generator(plant, L, V)
    checks = {**ric.checks(), "delta": delta, "epsilon": eps, **claimed_indices(plant, L, V)}
    warnings = [f"unified-general: J_∞ ≈ 1/δ = {1 / delta:.4g} is set by the chosen δ (fictitious sensor noise "
                "weight), not by the plant; directions and frequencies where d is blind are amplified by ≈ 1/δ"]
    names = tuple(f"r{i + 1}" for i in range(m))
    w, sig = j_curves(plant, L, V)
    rg = ResidualGenerator(gen, "unified-general", opts, names,
                           {"L": L, "V": V, "riccati_solution": ric.P, "J_omega": w, "J_sigma": sig})
    return DesignResult(rg, checks=checks, warnings=warnings,
                        notes=["general unified solution, regularised by F_d → [F_d, δI], E_d → [E_d, 0] (Sec. 7.11); indices use the true N̂_d"])


METHODS = [
    Method(
        name="unified",
        section="Ding 2008, Sec. 7.10, Thms 7.15–7.18",
        summary="unified solution: FDF with V N̂_d co-inner, optimal for every H_i/H∞ index at once",
        options=Map({}),
        conditions="k_d > 0, rank G_yd = m, (C, A) detectable, rank [A − pI, E_d; C, F_d] = n + m on the jω axis "
                   "(incl. ∞: F_d full row rank) / unit circle",
        applies=unified_defect,
        design=design_unified,
        priority=15,
    ),
    Method(
        name="unified-general",
        section="Ding 2008, Sec. 7.11 (regularised)",
        summary="general unified solution by δ-regularisation: usable with zeros at ∞/on the axis or k_d < m",
        options=GENERAL_OPTIONS,
        conditions="(C, A) detectable, additive faults declared; J_∞ ≈ 1/δ is set by the user",
        applies=_general_defect,
        design=design_unified_general,
        priority=3,
        aliases=("unified_general",),
    ),
]

"""Integrated FAR/FDR design of fault detection systems (Ding 2008, Ch. 12, with the corrections stated below).

Residual generator, L2 evaluation J = ‖r‖₂, threshold and decision logic (12.1)–(12.2) are designed
together. Two dual problems (option ``objective``):

* ``max_fdr`` — PMax-SDF (12.20): the largest set of detectable faults for a given norm-based FAR.
  *Essential form* (Thm 12.2 / Cor. 12.1): R_opt,DE = G_do⁻¹ = M̂_d, i.e. the unified solution
  (FDF with L = (E_dF_dᵀ + Y_dCᵀ)(F_dF_dᵀ)⁻¹, V = (F_dF_dᵀ)^{−1/2}, Thm 7.16; DT Thm 7.18), threshold
  J_th = (1 − FAR) δ_d (12.27) since ‖V N̂_d‖∞ = 1. *General form* (Alg. 12.1 / Thm 12.3, S1–S2
  dropped: rank Ḡ_d < m, zeros on the jω axis or at ∞) by a regularisation (not in the book): F_d → [F_d, δI], E_d → [E_d, 0], the
  directions d cannot reach get gain ≈ 1/δ — the 1/δ channel of (12.29), which contains the PUIDP
  solution. The achieved γ = ‖V N̂_d‖∞ (true N̂_d) is reported and J_th = (1 − FAR) γ δ_d.
* ``min_far`` — PMin-SDFA (12.51): the smallest set of disturbances causing false alarms for a given
  norm-based FDR. *Essential form* (Thm 12.7 / Thm 12.8): R_opt,FA = G_fo⁻¹, the same Riccati routine
  on (E_f, F_f) (12.65) CT, (12.66) DT in the canonical filter-DARE form;
  V N̂_f is co-inner, ξ = ‖V N̂_f‖_− = 1 and J_th = δ_f,min / FDR (12.59). *General form* (Alg. 12.2,
  ‖Ḡ_f‖_− = 0: F_f lacks full row rank, jω zeros, k_f > m) by the same regularisation on the fault
  model, F_f → [F_f, δI]; V is rescaled so that ‖V N̂_f‖∞ = 1 (the normalisation Ḡ_fo = G_fo‖G_∞G_jω‖∞
  of (12.75)); the FDR then refers to the detectable part f* = V N̂_f f of (12.72)–(12.74), ‖f*‖ ≤ ‖f‖.

Norm-based FAR and FDR (Defs. 12.5, 12.7 read as induced gains):
γ = ‖R Ḡ_d‖∞, ξ = ‖R Ḡ_f‖_−, FAR = 1 − J_th/(γ δ_d), FDR = ξ δ_f,min / J_th, both clamped to [0, 1].
They are reported in ``DesignResult.checks`` (``norm_far``, ``norm_fdr``, ``threshold_l2``).
Probabilistic reading used by :func:`fdi_cli.design.integrated.monte_carlo.monte_carlo_rates` (mine, not in the book): the norm-based FAR
is P(J > J_th) for a disturbance of the worst direction whose size ‖d‖₂ is uniform on [0, δ_d] (an
upper bound for any other direction); the norm-based FDR is P(J > J_th) for d = 0 and a fault of the
least detectable direction whose size satisfies δ_f,min/‖f‖₂ uniform on (0, 1].

Evaluation convention: J = ‖r‖₂ = (Σ_k ‖r_k‖² ts)^{1/2} over the whole run (ts → 1 for discrete
plants). The RMS evaluation of :mod:`fdi_cli.evaluation.functions` over a window W [s] (samples for
DT) is J_rms = J/√W, so its threshold is ``threshold_l2``/√W, the convention of :func:`fdi_cli.evaluation.norm.nominal.group_gain`.

Stochastic variant (Sec. 12.4): :func:`fdi_cli.design.integrated.chi2_bounds.chi2_far_bound` gives the
χ² bounds (12.85)/(12.88) of the FAR of the GLR-type statistic for a residual of dimension m_r over s+1 samples.
Monte Carlo check of the norm-based rates: :mod:`fdi_cli.design.integrated.monte_carlo`.

Comparison (Sec. 12.2.4, Thms 12.4–12.6): :func:`fdi_cli.design.integrated.comparison.compare_at_far` designs
several methods at the same norm-based FAR and reports, per test fault, which of them detect it.

No LMIs are used; every Riccati solution is verified by
:func:`fdi_cli.numerics.factorization.filter_riccati` and the co-inner property of the normalised
factor is checked on a frequency grid.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.registry import Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.stability import unstable_mask
from fdi_cli.numerics.statespace import SS
from fdi_cli.spec.schema import F, Map, Num, Str

NAME = "integrated"

OPTIONS = Map({
    "objective": F(Str("max_fdr: maximise the detectable faults for a given FAR (PMax-SDF, Sec. 12.2); "
                       "min_far: minimise the false-alarm disturbances for a given FDR (PMin-SDFA, Sec. 12.3)",
                       enum=["max_fdr", "min_far"]), default="max_fdr"),
    "form": F(Str("essential (Thm 12.2 / Thm 12.8), general (Alg. 12.1 / Alg. 12.2, regularised) or auto "
                  "(essential when its conditions hold)", enum=["auto", "essential", "general"]), default="auto"),
    "far": F(Num("norm-based FAR (Def. 12.5) for objective max_fdr: J_th = (1 − FAR) γ δ_d (12.19)",
                 minimum=0, maximum=1), default=0.0),
    "fdr": F(Num("norm-based FDR (Def. 12.7) for objective min_far: J_th = ξ δ_f,min / FDR (12.14)",
                 exclusive_minimum=0, maximum=1), default=1.0),
    "delta_d": F(Num("L2 bound δ_d of the whole disturbance vector, ‖d‖₂ ≤ δ_d (default: (Σ_g δ_g²)^½ over "
                     "the declared l2-bounded groups, else 1)", exclusive_minimum=0)),
    "delta_f_min": F(Num("smallest fault size to be detected, ‖f‖₂ > δ_f,min (Def. 12.7)",
                         exclusive_minimum=0), default=1.0),
    "delta": F(Num("regularisation δ of the general forms: fictitious sensor noise [F, δ I] (Alg. 12.1: the 1/δ "
                   "channel of (12.29); Alg. 12.2: approximate inverses of the zeros at ∞ / on the axis)",
                   exclusive_minimum=0), default=0.01),
    "epsilon": F(Num("fictitious process noise ε I_n in the general forms for modes on the stability boundary "
                     "not excited by the modelled input (0: none)", minimum=0), default=0.0),
})


# ---------------------------------------------------------------------------------------------
# conditions
# ---------------------------------------------------------------------------------------------
def _fault_model(plant):
    """The plant with (E_d, F_d) := (E_f, F_f): Thm 12.8 is the unified-solution routine on the fault
    model."""
    from fdi_cli.model.plant import DisturbanceGroup

    groups = tuple(DisturbanceGroup(f"f{j}", (j,)) for j in range(plant.kf))
    return replace(plant, Ed=plant.Ef, Fd=plant.Ff, disturbances=groups)


def _basic_defect(plant) -> str | None:
    from fdi_cli.design.observer_parity.fdf import detectability_defect

    if plant.m == 0:
        return "the plant has no outputs"
    if plant.kf == 0:
        return "the plant has no additive faults (the FDR of Def. 12.7 is undefined)"
    return detectability_defect(plant.A, plant.C, plant.discrete)


def max_fdr_essential_defect(plant) -> str | None:
    """S1–S2 of Thm 12.1 in state space (Cor. 12.1 = Thms 7.16/7.18): k_d > 0, rank Ḡ_d = m,
    detectable, rank [A − pI, E_d; C, F_d] = n + m on the stability boundary (F_d full row rank, CT)."""
    from fdi_cli.design.optimal.unified import unified_defect

    return _basic_defect(plant) or unified_defect(plant)


def min_far_essential_defect(plant) -> str | None:
    """Conditions of Thm 12.8 ((12.52)–(12.54)): k_f ≥ m with rank Ḡ_f = m, detectable,
    rank [A − pI, E_f; C, F_f] = n + m on the stability boundary (F_f full row rank in CT)."""
    from fdi_cli.design.optimal.unified import boundary_rank_defect, disturbance_rank

    base = _basic_defect(plant)
    if base:
        return base
    if plant.kf < plant.m:
        return (f"k_f = {plant.kf} < m = {plant.m}: the extended form of Thm 12.9 (stable left inverse G_fo⁻) is "
                "needed, which this module does not implement — use objective max_fdr")
    rk = disturbance_rank(_fault_model(plant))
    if rk < plant.m:
        return (f"normal rank of G_yf is {rk} < m = {plant.m}: Ḡ_f is not surjective (Thm 12.9 extended form, "
                "not implemented) — use objective max_fdr")
    return boundary_rank_defect(plant.A, plant.Ef, plant.C, plant.Ff, plant.discrete, "f")


def min_far_general_defect(plant) -> str | None:
    from fdi_cli.design.optimal.unified import disturbance_rank

    base = _basic_defect(plant)
    if base:
        return base
    rk = disturbance_rank(_fault_model(plant))
    if rk < plant.m:
        return (f"normal rank of G_yf is {rk} < m = {plant.m} (e.g. k_f < m): the regularised Alg. 12.2 would give "
                "the directions no fault reaches a gain ≈ 1/δ on d; the extended form (Thm 12.9) is not "
                "implemented — use objective max_fdr")
    return None


def _applies(plant) -> str | None:
    """Applicable when the weakest form (max_fdr, Alg. 12.1 regularised) applies: outputs, faults,
    (C, A) detectable, and unknown inputs d (the FAR of Def. 12.5 needs γ δ_d > 0)."""
    base = _basic_defect(plant)
    if base:
        return base
    if plant.kd == 0:
        return "the plant has no unknown inputs d: the norm-based FAR of Def. 12.5 is undefined (γ δ_d = 0)"
    return None


# ---------------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------------
def default_delta_d(plant) -> float:
    """‖d‖₂ ≤ (Σ_g δ_g²)^½ for l2-bounded groups (each ‖d_g‖₂ ≤ δ_g); 1 when none is declared."""
    b = [g.bound for g in plant.disturbances if g.bound_kind == "l2" and g.bound is not None]
    return float(math.sqrt(sum(x * x for x in b))) if b else 1.0


def clamp01(x: float) -> float:
    return float(min(1.0, max(0.0, x)))


def norm_far(jth: float, gamma: float, delta_d: float) -> float:
    """FAR = 1 − J_th/(γ δ_d) (Def. 12.5, (12.8)), clamped to [0, 1]; 0 when γ δ_d = 0."""
    if gamma * delta_d <= 0:
        return 0.0
    return clamp01(1.0 - jth / (gamma * delta_d))


def norm_fdr(jth: float, xi: float, delta_f_min: float) -> float:
    """FDR = ξ δ_f,min / J_th (Def. 12.7, (12.13)), clamped to [0, 1] (J_th = 0: 1 if ξ > 0)."""
    if jth <= 0:
        return 1.0 if xi > 0 else 0.0
    return clamp01(xi * delta_f_min / jth)


def _index_curves(Nd: SS, Nf: SS, gamma: float, npts: int = 200):
    """ω grid and the curves J_{i,ω} = σ_i(V N̂_f(jω)) / ‖V N̂_d‖∞ (Fig. 12.8)."""
    from fdi_cli.numerics.norms import frequency_grid, sigma_over_frequency

    w = np.concatenate([[0.0], frequency_grid([Nd, Nf] if Nd.n_inputs else [Nf], npts)])
    sig = sigma_over_frequency(Nf, w)
    return w, (sig / gamma if gamma > 0 else sig)


def _reraise(exc: MethodNotApplicable, form: str) -> MethodNotApplicable:
    return MethodNotApplicable(NAME, f"{form}: {exc.condition}")


# ---------------------------------------------------------------------------------------------
# the two problems
# ---------------------------------------------------------------------------------------------
def _max_fdr(plant, opts, form):
    """PMax-SDF: Cor. 12.1 (essential) or Alg. 12.1 by regularisation (general)."""
    from fdi_cli.design.optimal.unified import design_unified, design_unified_general
    from fdi_cli.numerics.factorization import coinner_error

    ess = max_fdr_essential_defect(plant)
    if form == "essential" and ess:
        raise MethodNotApplicable(NAME, f"Thm 12.2 / Cor. 12.1 (essential PMax-SDF, S1–S2 of Thm 12.1): {ess}; "
                                  "use form: general (Alg. 12.1)")
    if form == "auto":
        form = "general" if ess else "essential"
    notes, warnings = [], []
    if form == "essential":
        try:
            res = design_unified(plant, {})
        except MethodNotApplicable as exc:
            raise _reraise(exc, "Cor. 12.1 (unified solution)") from None
        section = "Ding 2008, Thm 12.2 / Cor. 12.1 (unified solution, Thm 7.16 CT / 7.18 DT)"
        notes.append("R_opt,DE = G_do⁻¹ = M̂_d (12.25)–(12.26): V N̂_d is co-inner, ‖V N̂_d‖∞ = 1, and every "
                     "J_{i,ω} is maximal at once; J_th = (1 − FAR) δ_d (12.27)")
    else:
        if plant.discrete:
            warnings.append("Alg. 12.1 is stated for continuous time; the regularised form is applied to the "
                            "discrete plant as well (unit circle in place of the jω axis)")
        try:
            res = design_unified_general(plant, {"delta": opts.get("delta", 0.01),
                                                 "epsilon": opts.get("epsilon", 0.0)})
        except MethodNotApplicable as exc:
            raise _reraise(exc, "Alg. 12.1 (regularised)") from None
        section = "Ding 2008, Alg. 12.1 / Thm 12.3 (regularised: F_d → [F_d, δI], E_d → [E_d, 0])"
        if ess:
            notes.append(f"essential form not applicable ({ess}); general form used")
        notes.append(f"Alg. 12.1 regularised: F_d → [F_d, δ I], E_d → [E_d, 0] with δ = {opts.get('delta', 0.01):g}; "
                     "directions and frequencies d does not reach get gain ≈ 1/δ (the 1/δ channel of (12.29), "
                     "containing the PUIDP solution, Thm 12.4); J_th = (1 − FAR) γ δ_d with the achieved γ")
        warnings.append(f"Alg. 12.1 (regularised): the fault gain in the directions decoupled from d is ≈ 1/δ = "
                        f"{1 / opts.get('delta', 0.01):.4g}, set by the option delta; very small δ gives huge gains")
    L, V = res.generator.matrices["L"], res.generator.matrices["V"]
    ric = {k: v for k, v in res.checks.items() if k.startswith("riccati")}
    checks = {"form": form, **ric}
    if form == "essential":
        from fdi_cli.design.optimal.unified import residual_models

        checks["coinner_error_VNd"] = coinner_error(residual_models(plant, L, V)[0])
    return L, V, form, section, checks, notes, warnings, res.generator.matrices.get("riccati_solution")


def _min_far(plant, opts, form):
    """PMin-SDFA: Thm 12.8 (essential) or Alg. 12.2 by regularisation (general)."""
    from fdi_cli.design.optimal.unified import design_unified, design_unified_general, residual_models
    from fdi_cli.numerics.factorization import coinner_error
    from fdi_cli.numerics.norms import hinf_norm

    ess = min_far_essential_defect(plant)
    if form == "essential" and ess:
        raise MethodNotApplicable(NAME, f"Thm 12.8 (essential PMin-SDFA, (12.52)–(12.54)): {ess}; "
                                  "use form: general (Alg. 12.2)")
    if form == "auto":
        form = "general" if ess else "essential"
    fm = _fault_model(plant)
    notes, warnings = [], []
    if form == "essential":
        try:
            res = design_unified(fm, {})
        except MethodNotApplicable as exc:
            raise _reraise(exc, "Thm 12.8") from None
        L, V = res.generator.matrices["L"], res.generator.matrices["V"]
        checks = {"form": form, **{k: v for k, v in res.checks.items() if k.startswith("riccati")}}
        checks["coinner_error_VNf"] = coinner_error(residual_models(plant, L, V)[1])
        if checks["coinner_error_VNf"] > defaults["claim_rtol"]:
            raise NumericsError(f"{NAME}: V N̂_f is not co-inner (error {checks['coinner_error_VNf']:.2e})")
        section = "Ding 2008, Thm 12.7 / Thm 12.8 ((12.65) CT, (12.66) DT in filter-DARE form)"
        notes.append("R_opt,FA = G_fo⁻¹ (12.55): V N̂_f is co-inner, every σ_i(V N̂_f(jω)) = 1 (flat index curve, "
                     "(12.58)), ‖r‖₂ ≈ ‖f‖₂ for weak disturbances (12.60); J_th = δ_f,min / FDR (12.59)")
        kappa = 1.0
    else:
        gd = min_far_general_defect(plant)
        if gd:
            raise MethodNotApplicable(NAME, f"Alg. 12.2 (regularised): {gd}")
        if plant.discrete:
            warnings.append("Alg. 12.2 is stated for continuous time; the regularised form is applied to the "
                            "discrete plant as well")
        try:
            res = design_unified_general(fm, {"delta": opts.get("delta", 0.01), "epsilon": opts.get("epsilon", 0.0)})
        except MethodNotApplicable as exc:
            raise _reraise(exc, "Alg. 12.2 (regularised)") from None
        L, V = res.generator.matrices["L"], res.generator.matrices["V"]
        kappa = hinf_norm(residual_models(plant, L, V)[1])
        if not kappa > 0:
            raise NumericsError(f"{NAME}: the regularised fault model gives V N̂_f = 0")
        V = V / kappa
        checks = {"form": form, **{k: v for k, v in res.checks.items() if k.startswith("riccati")},
                  "normalisation_kappa": kappa}
        section = "Ding 2008, Alg. 12.2 (regularised: F_f → [F_f, δI], E_f → [E_f, 0])"
        if ess:
            notes.append(f"essential form not applicable ({ess}); general form used")
        notes.append(f"Alg. 12.2 regularised: F_f → [F_f, δ I], E_f → [E_f, 0] with δ = {opts.get('delta', 0.01):g}, "
                     f"V rescaled by 1/κ, κ = {kappa:.6g}, so that ‖V N̂_f‖∞ = 1 ((12.75)); the FDR refers to the "
                     "detectable part f* = V N̂_f f, ‖f*‖₂ ≤ ‖f‖₂ (12.72)–(12.74), with ξ* = 1")
    return L, V, form, section, checks, notes, warnings, res.generator.matrices.get("riccati_solution")


def design_integrated(plant, opts: dict) -> DesignResult:
    """Ding 2008, Ch. 12: Cor. 12.1 / Alg. 12.1 (objective max_fdr) and Thm 12.8 / Alg. 12.2 (objective
    min_far), corrected (γ, ξ as induced gains; ξ as the inf over ω; 0.1679)."""
    from fdi_cli.design.optimal.unified import fdf_generator, residual_models
    from fdi_cli.numerics.norms import hinf_norm, hminus_details

    reason = _applies(plant)
    if reason:
        raise MethodNotApplicable(NAME, reason)
    objective = opts.get("objective") or "max_fdr"
    form = opts.get("form") or "auto"
    far = float(opts.get("far") if opts.get("far") is not None else 0.0)
    fdr = float(opts.get("fdr") if opts.get("fdr") is not None else 1.0)
    delta_d = float(opts["delta_d"]) if opts.get("delta_d") is not None else default_delta_d(plant)
    dfmin = float(opts.get("delta_f_min") or 1.0)
    solve = _max_fdr if objective == "max_fdr" else _min_far
    L, V, form, section, checks, notes, warnings, P = solve(plant, opts, form)
    Nd, Nf = residual_models(plant, L, V)
    gamma = hinf_norm(Nd) if plant.kd else 0.0
    hm = hminus_details(Nf)
    xi = float(hm["value"])
    if objective == "max_fdr":
        jth = (1.0 - far) * gamma * delta_d  # (12.19); = (1 − FAR) δ_d for the essential form (12.27)
        xi_fdr = xi
        far_out, fdr_out = norm_far(jth, gamma, delta_d), norm_fdr(jth, xi, dfmin)
        if form == "essential" and abs(gamma - 1.0) > 1e-6:
            raise NumericsError(f"{NAME}: ‖V N̂_d‖∞ = {gamma:.8g} ≠ 1 for the unified solution (co-inner check failed)")
    else:
        xi_fdr = 1.0 if form == "general" else xi  # w.r.t. f* in the general form (12.74)
        jth = xi_fdr * dfmin / fdr  # (12.14) / (12.59)
        far_out, fdr_out = norm_far(jth, gamma, delta_d), norm_fdr(jth, xi_fdr, dfmin)
        if form == "essential" and abs(xi - 1.0) > 1e-5:
            raise NumericsError(f"{NAME}: ‖V N̂_f‖_− = {xi:.8g} ≠ 1 for the PMin-SDFA filter")
    if xi <= 1e-10 * max(1.0, float(hinf_norm(Nf))):
        warnings.append("ξ = ‖R Ḡ_f‖_− = 0 (strictly proper fault channel, zeros on the axis or k_f > m): the "
                        "norm-based FDR of Def. 12.7 is 0 for the least detectable fault; use objective min_far with "
                        "form general (Alg. 12.2, detectable part f*) or a test-fault comparison (compare_at_far)")
    if plant.kf > plant.m:
        warnings.append(f"k_f = {plant.kf} > m = {plant.m}: ξ is the H− index over the m singular values; faults "
                        "in the right null space of Ḡ_f are not detectable")
    from fdi_cli.numerics.zeros import invariant_zeros

    if plant.n and plant.kf == plant.m:
        z = invariant_zeros(plant.A, plant.Ef, plant.C, plant.Ff)
        bad = z[unstable_mask(z, plant.discrete, zeros=True)]
        if np.isfinite(bad).any():
            warnings.append(f"non-minimum-phase fault channel (invariant zeros {np.array2string(bad[np.isfinite(bad)], precision=4)}"
                            "): G_fo⁻¹ replaces them by their mirror images; the fault estimate ‖r‖₂ ≈ ‖f‖₂ holds in "
                            "energy, not in shape")
    w, curves = _index_curves(Nd, Nf, gamma)
    checks.update({
        "objective": objective, "far": far if objective == "max_fdr" else None,
        "fdr": fdr if objective == "min_far" else None, "delta_d": delta_d, "delta_f_min": dfmin,
        "gamma_Rd_hinf": gamma, "xi_Rf_hminus": xi, "xi_omega": hm["omega"],
        "xi_used_for_fdr": xi_fdr, "Rf_hinf": float(hinf_norm(Nf)),
        "threshold_l2": jth,
        "norm_far": far_out, "norm_fdr": fdr_out,
        "J_0": xi / gamma if gamma > 0 else math.inf,
        "J_inf": float(np.max(curves[:, 0])) if curves.size and gamma > 0 else math.inf,
        "evaluation": "J = ‖r‖₂ over the run (Σ ‖r_k‖² ts)^½; RMS over W: threshold J_th/√W",
    })
    if objective == "min_far" and delta_d > 0 and gamma > 0 and jth > gamma * delta_d:
        notes.append(f"J_th = {jth:.6g} ≥ γ δ_d = {gamma * delta_d:.6g}: no disturbance within the bound causes a false "
                     "alarm (norm-based FAR = 0)")
    gen = fdf_generator(plant, L, V)
    names = tuple(f"r{i + 1}" for i in range(V.shape[0]))
    mats = {"L": L, "V": V, "riccati_solution": P, "J_omega": w, "J_sigma": curves}
    rg = ResidualGenerator(gen, NAME, opts, names, mats)
    notes.insert(0, f"{section}; threshold J_th = {jth:.6g} for J = ‖r‖₂")
    return DesignResult(rg, checks=checks, warnings=warnings, notes=notes)


METHODS = [Method(
    name=NAME,
    section="Ding 2008, Ch. 12 (Sec. 12.1–12.4: Thm 12.2 / Alg. 12.1, Thm 12.8 / Alg. 12.2)",
    summary="integrated FAR/FDR design: max FDR for a given norm-based FAR (unified solution / Alg. 12.1) or "
            "min FAR for a given FDR (Thm 12.8 / Alg. 12.2); threshold and norm-based FAR/FDR reported",
    options=OPTIONS,
    conditions="faults declared, (C, A) detectable; max_fdr: k_d > 0 (essential: rank Ḡ_d = m, no zeros of the "
               "d-model on the jω axis or at ∞; else regularised Alg. 12.1); min_far: rank Ḡ_f = m (essential: "
               "rank [A − pI, E_f; C, F_f] = n + m on the boundary; else regularised Alg. 12.2)",
    applies=_applies,
    design=design_integrated,
    priority=3,
)]

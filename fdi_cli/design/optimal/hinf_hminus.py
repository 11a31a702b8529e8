"""Analytic H∞ to H− design (Ding 2008, Sec. 7.9.5, Thm 7.14, Alg. 7.8).

The observer is the CIOF of the *fault* model: with the stabilising solution of the filter Riccati
equation of (E_f, F_f) (CT (7.268), DT (7.269) with the corrected gain L₀ = (AXCᵀ + E_fF_fᵀ)(F_fF_fᵀ +
CXCᵀ)⁻¹), V̄ N̂_f is co-inner, so every singular value of V₀N̂_f = αV̄N̂_f equals α on
the whole axis: ‖V₀N̂_f‖_− = ‖V₀N̂_f‖∞ = α. Robustness enters only through α (7.279)/(7.280):
0 < α < γ/‖V̄N̂_{d,0}‖∞ gives ‖V₀N̂_d‖∞ < γ, and the ratio ‖V₀N̂_f‖_−/‖V₀N̂_d‖∞ = 1/‖V̄N̂_{d,0}‖∞ is
independent of α (Remark 7.13, with VF_f in place of the printed VF_d).

The iterated LMI designs (7.257)/(7.266) of Sec. 7.9.3–7.9.4 (``h2-to-hminus``, ``hinf-to-hminus-lmi``)
are not delivered in this module (see the issue report).
"""

from __future__ import annotations

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.optimal.unified import boundary_rank_defect, fdf_generator, residual_models
from fdi_cli.design.registry import Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.spec.schema import AnyOf, F, Map, Num, Str

OPTIONS = Map({
    "gamma": F(Num("robustness bound γ: ‖V₀ N̂_d‖∞ < γ (7.279)", exclusive_minimum=0)),
    "alpha": F(AnyOf(Num(exclusive_minimum=0), Str(enum=["max"]), expected="a number > 0 or 'max'",
                     doc="gain α of V₀ = α V̄ (the H− and H∞ index of V₀N̂_f); 'max' = 0.99 γ/‖V̄N̂_d,0‖∞"),
               default=1.0),
})


def _defect(plant) -> str | None:
    from fdi_cli.design.observer_parity.fdf import detectability_defect

    if plant.m == 0:
        return "the plant has no outputs"
    if plant.kf < plant.m:
        return (f"N̂_f is not surjective (k_f = {plant.kf} < m = {plant.m}); Alg. 7.8 needs rank "
                "[A − pI, E_f; C, F_f] = n + m — use unified (or an H− LMI design for injective N̂_f)")
    det = detectability_defect(plant.A, plant.C, plant.discrete)
    if det:
        return det
    return boundary_rank_defect(plant.A, plant.Ef, plant.C, plant.Ff, plant.discrete, "f")


def design_hinf_to_hminus(plant, opts: dict) -> DesignResult:
    """Ding 2008, Thm 7.14 / Alg. 7.8 (CT (7.268), (7.270); DT (7.269), (7.271) corrected)."""
    from fdi_cli.numerics.factorization import coinner_error, filter_riccati
    from fdi_cli.numerics.norms import hinf_norm

    reason = _defect(plant)
    if reason:
        raise MethodNotApplicable("hinf-to-hminus", reason)
    try:
        ric = filter_riccati(plant.A, plant.C, plant.Ef, plant.Ff, plant.discrete, "Alg. 7.8 Riccati (7.268)/(7.269)")
    except NumericsError as exc:
        raise MethodNotApplicable("hinf-to-hminus", str(exc)) from None
    L0, Vbar = ric.L, ric.V
    Nd0, Nf0 = residual_models(plant, L0, Vbar)
    rd0 = hinf_norm(Nd0) if plant.kd else 0.0
    gamma, alpha = opts.get("gamma"), opts.get("alpha", 1.0)
    if alpha == "max":
        if gamma is None:
            raise MethodNotApplicable("hinf-to-hminus", "alpha: max needs the option gamma")
        alpha = 0.99 * gamma / rd0 if rd0 > 0 else 1.0
    alpha = float(alpha)
    if gamma is not None and rd0 > 0 and alpha >= gamma / rd0:
        raise MethodNotApplicable("hinf-to-hminus", f"alpha = {alpha:.6g} violates (7.279): α < γ/‖V̄N̂_d,0‖∞ = "
                                  f"{gamma / rd0:.6g}")
    V0 = alpha * Vbar
    gen = fdf_generator(plant, L0, V0)
    ce = coinner_error(Nf0)
    if ce > 1e-6:
        raise NumericsError(f"hinf-to-hminus: V̄ N̂_f is not co-inner (max ‖V̄N̂_f V̄N̂_f* − I‖ = {ce:.2e})")
    checks = {**ric.checks(), "coinner_error_VNf": ce, "alpha": alpha, "gamma": gamma,
              "Rd_hinf_normalised": rd0, "alpha_bound": (gamma / rd0) if (gamma and rd0 > 0) else None,
              "claimed_Sf_hminus": alpha, "claimed_Sf_hinf": alpha, "claimed_Rd_hinf": alpha * rd0,
              "claimed_J_0": (1.0 / rd0) if rd0 > 0 else np.inf}
    names = tuple(f"r{i + 1}" for i in range(plant.m))
    rg = ResidualGenerator(gen, "hinf-to-hminus", opts, names, {"L": L0, "V": V0, "riccati_solution": ric.P})
    notes = ["all singular values of V₀N̂_f equal α on the whole axis (V̄N̂_f co-inner); the H−/H∞ ratio "
             "1/‖V̄N̂_d,0‖∞ does not depend on α (Ding 2008, Remark 7.13)"]
    return DesignResult(rg, checks=checks, notes=notes)


METHODS = [Method(
    name="hinf-to-hminus",
    invariance=("the same residual in other state coordinates; it depends on the units of the faults (a sensor fault is "
                "in the units of its output): V̄ N̂_f is co-inner, every fault direction gets the same gain in its own "
                "units (Ding 2008, Sec. 7.9.5, Thm 7.14)"),
    section="Ding 2008, Sec. 7.9.5, Thm 7.14, Alg. 7.8",
    summary="analytic H∞/H− design: CIOF of the fault model, all fault singular values equal α",
    options=OPTIONS,
    conditions="k_f ≥ m, rank [A − pI, E_f; C, F_f] = n + m on the jω axis (F_f full row rank) / unit circle, "
               "(C, A) detectable",
    applies=_defect,
    design=design_hinf_to_hminus,
    priority=4,
    aliases=("hinf_to_hminus",),
)]

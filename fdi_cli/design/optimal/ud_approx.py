"""Approximate unknown-input decoupling by a low-rank approximation of the distribution matrices
(Ding 2008, Sec. 7.3.1, Alg. 7.2).

``ud-approx-matrix``: when the PUIDP is unsolvable (rank [E_d; F_d] ≥ m), replace [E_d; F_d] by its
Eckart–Young truncation (7.80)–(7.83)

    [E_d; F_d] = U Σ Vᵀ,   [Ê_d; F̂_d] = U diag(σ₁, …, σ_r, 0, …, 0) Vᵀ,   r = m − 1 by default

(the printed condition (7.78) "rank = k_d < m" means rank ≤ m − 1), and design an exact
decoupling residual generator for the approximated model with the numerical UIDO of Ch. 6
(:func:`fdi_cli.design.decoupling.uio.design_uido`, Alg. 6.12). The approximation errors are ‖Δ‖₂ = σ_{r+1} and
‖Δ‖_F = (Σ_{i>r} σ_i²)^{1/2} (the book prints Σσ_i); the SVD truncation is optimal in both
norms, so the ``norm`` option only selects the error that is reported.

With the approximation decoupled, the true disturbance acts through the error model only (7.89)–(7.91):
r_d = R(ΔF_d + C(pI − A + LC)⁻¹(ΔE_d − LΔF_d)) d — the claimed ‖R_d‖∞ is computed from the generator
composed with the *error* model (A, ΔE_d, C, ΔF_d), the achieved one (pipeline) from the true plant.
This is a baseline: direct optimisation (``unified``, ``parity-opt``) is never worse (Sec. 7.3.3, Claim).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.registry import Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.spec.schema import F, Map, Num, Str

METHOD = "ud-approx-matrix"


def _options() -> Map:
    from fdi_cli.design.decoupling.uio import UIDO_OPTIONS

    keep = {k: v for k, v in UIDO_OPTIONS.fields.items() if k not in ("decouple", "equivalent_fdf")}
    return Map({
        "rank": F(Num("rank r of the approximation [Ê_d; F̂_d] (default m − 1; must be < m)", integer=True,
                      minimum=0)),
        "norm": F(Str(enum=["fro", "2"], doc="norm of the reported approximation error (the SVD truncation is "
                                             "optimal in both, Eckart–Young)"), default="fro"),
        **keep,
    }, exclusive=UIDO_OPTIONS.exclusive)


def low_rank_disturbance(Ed: np.ndarray, Fd: np.ndarray, r: int) -> dict:
    """Alg. 7.2, steps (7.80)–(7.83): the rank-r truncation of [E_d; F_d] and its errors."""
    n = Ed.shape[0]
    M = np.vstack([Ed, Fd])
    U, sv, Vt = np.linalg.svd(M, full_matrices=False)
    Mh = (U[:, :r] * sv[:r]) @ Vt[:r]
    return {"Ed_hat": Mh[:n], "Fd_hat": Mh[n:], "singular_values": sv,
            "error_2": float(sv[r]) if sv.size > r else 0.0,
            "error_fro": float(np.sqrt(np.sum(sv[r:] ** 2))),
            "error_2_check": float(np.linalg.norm(M - Mh, 2)) if M.size else 0.0}


def _applies(plant) -> str | None:
    if plant.m == 0:
        return "the plant has no outputs"
    if plant.kd == 0:
        return "the plant has no unknown inputs d (nothing to decouple)"
    if plant.kf == 0:
        return "the plant has no additive faults"
    rk = np.linalg.matrix_rank(np.vstack([plant.Ed, plant.Fd]))
    if rk < plant.m:
        return (f"rank [E_d; F_d] = {rk} < m = {plant.m}: no approximation is needed — use an exact-decoupling "
                "method of Ch. 6 (uido)")
    return None


def design_ud_approx_matrix(plant, opts: dict) -> DesignResult:
    """Ding 2008, Alg. 7.2 (Sec. 7.3.1) followed by Alg. 6.12 (``uido``) on the approximated model."""
    from fdi_cli.design.decoupling.uio import design_uido
    from fdi_cli.model.internal import internal_form
    from fdi_cli.numerics.norms import hinf_norm, stable_part

    reason = _applies(plant)
    if reason:
        raise MethodNotApplicable(METHOD, reason, ["uido"])
    m = plant.m
    r = int(opts["rank"]) if opts.get("rank") is not None else m - 1
    if r >= m:
        raise MethodNotApplicable(METHOD, f"option rank = {r} must be below m = {m} (decoupling condition (7.78))")
    ap = low_rank_disturbance(plant.Ed, plant.Fd, r)
    if abs(ap["error_2"] - ap["error_2_check"]) > 1e-9 * max(ap["singular_values"][0], 1e-300):
        raise NumericsError(f"{METHOD}: ‖[ΔE_d; ΔF_d]‖₂ = {ap['error_2_check']:.6g} differs from σ_(r+1) = "
                            f"{ap['error_2']:.6g}")
    approx = replace(plant, Ed=ap["Ed_hat"], Fd=ap["Fd_hat"], disturbances=())
    uopts = {k: v for k, v in opts.items() if k not in ("rank", "norm")}
    try:
        inner = design_uido(approx, uopts)
    except MethodNotApplicable as exc:
        raise MethodNotApplicable(METHOD, f"exact decoupling of the rank-{r} approximation failed: {exc.condition}") \
            from None
    gen = inner.generator.system
    # claimed disturbance transfer: the generator composed with the error model (7.89)–(7.91)
    err = replace(plant, Ed=plant.Ed - ap["Ed_hat"], Fd=plant.Fd - ap["Fd_hat"], disturbances=())
    form_err = internal_form(err, gen)
    form_hat = internal_form(approx, gen)
    stable = gen.is_stable()
    checks = {"approx_rank": r, "rank_Ed_Fd": int(np.sum(ap["singular_values"] > 1e-12 * ap["singular_values"][0])),
              "singular_values_Ed_Fd": ap["singular_values"].tolist(),
              "approx_error_2": ap["error_2"], "approx_error_fro": ap["error_fro"],
              "approx_error": ap["error_fro"] if opts.get("norm", "fro") == "fro" else ap["error_2"],
              "uido": {k: v for k, v in inner.checks.items() if isinstance(v, (int, float, str, bool))}}
    if stable:
        Rd_hat = stable_part(form_hat.block("d"))
        checks["decoupling_of_approximation_hinf"] = hinf_norm(Rd_hat)
        checks["claimed_Rd_hinf"] = hinf_norm(stable_part(form_err.block("d")))
        if plant.kf:
            checks["claimed_Sf_hinf"] = hinf_norm(stable_part(form_err.block("f")))
        ref = max(checks.get("claimed_Sf_hinf", 0.0), checks["claimed_Rd_hinf"], 1e-300)
        if checks["decoupling_of_approximation_hinf"] > 1e-6 * ref:
            raise NumericsError(f"{METHOD}: the generator does not decouple the approximated disturbance "
                                f"(‖R Ĝ_d‖∞ = {checks['decoupling_of_approximation_hinf']:.3e})")
    mats = dict(inner.generator.matrices)
    mats.update({"Ed_hat": ap["Ed_hat"], "Fd_hat": ap["Fd_hat"]})
    rg = ResidualGenerator(gen, METHOD, opts, inner.generator.residuals, mats)
    notes = [f"[Ê_d; F̂_d] = rank-{r} SVD truncation of [E_d; F_d] (Ding 2008, Alg. 7.2), decoupled exactly by "
             "uido (Alg. 6.12); the disturbance acts through ΔE_d, ΔF_d only (7.89)–(7.91)",
             "approximate decoupling is a baseline: unified / parity-opt are never worse (Sec. 7.3.3, Claim)"]
    return DesignResult(rg, checks=checks, warnings=list(inner.warnings), notes=notes + list(inner.notes))


METHODS = [Method(
    name=METHOD,
    invariance=("depends on the state coordinates and the output units by its definition: the Eckart–Young truncation of "
                "[E_d; F_d] (Ding 2008, Sec. 7.3.1, (7.80)–(7.83)) is optimal in the norm of the given coordinates"),
    section="Ding 2008, Sec. 7.3.1, Alg. 7.2",
    summary="approximate decoupling: exact UIDO design for the rank-(m−1) SVD truncation of [E_d; F_d]",
    options=_options(),
    conditions="k_d > 0, faults declared, rank [E_d; F_d] ≥ m (perfect decoupling of the true model unsolvable)",
    applies=_applies,
    design=design_ud_approx_matrix,
    priority=1,
    aliases=("ud_approx_matrix",),
)]

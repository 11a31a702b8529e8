"""H2-optimal fault identification filter (the H2 counterpart of Ding 2008, (14.19)/(14.26), Secs. 14.3–14.4;
not in the book, which treats the H∞ OFIP only)::

    min_{R ∈ RH∞}  ‖[ w I − R Ḡ_f ,  ρ R Ḡ_d ]‖₂           (f̂ = R r, r = y − ŷ of the FDF, as fid-optimal)

On the generalised plant of :func:`fdi_cli.design.identification.optimal.optimal_setup` (x_a = [x_FDF; x_W],
y = C_y x_a + D_y v, z = C_z x_a + D_z v, v = [ρ-scaled d; f]) this is the H2 (Kalman) filtering problem
for z, solved exactly by one Riccati equation (Lemma 7.4/7.5 machinery):

* continuous time: ‖·‖₂ < ∞ needs D_z = D_R D_y; with D_y D_yᵀ > 0 (regular problem) D_R = D_z D_yᵀ(D_y D_yᵀ)⁻¹
  is forced, L = (Y C_yᵀ + B D_yᵀ)(D_y D_yᵀ)⁻¹ with the filter CARE for Y, and the optimum is
  tr(C̃ Y C̃ᵀ)^{1/2}, C̃ = C_z − D_R C_y. A singular problem (D_y D_yᵀ singular, e.g. process faults and
  disturbances without feedthrough) or D_z outside the row space of D_y (‖·‖₂ = ∞ for every R) is refused.
* discrete time: the filtered (a-posteriori) Kalman estimate ẑ(k|k): with the filter DARE for X,
  Σ = C_y X C_yᵀ + D_y D_yᵀ, L = (A X C_yᵀ + B D_yᵀ)Σ⁻¹, D_R = (C_z X C_yᵀ + D_z D_yᵀ)Σ⁻¹ and the optimum
  tr(C_z X C_zᵀ + D_z D_zᵀ − D_R Σ D_Rᵀ)^{1/2}.

R = (A − L C_y, L, C_z − D_R C_y, D_R). The claimed optimum is checked against the H2 norm of the exported
generator composed with the plant (:func:`fdi_cli.numerics.norms.h2_norm`, relative 1e-6).
"""

from __future__ import annotations

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.identification.optimal import (
    OPTIMAL_OPTIONS,
    _applies,
    optimal_error_system,
    optimal_notes,
    optimal_setup,
)
from fdi_cli.design.registry import Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.statespace import SS, series
from fdi_cli.numerics.timedomain import TimeDomain
from fdi_cli.spec.schema import Map

H2 = "fid-optimal-h2"


def _feedthrough_defect(aug: dict) -> str | None:
    """The continuous-time conditions on the feedthroughs of the augmented problem (module docstring): D_y D_yᵀ
    nonsingular (a proper filter attains the infimum) and D_z = D_R D_y solvable (a finite H2 norm); None, or the
    failed one."""
    Dy, Dz = aug["Dy"], aug["Dz"]
    Rn, m = Dy @ Dy.T, Dy.shape[0]
    rk = int(np.linalg.matrix_rank(Rn, tol=1e-12 * max(float(np.linalg.norm(Rn)), 1e-300)))
    if rk < m:
        return (f"singular H2 problem: rank [ρF_d, F_f] = {rk} < m = {m} (some output has no direct feedthrough of d "
                "or f): the infimum is not attained by a proper filter; use fid-optimal (H∞) or model measurement "
                "noise as a disturbance with F_d")
    res = float(np.linalg.norm(Dz - np.linalg.solve(Rn, Dy @ Dz.T).T @ Dy))
    if res > 1e-9 * max(1.0, float(np.linalg.norm(Dz)), float(np.linalg.norm(Dy))):
        return (f"w(∞)I − R(∞)F_f and R(∞)ρF_d cannot both vanish (residual {res:.2e}): with these feedthroughs "
                "the continuous-time H2 norm is infinite for every R; use a strictly proper weighting w")
    return None


def _needs(plant, opts: dict) -> str | None:
    """The feedthrough conditions of the continuous-time problem (:func:`_feedthrough_defect`), checked before the
    Riccati equation."""
    if plant.discrete:
        return None
    try:
        aug = optimal_setup(plant, opts, H2)[-1]
    except (MethodNotApplicable, NumericsError):  # the FDF or the weighting: the design meets the same refusal
        return None
    return _feedthrough_defect(aug)


def h2_filter(aug: dict, discrete: bool, method: str = H2):
    """The H2-optimal estimator of z from y (module docstring): returns (R as SS without ts, J, info)."""
    from fdi_cli.numerics.factorization import solve_filter_riccati

    A, B, Cy, Dy, Cz, Dz = (aug[k] for k in ("A", "B", "Cy", "Dy", "Cz", "Dz"))
    Rn = Dy @ Dy.T
    riccati = "the H2 filter Riccati equation"
    try:
        if discrete:  # the discrete H2 filter has its own formula (feedthrough D_R from the DARE)
            ric = solve_filter_riccati(A, Cy, B @ B.T, Rn, B @ Dy.T, True, riccati)
            X, Sg, L = ric.P, ric.H, ric.L
            DR = np.linalg.solve(Sg.T, (Cz @ X @ Cy.T + Dz @ Dy.T).T).T
            J2 = float(np.trace(Cz @ X @ Cz.T + Dz @ Dz.T - DR @ Sg @ DR.T))
        else:
            why = _feedthrough_defect(aug)
            if why is not None:
                raise MethodNotApplicable(method, why)
            DR = np.linalg.solve(Rn, Dy @ Dz.T).T
            ric = solve_filter_riccati(A, Cy, B @ B.T, Rn, B @ Dy.T, False, riccati)
            X, L = ric.P, ric.L
            Ct = Cz - DR @ Cy
            J2 = float(np.trace(Ct @ X @ Ct.T))
    except NumericsError as exc:
        raise MethodNotApplicable(method, f"{exc}: (C, A) detectable and [A − λI, B; C_y, D_y] of full row rank on the "
                                  + ("unit circle" if discrete else "imaginary axis") + " are needed") from None
    R = SS(A - L @ Cy, L, Cz - DR @ Cy, DR)
    return R, float(np.sqrt(max(J2, 0.0))), {"riccati_solution": X, "L_R": L, "D_R": DR}


def composed_h2(plant, gen: SS, faults, w, rho: float) -> tuple[float, float]:
    """(‖[wI − R_f, ρR_d]‖₂ of the exported generator composed with the plant, relative feedthrough
    residual). In continuous time the feedthrough must vanish: it is checked and rounding is removed."""
    from fdi_cli.numerics.norms import h2_norm

    E = optimal_error_system(plant, gen, faults, w, rho)
    dres = 0.0
    if not E.discrete:  # only the continuous-time H2 norm needs a vanishing feedthrough
        dres = float(np.linalg.norm(E.D)) / max(1.0, float(np.linalg.norm(gen.D)))
        if dres > 1e-9:
            raise NumericsError(f"{H2}: the composed error system has feedthrough {dres:.2e}: infinite H2 norm")
        E = SS(E.A, E.B, E.C, np.zeros_like(E.D))
    return h2_norm(E), dres


def design_optimal_h2(plant, opts: dict) -> DesignResult:
    """H2 counterpart of Ding 2008, (14.19)/(14.26) (Secs. 14.3–14.4; formulation not in the book): the
    Kalman filter of W f on the FDF residual, CT (CARE) or DT (DARE), verified through the plant."""
    from fdi_cli.design.optimal.unified import fdf_generator

    method = H2
    faults, L0, how, rho, w, nw, aug = optimal_setup(plant, opts, method)
    ts = TimeDomain.of(plant.discrete, plant.ts).ts
    R, J, info = h2_filter(aug, plant.discrete, method)
    R = SS(R.A, R.B, R.C, R.D, ts)
    if not R.is_stable():
        raise NumericsError(f"{method}: the H2 filter is not stable (poles {np.round(R.poles(), 6).tolist()})")
    gen = series(fdf_generator(plant, L0, np.eye(plant.m)), R)
    index, dres = composed_h2(plant, gen, faults, w, rho)
    rel = abs(index - J) / max(J, 1e-12)
    if rel > defaults["claim_rtol"] and abs(index - J) > 1e-12:
        raise NumericsError(f"{method}: H2 norm of the exported composition {index:.9g} ≠ Riccati optimum {J:.9g} "
                            f"(relative {rel:.2e} > {defaults['claim_rtol']:g})")
    zchecks, warnings, mats, what = optimal_notes(plant, gen, faults, w, nw, method)
    checks = {"formulation": "min_R ‖[w I − R Ḡ_f, ρ R Ḡ_d]‖₂ (H2, Kalman filter of W f: "
              + ("DARE" if ts else "CARE") + ")", "rho": rho, "weighting": [w[0].tolist(), w[1].tolist()],
              "riccati_optimum": J, "claimed_index": J, "achieved_index": index, "relative_deviation": rel,
              "feedthrough_residual": dres, "fdf_gain": how, **zchecks}
    mats.update({"L0": L0, "R_A": R.A, "R_B": R.B, "R_C": R.C, "R_D": R.D, "L_R": info["L_R"],
                 "riccati_solution": info["riccati_solution"]})
    notes = [f"f̂ estimates W f = w f ({what}) with the least mean-square error: ‖[W − RḠ_f, ρRḠ_d]‖₂ = {J:.6g} "
             f"(Riccati), {index:.6g} recomputed through the plant (relative deviation {rel:.1e}); for unit white "
             "f and d this is the RMS estimation error",
             "H2 counterpart of the OFIP (14.19)/(14.26) [not in the book: Ding 2008 treats the H∞ OFIP only]"]
    names = tuple(f"fhat_{f.name}" for f in faults)
    rg = ResidualGenerator(gen, method, opts, names, mats, estimates={f.name: j for j, f in enumerate(faults)})
    return DesignResult(rg, checks=checks, warnings=warnings, notes=notes)


H2_OPTIONS = Map({k: v for k, v in OPTIMAL_OPTIONS.fields.items() if k != "relax"})

METHODS = [
    Method(H2, "Ding 2008, Secs. 14.3–14.4 ((14.19), (14.26)), H2 counterpart",
           "H2-optimal fault identification min ‖[W − RḠ_f, ρRḠ_d]‖₂ by the Kalman filter of W f (CARE/DARE)",
           H2_OPTIONS, "additive faults, (C, A) detectable; continuous time: [ρF_d, F_f] of full row rank",
           _applies, design_optimal_h2, priority=0, needs=_needs),
]

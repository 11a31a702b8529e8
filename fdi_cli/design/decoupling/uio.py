"""Perfect unknown-input decoupling by observers (Ding 2008, Ch. 6, Sec. 6.5 and 6.8).

Methods
-------
* ``uido`` — numerical unknown-input diagnostic observer (Ding 2008, Alg. 6.12; the general
  route): solve v_s [H_o,s H_d,s] = 0, v_s H_f,s ≠ 0 on the scaled
  problem, realise v_s by Thm 5.7. It exists exactly when the PUIDP is solvable (Thm 6.2 = Thm 6.4),
  so it is the default method for specs with decouplable disturbances (priority 20).
* ``uido-minorder`` — the minimum-order decoupled DO: Alg. 6.12 in a loop over s = σ_min …
  σ_min + σ_max (Thm 6.3 bound; the practical alternative to Alg. 6.14/6.15), with the order table reported.
* ``uio`` — the full-order unknown input observer (Ding 2008, Thm 6.11 / Alg. 6.10, Cor. 6.6 with
  E_d (corrected: Cor. 6.6 prints E_f); D ≠ 0 handled by ỹ = y − Du as in Ex 6.6):

      z' = (TA − LC) z + TB u + ((TA − LC) E_d M_ce + L) ỹ,   r = V((I − C E_d M_ce) ỹ − C z),
      T = I − E_d M_ce C,  M_ce C E_d = I.

  Conditions I (rank CE_d = rank E_d = k_d) and II ((C, TA) detectable) are checked and reported
  (reusing :func:`fdi_cli.analysis.decoupling.uio_conditions`). ``V: maximin`` takes the scalar
  combination of the decoupled residuals whose smallest fault gain is largest
  (:func:`fdi_cli.design.common.maximin_post_filter`); the default V whitens the whole residual vector for the
  default filter weights (as fdf), and M_ce is the left inverse of C E_d weighted by R⁻¹, so that the residual does not
  depend on the state coordinates or the output units.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.common import DECOUPLE_FIELD, decoupled_columns, decoupling_exists, maximin_post_filter
from fdi_cli.design.observer_parity.observers import (
    EXCLUSIVE,
    NUMERIC_FIELDS,
    POLE_FIELDS,
    SELECTION_FIELDS,
    order_field,
    parity_observer_design,
)
from fdi_cli.design.registry import WRITING_FREE, Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.model.options import option_error
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.timedomain import TimeDomain
from fdi_cli.spec.schema import AnyOf, Bool, F, Map, Matrix, Poles, Str

UIDO_OPTIONS = Map({
    "order": order_field("observer order s: a number, 'min' (smallest s with the parity test (6.12), Alg. 6.2) or "
                         "'auto' (smallest s at which every fault decouplable by Thm 6.2 is seen)"),
    **DECOUPLE_FIELD, **POLE_FIELDS, **SELECTION_FIELDS, **NUMERIC_FIELDS,
    "equivalent_fdf": F(Bool("also report the equivalent FDF gain and post-filter (Thms 5.14/5.15)"), default=False),
    "route": F(Str(enum=["auto", "parity", "nullspace"],
                   doc="parity: the book's Alg. 6.12; nullspace: the orthogonal nullspace core (whole residual "
                       "basis, fdi_cli.numerics.nullspace); auto: parity, and the nullspace core where the parity "
                       "route does not verify"), default="auto"),
}, exclusive=EXCLUSIVE)

MINORDER_OPTIONS = Map({
    **DECOUPLE_FIELD, **POLE_FIELDS, **SELECTION_FIELDS, **NUMERIC_FIELDS,
}, exclusive=EXCLUSIVE)




def design_uido(plant, opts: dict) -> DesignResult:
    """Ding 2008, Alg. 6.12 (numerical UIDO), on the balanced, time-scaled data; with
    ``route`` nullspace (or auto when the parity route does not verify) the nullspace core."""
    route = opts.get("route", "auto")
    if route == "nullspace":
        return design_uido_nullspace(plant, opts)
    try:
        return parity_observer_design(plant, opts, "uido", decouple=True)
    except NumericsError as exc:
        if route == "parity":
            raise
        res = design_uido_nullspace(plant, opts)
        res.warnings.append(f"the parity route (Alg. 6.12) does not verify ({exc}); the nullspace core was used")
        return res


def design_uido_nullspace(plant, opts: dict) -> DesignResult:
    """The whole residual basis of the PUIDP by the nullspace core (Varga 2017, nullspace method;
    :mod:`fdi_cli.numerics.nullspace`): r = M_L(λ) N(λ) [u; y], N a minimal basis of the left nullspace of
    [G_u G_d; I 0], stabilised by output injection (``poles``: as many as the basis order; default the
    filter-Riccati gain with the basis state's Kalman weights from the default filter weights,
    :func:`~fdi_cli.design.decoupling.uifdf_geometric.block_weights`) and the residual whitened for the same weights
    (:func:`~fdi_cli.design.observer_parity.fdf.observer_residual_whitening`). Same existence condition as Alg. 6.12
    (Thm 6.2)."""
    from fdi_cli.design.decoupling.uifdf_geometric import block_weights
    from fdi_cli.design.observer_parity.fdf import observer_residual_whitening
    from fdi_cli.model.internal import relative_transfer
    from fdi_cli.numerics.nullspace import nullspace_basis, stable_basis
    from fdi_cli.numerics.statespace import SS

    method = "uido"
    cols = decoupled_columns(plant, opts, method, ["fdf", "kalman"])
    ts = TimeDomain.of(plant.discrete, plant.ts).ts
    ns = nullspace_basis(plant.A, plant.B, plant.C, plant.D, plant.Ed[:, cols], plant.Fd[:, cols], ts)
    if ns.q == 0:
        raise MethodNotApplicable(method, f"rank G_d = m = {plant.m}: no residual is decoupled from d (Thm 6.2)")
    try:
        gen, L, how = stable_basis(ns, opts.get("poles"), weights=block_weights(plant, ns.T, ns.K, ns.Ya)[:3])
    except ValueError as exc:
        raise MethodNotApplicable(method, f"nullspace route: {exc}") from None
    # ρ = C̄ ε + Y_a v with ε' = (Ā − L C̄) ε + T w − (K + L Y_a) v: whitened for the default weights (as fdf)
    V = observer_residual_whitening(plant, ns.Abar - L @ ns.Cbar, ns.T, ns.K + L @ ns.Ya, ns.Cbar, ns.Ya)
    gen = SS(gen.A, gen.B, V @ gen.C, V @ gen.D, gen.ts)
    checks = {"route": "nullspace", "basis_order": ns.order, "basis_degrees": list(ns.degrees),
              "residual_dim": ns.q, "gain": how, "invariant_zeros": [[float(z.real), float(z.imag)] for z in ns.zeros],
              **ns.checks,
              "generator_eigenvalues": [[float(z.real), float(z.imag)] for z in gen.poles()],
              "known_input_decoupling": relative_transfer(plant, gen, "u"),
              "Rd_relative": relative_transfer(plant, gen, "d", cols),
              "fault_relative_transfer": {f.name: relative_transfer(plant, gen, "f", [f.column])
                                          for f in plant.additive_faults}}
    if max(checks["known_input_decoupling"], checks["Rd_relative"]) > defaults["exact_decoupling_rtol"]:
        raise NumericsError(f"{method}: the nullspace design does not verify (R_u {checks['known_input_decoupling']:.1e}, "
                            f"R_d {checks['Rd_relative']:.1e})")
    names = tuple(f"r{i + 1}" for i in range(ns.q))
    mats = {"Abar": ns.Abar, "K": ns.K, "T": ns.T, "Ya": ns.Ya, "Cbar": ns.Cbar, "L": L, "V": V}
    notes = [f"nullspace route: residual basis of dimension {ns.q}, order {ns.order} (row degrees "
             f"{list(ns.degrees)})"]
    # ε = T x − z is d-free (nullspace module docstring): the generator is in observer form with state map T
    return DesignResult(ResidualGenerator(gen, method, opts, names, mats, state_map=ns.T), checks=checks,
                        notes=notes)


def design_uido_minorder(plant, opts: dict) -> DesignResult:
    """Minimum-order decoupled DO: Alg. 6.12 for s = σ_min, σ_min+1, … up to σ_min+σ_max (Thm 6.3)."""
    res = parity_observer_design(plant, dict(opts, order="min"), "uido-minorder", decouple=True)
    res.notes.append(f"minimum decoupling order s = {res.checks['order_s']} (loop over s of Alg. 6.12, "
                     f"bound σ_min + σ_max = {res.checks['bound_theorem_6_3']})")
    return res


# ---- uio -------------------------------------------------------------------------------------

UIO_OPTIONS = Map({
    "poles": F(Poles("poles of TA − LC (n values; the invariant zeros of (A, E_d, C) are fixed and must be "
                     "among them); default: Riccati gain with the default filter weights (as fdf)")),
    "L": F(Matrix("the free gain L (n x m) of G = TA − LC, used as given")),
    "V": F(AnyOf(Str(enum=["maximin"]), Matrix(), expected="'maximin' or a q x m matrix",
                 doc="post-filter V (q x m) of r = V((I − C E_d M_ce) ỹ − C z); default: the residual whitening "
                     "(C Π C^T + P R P^T)^(-1/2), Π the error covariance for the default filter weights (as fdf); "
                     "'maximin': "
                     "the scalar residual v (1 x m) whose smallest fault gain is largest")),
    **DECOUPLE_FIELD,
}, exclusive=[("poles", "L")])


def _uio_applies(plant) -> str | None:
    from fdi_cli.analysis.decoupling import uio_conditions

    if plant.m == 0:
        return "the plant has no outputs"
    if plant.kd == 0:
        return "no unknown input to decouple (k_d = 0)"
    c = uio_conditions(plant)
    return _uio_failure(c, plant)


def _uio_failure(c, plant) -> str | None:
    if np.any(plant.Fd):
        return "F_d ≠ 0: the UIO (Thm 6.11) needs y = Cx + Du (d must not enter the outputs directly)"
    if plant.m <= plant.kd:
        return f"m = {plant.m} ≤ k_d = {plant.kd}: C T = 0, the UIO residual cannot see faults; use parity space / UIDO (Alg. 6.12) instead"
    ci = c.get("condition_I", {})
    if not ci.get("holds"):
        return (f"Condition I fails: rank C E_d = {ci.get('rank_CEd')}, rank E_d = {ci.get('rank_Ed')}, k_d = "
                f"{plant.kd} (Ding 2008, eq. 6.63)")
    cii = c.get("condition_II", {})
    if not cii.get("holds"):
        return ("Condition II fails: (C, TA) is not detectable (unstable invariant zeros of (A, E_d, C): "
                f"{cii.get('unobservable_unstable_modes_of_(C,TA)')}) (Ding 2008, Thm 6.11 / Cor. 6.6)")
    return None


def _uio_gain(TA, C, opts: dict, discrete: bool, weights) -> tuple[np.ndarray, str]:
    """The observer gain L of G = TA − LC (Alg. 6.10 Step 3): given, placed at ``poles`` (checked), or the
    filter-Riccati gain with the plant's default weights (Q, R) (``weights``, no prescribed decay: the fixed
    invariant zeros may be slow). Returns (L, how)."""
    from fdi_cli.design.common import pole_error
    from fdi_cli.design.observer_parity.fdf import riccati_gain

    n, m = TA.shape[0], C.shape[0]
    if opts.get("L") is not None:
        L = opts["L"]
        if L.shape != (n, m):
            raise option_error(opts, "L", f"expected a {n}x{m} (n x m) matrix, got {L.shape[0]}x{L.shape[1]}")
        return L, "given"
    if opts.get("poles") is None:
        return riccati_gain(TA, C, *weights, discrete), "riccati"
    from fdi_cli.numerics.placement import place_poles

    if opts["poles"].size != n:
        raise option_error(opts, "poles", f"expected n = {n} values, got {opts['poles'].size}")
    try:
        L = place_poles(TA.T, C.T, opts["poles"]).T
    except ValueError as exc:
        raise MethodNotApplicable("uio", f"pole placement on (TA, C) failed ({exc}); the invariant zeros of "
                                  "(A, E_d, C) are unobservable modes of (C, TA) and cannot be moved; omit "
                                  "poles for a Riccati gain") from None
    perr = pole_error(opts["poles"], np.linalg.eigvals(TA - L @ C))
    if perr > 1e-6:
        raise MethodNotApplicable("uio", f"pole placement on (TA, C) is inaccurate (relative error {perr:.1e}); "
                                  "(C, TA) may be nearly unobservable; omit poles for a Riccati gain")
    return L, "placed"


def _uio_whitening(plant, G, T, K, P) -> np.ndarray:
    """The default post-filter of the UIO residual r₀ = P ỹ − C z = C e + P v (e = T x − z, e' = G e + T w − K v):
    its whitening (C Π Cᵀ + P R Pᵀ)^{−1/2} for the default weights as noise covariances
    (:func:`fdi_cli.design.observer_parity.fdf.observer_residual_whitening`; the V_opt of Ding 2008, Sec. 7.10,
    Thm 7.18 for this observer), so that y → S y changes V r₀ only by an orthogonal factor. A residual covariance
    that is singular (the UIO residual confined to a subspace) keeps V = I."""
    from fdi_cli.design.observer_parity.fdf import observer_residual_whitening

    try:
        return observer_residual_whitening(plant, G, T, K, plant.C, P)
    except NumericsError:
        return np.eye(plant.m)


def design_uio(plant, opts: dict) -> DesignResult:
    """Ding 2008, Alg. 6.10 (Thm 6.11): UIO with M_ce = (N C E_d)⁺ N, T = I − E_d M_ce C (N R Nᵀ = I, R the default
    measurement weight: the left inverse of C E_d weighted by R⁻¹; any left inverse satisfies Thm 6.11, this one
    follows the outputs' units, M_ce → M_ce S⁻¹ for y → S y); default gain the filter Riccati gain with the default
    weights (Q, R) and default post-filter the residual whitening (:func:`_uio_whitening`)."""
    from fdi_cli.analysis.decoupling import uio_conditions
    from fdi_cli.design.common import plant_with_ed, pole_error, selected_disturbances
    from fdi_cli.design.observer_parity.fdf import default_filter_weights, output_normalisation
    from fdi_cli.model.internal import relative_transfer
    from fdi_cli.numerics.statespace import SS

    _, cols = selected_disturbances(plant, opts.get("decouple"), "uio")
    pd = plant_with_ed(plant, cols)
    cond = uio_conditions(pd)
    fail = _uio_failure(cond, pd)
    if fail:
        raise MethodNotApplicable("uio", fail, ["uido", "uido-minorder", "fdf"])
    A, B, C, D, Ed = plant.A, plant.B, plant.C, plant.D, pd.Ed
    n, m = plant.n, plant.m
    CE = C @ Ed
    N = output_normalisation(plant)
    Mce = np.linalg.pinv(N @ CE) @ N
    T = np.eye(n) - Ed @ Mce @ C
    TA = T @ A
    L, how = _uio_gain(TA, C, opts, plant.discrete, default_filter_weights(plant)[:2])
    G = TA - L @ C
    K = G @ Ed @ Mce + L  # y-gain
    P = np.eye(m) - C @ Ed @ Mce
    V = opts.get("V")
    if V is None:
        V = _uio_whitening(plant, G, T, K, P)
    maximin = None
    if isinstance(V, str):  # 'maximin': the most fault-sensitive scalar combination of the decoupled residuals
        V, maximin = maximin_post_filter(plant, SS(G, np.hstack([T @ B - K @ D, K]), -C, np.hstack([-P @ D, P]),
                                                   TimeDomain.of(plant.discrete, plant.ts).ts))
    if V.shape[1] != m:
        raise option_error(opts, "V", f"expected m = {m} columns, got {V.shape[1]}")
    H = T @ B
    # implementation form from [u; y], with ỹ = y − D u
    Bg = np.hstack([H - K @ D, K])
    Cg = -V @ C
    Dg = np.hstack([-V @ P @ D, V @ P])
    gen = SS(G, Bg, Cg, Dg, TimeDomain.of(plant.discrete, plant.ts).ts)
    if not gen.is_stable():
        raise NumericsError(f"uio: TA − LC is not stable (poles {np.round(gen.poles(), 6).tolist()})")
    sc = max(np.linalg.norm(TA), np.linalg.norm(G @ T), np.linalg.norm(K @ C), np.linalg.norm(A),
             np.linalg.norm(L) * np.linalg.norm(C), 1e-300)  # T = 0 when rank E_d = n
    lres = float(np.linalg.norm(TA - G @ T - K @ C) / sc)
    ted = float(np.linalg.norm(T @ Ed) / max(np.linalg.norm(Ed), 1e-300))
    mce = float(np.linalg.norm(Mce @ CE - np.eye(len(cols))))
    checks = {"conditions": {k: v for k, v in cond.items() if k != "alternatives"}, "gain": how,
              "Mce_CEd_minus_I": mce, "TEd_relative": ted, "luenberger_TA_GT_KC": lres,
              "generator_eigenvalues": [[float(z.real), float(z.imag)] for z in gen.poles()],
              "known_input_decoupling": relative_transfer(plant, gen, "u"),
              "Rd_relative": relative_transfer(plant, gen, "d", cols),
              "fault_relative_transfer": {f.name: relative_transfer(plant, gen, "f", [f.column])
                                          for f in plant.additive_faults}}
    if maximin is not None:
        checks["maximin"] = maximin
    if how == "placed":
        checks["pole_relative_error"] = pole_error(opts["poles"], gen.poles())
    if max(lres, ted, mce) > 1e-8 or checks["Rd_relative"] > 1e-7:
        raise NumericsError(f"uio: the design does not verify (‖TA − GT − KC‖ {lres:.2e}, ‖T E_d‖ {ted:.2e}, "
                            f"‖M_ce C E_d − I‖ {mce:.2e}, R_d {checks['Rd_relative']:.2e})")
    names = tuple(f"r{i + 1}" for i in range(V.shape[0]))
    mats = {"G": G, "T": T, "M_ce": Mce, "L": L, "K": K, "H": H, "V": V, "P": P}
    return DesignResult(ResidualGenerator(gen, "uio", opts, names, mats), checks=checks,
                        warnings=list(cond.get("warnings", [])))


METHODS = [
    Method(
        name="uido",
        invariance=(f"{WRITING_FREE}: the parity vectors are chosen with each output scaled by its default signal "
                    "level 1/sqrt(R_ii) (R the default measurement weight of fdf); the nullspace route stabilises "
                    "its basis with the basis state's Kalman gain for the default weights and whitens it"),
        section="Ding 2008, Sec. 6.5.4, Alg. 6.12 (with Thm 5.7 realisation)",
        summary="unknown-input diagnostic observer from a decoupled parity vector v_s[H_o H_d] = 0, v_s H_f != 0 "
                "(recommended general PUIDP solution)",
        options=UIDO_OPTIONS,
        conditions="k_d > 0 and the PUIDP is solvable: rank[A-pI, E_f, E_d; C, F_f, F_d] > rank[A-pI, E_d; C, F_d] "
                   "(Thm 6.2 = Thm 6.4; parity test 6.12 searched for s <= max(sigma_min + sigma_max, n))",
        applies=decoupling_exists,
        design=design_uido,
        priority=20,
    ),
    Method(
        name="uido-minorder",
        invariance=f"{WRITING_FREE}: as uido (parity route)",
        section="Ding 2008, Sec. 6.8 (minimum order by Alg. 6.12 looped over s; Alg. 6.14 not implemented)",
        summary="minimum-order decoupled diagnostic observer (smallest s with (6.12))",
        options=MINORDER_OPTIONS,
        conditions="as uido",
        applies=decoupling_exists,
        design=design_uido_minorder,
        priority=3,
    ),
    Method(
        name="uio",
        invariance=(f"{WRITING_FREE}: M_ce is the left inverse of C E_d weighted by R^-1, L the Riccati gain of the "
                    "default filter weights (as fdf) and V the residual whitening"),
        section="Ding 2008, Sec. 6.5.2, Thm 6.11 / Alg. 6.10 (Cor. 6.6 with E_d)",
        summary="full-order unknown input observer, T = I - E_d M_ce C (M_ce C E_d = I), G = TA - LC",
        options=UIO_OPTIONS,
        conditions="F_d = 0; m > k_d; Condition I rank CE_d = rank E_d = k_d; Condition II (C, TA) detectable "
                   "(no unstable invariant zeros of (A, E_d, C))",
        applies=_uio_applies,
        design=design_uio,
        priority=2,
    ),
]

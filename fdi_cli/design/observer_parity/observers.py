"""Diagnostic observers (Ding 2008, Ch. 5) and the equivalences between residual-generator forms.

Methods
-------
* ``do`` — diagnostic observer of any order s ≥ σ_min from a parity vector (Ding 2008, Alg. 5.1 /
  Thm 5.7 = Thm 5.12), continuous or discrete, poles assigned through the
  companion column g (g_i = −c_{i−1}). Stiff plants are handled by the time-scaled
  parity problem.
* ``do-gefang`` — Ge & Fang's algebraic solution with user G and X (Ding 2008, Thm 5.8 / Alg. 5.2,
  with the truncated (5.75) restored: V = W T Cᵀ(CCᵀ)⁻¹, W T C_Nᵀ = 0).

Conversion functions (Ding 2008, Sec. 5.7)
------------------------------------------
* :func:`parity_to_do` (Thm 5.12) and :func:`do_to_parity` (Thm 5.13);
* :func:`do_to_fdf` (Thm 5.14 for s ≤ n: FDF + constant post-filter; Thm 5.15 / general form for
  s > n: FDF + dynamic post-filter R(p) = v + w (pI − G)⁻¹ (T L_f − L));
* :func:`fdf_to_do` (eqs. 5.131–5.134; corrected: Q = D_r D (the book prints Q = −D_r D)).

The shared driver :func:`parity_observer_design` also serves ``uido``, ``uido-minorder`` and
``ui-parity`` (Alg. 6.12 / 6.13): it differs only in whether E_d is decoupled and whether the plant is
sampled first.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.common import plant_with_ed, pole_error, selected_disturbances
from fdi_cli.design.observer_parity.observer_forms import (
    DiagnosticObserver,
    companion_last_column,
    do_from_parity_vector,
    do_from_scaled_vector,
    do_to_parity,
    luenberger_residuals,
    normalise_parity_vector,
    observer_system,
    parity_shift,
    scaled_luenberger_residual,
    scaled_parity_problem,
    select_parity_vectors,
    visible_faults,
)
from fdi_cli.design.registry import Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.model.options import option_error
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.stability import is_stable
from fdi_cli.spec.schema import AnyOf, Bool, F, Map, Matrix, Num, Poles, Str, Vector

parity_to_do = do_from_parity_vector  # Thm 5.12 (= Thm 5.7)

__all__ = ["do_from_parity_vector", "do_to_fdf", "do_to_parity", "fdf_to_do", "gefang_solution",
           "parity_observer_design", "parity_to_do"]


# ---- option schema pieces shared with uio.py / ui_parity.py -----------------------------------

def order_field(auto_doc: str):
    return F(AnyOf(Num(integer=True, minimum=1), Str(enum=["auto", "min"]),
                   expected="a whole number s >= 1, 'auto' or 'min'", doc=auto_doc), default="auto")


SELECTION_FIELDS = {
    "selection": F(Str(enum=["auto", "max_vss", "first", "all"],
                       doc="parity-vector choice in a multi-dimensional parity space: auto (sensitive to every "
                           "fault, the smallest fault gain maximised, v_s,s != 0), max_vss (largest |v_s,s|), first, all (one residual per basis "
                           "vector)"), default="auto"),
    "index": F(Num(integer=True, minimum=0, doc="use basis vector k of the parity space (0-based)")),
    "weights": F(Vector("combination weights of the parity-space basis (dim P_s numbers)")),
    "normalize": F(Str(enum=["unit", "max"], doc="parity-vector normalisation: unit 2-norm or largest entry = 1"),
                   default="unit"),
}
NUMERIC_FIELDS = {
    "rank_tol": F(Num(exclusive_minimum=0, maximum=1e-2,
                      doc="relative rank tolerance on the scaled parity matrices (default 1e-9)")),
    "alpha": F(Num(exclusive_minimum=0, doc="time scale for the scaled parity problem (default: spectral radius "
                                            "of the balanced A)")),
}
POLE_FIELDS = {
    "poles": F(Poles("observer poles (s values: eigenvalues of G); default: deadbeat (discrete) or "
                     "-alpha*[1 .. 1.5] (continuous)")),
    "deadbeat": F(Bool("g = 0: the DO equals the parity relation exactly (Ding 2008, eq. 5.105); discrete only"),
                  default=False),
}
EXCLUSIVE = [("poles", "deadbeat"), ("index", "weights")]



def default_poles(s: int, alpha: float, discrete: bool) -> np.ndarray:
    if discrete:
        return np.zeros(s)
    return -alpha * (1.0 + 0.5 * np.arange(s) / max(s - 1, 1))


def _g_from_options(opts, s, alpha, discrete, method):
    if opts.get("deadbeat"):
        if not is_stable(np.zeros(1), discrete):
            raise MethodNotApplicable(method, "deadbeat (g = 0) puts every pole at p = 0, which is not stable "
                                      "in continuous time; give poles")
        return np.zeros(s), np.zeros(s)
    poles = opts.get("poles")
    if poles is None:
        poles = default_poles(s, alpha, discrete)
    poles = np.asarray(poles)
    if poles.size != s:
        raise option_error(opts, "poles", f"expected s = {s} values (the observer order), got {poles.size}")
    return companion_last_column(poles), poles



def _scaled_ted(prob, obs, Ed, Fd, floor=0.0) -> float:
    """‖T E_d − L F_d‖ (the decoupling conditions (6.20)–(6.21)) mapped to the scaled coordinates
    (row i · α^{i−1}) and relative to the sizes of both terms there."""
    s = obs.T.shape[0]
    rows = np.array([prob.alpha ** (i - 1) for i in range(1, s + 1)])[:, None]
    TE, LF = rows * (obs.T @ Ed), rows * (obs.L @ Fd)
    Th = rows * obs.T * prob.t[None, :]
    Edh = Ed / prob.t[:, None] / prob.alpha
    Lh = rows * obs.L / prob.out[None, :]
    den = max(np.linalg.norm(Th) * np.linalg.norm(Edh) * prob.alpha,
              np.linalg.norm(Lh) * np.linalg.norm(prob.out[:, None] * Fd), floor * np.linalg.norm(Edh) * prob.alpha, 1e-300)
    return float(np.linalg.norm(TE - LF) / den)


# ---- the driver ------------------------------------------------------------------------------

def parity_observer_design(plant, opts: dict, method: str, decouple: bool, sampled: bool = False,
                           order_auto: str = "faults") -> DesignResult:
    """Diagnostic observer(s) from (decoupled) parity vectors.

    Ding 2008, Alg. 5.1 (``decouple=False``) and Alg. 6.12 (``decouple=True``): solve
    v_s [H_o,s H_d,s] = 0 with v_s H_f,s ≠ 0 on the scaled problem, pick
    v_s, and realise it by Thm 5.7 (T, L, H, v, w, q); g from the requested poles. ``sampled`` (Alg.
    6.13 / Sec. 5.6) discretises a continuous plant with ``plant.ts`` first.

    Order: a number, ``min`` (σ_min; with decoupling the smallest s with (6.12), Thm 6.3 bound
    σ_min + σ_max) or ``auto`` (``order_auto='faults'``: the smallest s at which every fault that is
    structurally detectable — after decoupling, Thm 6.2 per fault — is seen; ``'sigma_max'``).
    """
    from fdi_cli.analysis.decoupling import fault_input_matrices
    from fdi_cli.numerics.parity import observability_indices
    from fdi_cli.numerics.statespace import stack_outputs

    p, pd, cols = _parity_plant(plant, opts, method, decouple, sampled)
    A, B, C = p.A, p.B, p.C
    Ed, Fd = pd.Ed, pd.Fd
    faults = list(p.faults)
    fmats = [fault_input_matrices(p, [f]) for f in faults]
    notes, warnings = [], []
    rtol = opts.get("rank_tol")
    shift = parity_shift(A, p.discrete)
    # first: the parity matrices' rank profile, where the route fails on badly scaled (A, C) (the caller's
    # applicability test has decided the PUIDP, so the existence tests below cannot refuse earlier)
    smin, smax, rho = observability_indices(A - shift * np.eye(p.n), C, rtol)  # shift-invariant ranks
    want, existence = _visible_in_principle(p, pd, faults, decouple, method, warnings)
    bound = smin + smax
    order = opts.get("order", "auto")

    out = output_levels(p)

    def build(s):
        return scaled_parity_problem(A, B, C, s, Ed, Fd, fmats, rtol=rtol, alpha=opts.get("alpha"), shift=shift,
                                     output_scales=out)

    prob, vis, table = _parity_order(build, faults, want, order, order_auto, decouple, (smin, smax, p.n),
                                     method, warnings)
    s = prob.s
    missing = [f.name for f, v, w in zip(faults, vis, want) if w and not v]
    if missing:
        warnings.append(f"at order s = {s} the parity space does not see the faults {missing}; a higher order "
                        "(or order: auto) would")
    W, sel = select_parity_vectors(prob, opts.get("selection", "auto"), opts.get("index"), opts.get("weights"),
                                   want=[v and w for v, w in zip(vis, want)])
    g, poles = _g_from_options(opts, s, prob.alpha, p.discrete, method)
    if prob.shift:  # realise for A − cI: poles − c (do_from_scaled_vector adds cI back to G)
        g = companion_last_column(np.asarray(poles, complex) - prob.shift)
    observers, systems, vectors, gains, worst = _realise_parity_vectors(prob, p, W, g, Ed, Fd, decouple, opts,
                                                                        method)
    gen = stack_outputs(*systems)
    if not gen.is_stable():
        raise NumericsError(f"{method}: the generator is not stable (poles {np.round(gen.poles(), 6).tolist()})")
    checks = {"order_s": s, "sigma_min": smin, "sigma_max": smax, "rank_increments": rho,
              "bound_theorem_6_3": bound, "parity_shift": shift, "search_bound": max(bound, p.n), "time_scale_alpha": prob.alpha, "parity_space_dim": prob.dim,
              "rank_Ho_Hd": prob.rank, "order_search": table, "existence": existence, **sel, **worst}
    checks["generator_eigenvalues"] = [[float(z.real), float(z.imag)] for z in gen.poles()]
    checks["requested_poles"] = [[float(np.real(z)), float(np.imag(z))] for z in np.atleast_1d(poles)]
    checks["pole_relative_error"] = pole_error(np.tile(poles, len(systems)), gen.poles())
    fg = np.max(np.array(gains), axis=0) if gains and gains[0] else []
    checks["fault_gain_scaled"] = {f.name: float(x) for f, x in zip(faults, fg)}
    _verify_parity_generator(p, gen, s, cols if decouple else None, method, checks)
    for f, w in zip(faults, want):
        if w and f.additive and checks["fault_relative_transfer"].get(f.name, 1.0) <= 1e-8 and f.name not in missing:
            warnings.append(f"fault {f.name} is structurally visible but the chosen parity vector does not see it")
    vss = [float(np.linalg.norm(v[-p.m:]) / np.linalg.norm(v)) for v in vectors]
    if min(vss) < 1e-8:
        warnings.append("v_s,s ≈ 0 for a chosen parity vector: its observer is of lower effective order "
                        "(Thm 5.7 needs v_s,s ≠ 0; option selection: max_vss)")
    if order == "auto" and not isinstance(order, int):
        notes.append(f"order auto: s = {s}")
    names = tuple(f"r{i + 1}" for i in range(len(systems)))
    matrices = _observer_matrices(p, observers, vectors, g, prob.shift, opts, checks, warnings)
    return DesignResult(ResidualGenerator(gen, method, opts, names, matrices), checks=checks, warnings=warnings,
                        notes=notes)


def output_levels(plant) -> np.ndarray:
    """The output scaling of the parity problems: 1/√R_ii, R the default measurement weight of fdf
    (:func:`fdi_cli.design.observer_parity.fdf.default_filter_weights`: the declared measurement noise, or each
    output's response level to the plant's inputs), so that the parity vectors are selected in a metric that does not
    depend on the state coordinates (the row norms of C did) and follows the output units."""
    from fdi_cli.design.observer_parity.fdf import default_filter_weights

    return 1.0 / np.sqrt(np.diag(default_filter_weights(plant)[1]))


def _parity_plant(plant, opts: dict, method: str, decouple: bool, sampled: bool):
    """(p, pd, cols): the plant in the parity relation's domain (sampled with plant.ts if asked), the plant whose
    E_d, F_d are the disturbances to decouple (none without decoupling), and their columns."""
    if plant.m == 0:
        raise MethodNotApplicable(method, "the plant has no outputs")
    p = plant
    if sampled:
        p = plant.sampled(method, "to be sampled for the parity relation")
    cols = list(range(p.kd))
    if decouple:
        _, cols = selected_disturbances(p, opts.get("decouple"), method)
        if not cols:
            raise MethodNotApplicable(method, "no unknown input to decouple (k_d = 0)")
    pd = plant_with_ed(p, cols) if decouple else plant_with_ed(p, [])
    return p, pd, cols


def _visible_in_principle(p, pd, faults, decouple: bool, method: str, warnings: list):
    """(want, existence): per fault whether it can be seen at all — structurally detectable, or after decoupling
    decouplable (Ding 2008, Thm 6.2 per fault) — and the existence record of the checks; a fault that decoupling
    necessarily removes is added to ``warnings``."""
    from fdi_cli.analysis.decoupling import puidp
    from fdi_cli.analysis.detectability import detectability

    if decouple:
        pu = puidp(pd)
        if not pu.get("solvable"):
            raise MethodNotApplicable(method, "perfect decoupling does not exist: rank[A−pI, E_f, E_d; C, F_f, F_d] "
                                      f"= {pu.get('rosenbrock_fd')} is not > rank[A−pI, E_d; C, F_d] = "
                                      f"{pu.get('rosenbrock_d')} (Ding 2008, Thm 6.2)", ["fdf", "kalman"])
        want = [bool(pu["per_fault"][f.name]["solvable"]) for f in faults]
        seen = detectability(p)
        removed = [f.name for f, w in zip(faults, want) if not w and seen[f.name]["detectable"]]
        if removed:
            warnings.append(f"decoupling d removes fault(s) {', '.join(removed)} (Ding 2008, Thm 6.2 per fault): no "
                            "decoupled residual sees them; this design cannot detect them")
        existence = {"theorem_6_2": {k: pu[k] for k in ("rank_Gd", "rank_Gfd", "rosenbrock_d", "rosenbrock_fd",
                                                         "solvable") if k in pu},
                     "per_fault_decouplable": {f.name: w for f, w in zip(faults, want)}}
    else:
        det = detectability(p)
        want = [bool(det[f.name]["detectable"]) for f in faults]
        existence = {"detectable": {f.name: w for f, w in zip(faults, want)}}
    return want, existence


def _parity_order(build, faults, want, order, order_auto: str, decouple: bool, sizes, method: str, warnings: list):
    """(problem, faults seen, order table) at the order asked for: a number, or the least s found by doubling and
    bisection (the predicate is monotone in s) up to max(σ_min + σ_max, n)."""
    smin, smax, n = sizes
    bound = smin + smax
    table = []

    def row(prob):
        vis = visible_faults(prob)
        table.append({"s": prob.s, "dim": prob.dim, "rank_Ho_Hd": prob.rank["rank"],
                      "faults_seen": [f.name for f, v in zip(faults, vis) if v]})
        return vis

    if isinstance(order, int):
        s = order
        if s < smin:
            raise MethodNotApplicable(method, f"order s = {s} is below the minimum parity order σ_min = {smin}: "
                                      "the Luenberger equations have no solution (Ding 2008, Thm 5.4)")
        prob = build(s)
        vis = row(prob)
        if prob.dim == 0:
            raise MethodNotApplicable(method, f"no parity vector of order {s} with v_s[H_o,s H_d,s] = 0 "
                                      "(Ding 2008, eq. 6.83); increase the order or use order: min")
    else:
        # the predicate is monotone in s ([0, v_s] works at s+1), so search by
        # doubling and bisection; the bound is max(σ_min + σ_max, n): the bound σ_min + σ_max read from Thm 6.3
        # is too small when m − k_d is small (a generic left annihilator of G_yd has degree up to n)
        if order == "min" and not decouple:
            top = max(smin, 1)
        elif order == "auto" and order_auto == "sigma_max" and not decouple:
            top = max(smax, smin, 1)
        else:
            top = max(bound, n, smin, 1)
        cache = {}

        def ok(s):
            if s not in cache:
                cand = build(s)
                vis = row(cand)
                if cand.dim == 0:
                    good = False
                elif order == "min" or (order_auto == "sigma_max" and not decouple):
                    good = (not decouple) or any(vis)
                else:
                    good = all(v or not w for v, w in zip(vis, want))
                cache[s] = (good, cand, vis)
            return cache[s][0]

        lo = max(smin, 1)
        if order == "auto" and order_auto == "sigma_max" and not decouple:
            lo = top
        hi, step, found = lo, 1, None
        while True:
            if ok(hi):
                found = hi
                break
            if hi >= top:
                break
            lo = hi + 1
            hi = min(top, hi + step)
            step *= 2
        if found is not None:
            a, b = lo, found
            while a < b:
                mid = (a + b) // 2
                if ok(mid):
                    b = mid
                else:
                    a = mid + 1
            found = a
            prob, vis = cache[found][1], cache[found][2]
        else:
            if decouple and not any(r["faults_seen"] for r in table):
                raise MethodNotApplicable(method, f"the parity test (6.12) fails for every s = {max(smin, 1)} .. {top} "
                                          "(Ding 2008, Alg. 6.2)", ["fdf", "kalman"])
            prob, vis = cache[top][1], cache[top][2]
            missing = [f.name for f, v, w in zip(faults, vis, want) if w and not v]
            warnings.append(f"faults {missing} are structurally detectable but not seen at any order up to "
                            f"s = {prob.s}")
        table.sort(key=lambda r: r["s"])
    return prob, vis, table


def _realise_parity_vectors(prob, p, W, g, Ed, Fd, decouple: bool, opts: dict, method: str):
    """Each selected parity vector realised as an observer (Thm 5.7), with the worst relative residuals of its
    equations; NumericsError if one does not verify."""
    A, B, C, D = p.A, p.B, p.C, p.D
    ts = p.time_domain.ts
    observers, systems, vectors = [], [], []
    worst = {"luenberger_TA_GT_LC": 0.0, "output_vC_wT": 0.0, "vs_Hos_relative": 0.0}
    if decouple:
        worst["vs_Hds_relative"] = 0.0
        worst["TEd_LFd_relative"] = 0.0
    gains = []
    for wrow in W:
        vh = wrow @ prob.basis
        v = prob.unscale(vh)
        c = normalise_parity_vector(v, opts.get("normalize", "unit"))
        v, vh = v * c, vh * c
        obs = do_from_scaled_vector(prob, A, B, C, D, vh, g)
        fl = float(np.linalg.norm(vh)) * 1e-3  # scaled rows are O(‖v̂‖); 1e-3 keeps the measure strict
        worst["luenberger_TA_GT_LC"] = max(worst["luenberger_TA_GT_LC"],
                                           scaled_luenberger_residual(prob, A, C, obs, floor=fl))
        ores = np.linalg.norm(obs.v @ C - obs.w @ obs.T) / max(np.linalg.norm(obs.v) * np.linalg.norm(C), 1e-300)
        worst["output_vC_wT"] = max(worst["output_vC_wT"], float(ores))
        for k, val in prob.null_residuals(vh).items():
            worst[k] = max(worst[k], val)
        if decouple:
            worst["TEd_LFd_relative"] = max(worst["TEd_LFd_relative"], _scaled_ted(prob, obs, Ed, Fd, fl))
        gains.append(prob.fault_gains(vh))
        observers.append(obs)
        vectors.append(v)
        systems.append(observer_system(obs, ts))
    bad = {k: v for k, v in worst.items() if v > defaults["equation_rtol"]}
    if bad:
        raise NumericsError(f"{method}: the design does not verify (relative residuals {bad}); try rank_tol or alpha")
    return observers, systems, vectors, gains, worst


def _verify_parity_generator(p, gen, s: int, cols, method: str, checks: dict) -> None:
    """The generator composed with the plant: u decoupled, d decoupled (``cols``, with decoupling), the relative
    transfer of every additive fault; recorded in ``checks``, NumericsError if a decoupling fails."""
    from fdi_cli.model.internal import relative_transfer

    ru = relative_transfer(p, gen, "u")
    checks["known_input_decoupling"] = ru
    if ru > 1e-9:
        raise NumericsError(f"{method}: the order-{s} observer does not decouple u to working accuracy (relative "
                            f"‖R_u‖ = {ru:.1e}): parity vectors of high order are ill-conditioned (powers of A, "
                            "Ding 2008 Sec. 6.8); use fdf (Thm 5.14: same residual space) or a lower order")
    if cols is not None and p.kd:
        checks["Rd_relative"] = relative_transfer(p, gen, "d", cols)
        if checks["Rd_relative"] > 1e-7:
            raise NumericsError(f"{method}: the generator does not decouple d (relative ‖R_d‖ = "
                                f"{checks['Rd_relative']:.2e})")
    sens = {}
    for f in p.additive_faults:
        sens[f.name] = relative_transfer(p, gen, "f", [f.column])
    checks["fault_relative_transfer"] = sens


def _observer_matrices(p, observers, vectors, g, shift, opts: dict, checks: dict, warnings: list) -> dict:
    """The exported matrices of the observer(s) (Thm 5.7) and, with ``equivalent_fdf``, the FDF form (Thms 5.14/5.15)."""
    A, B, C, D = p.A, p.B, p.C, p.D
    o = observers[0]
    matrices = {"G": o.G, "H": o.H, "L": o.L, "T": o.T, "v": o.v, "w": o.w, "q": o.q, "g": g,
                "shift": np.array([shift]), "parity_vectors": np.array(vectors)}
    if len(observers) > 1:
        for k, ob in enumerate(observers):
            for key in ("H", "L", "T", "v", "q"):
                matrices[f"{key}_{k + 1}"] = getattr(ob, key)
    if opts.get("equivalent_fdf"):
        try:
            eq = do_to_fdf(A, B, C, D, o, discrete=p.discrete)
            matrices["fdf_L"] = eq["Lf"]
            matrices.update({f"post_filter_{k}": v for k, v in eq["R"].items()})
            checks["fdf_equivalence"] = {"theorem": eq["theorem"], "residual": eq["residual"]}
        except (NumericsError, MethodNotApplicable, np.linalg.LinAlgError) as exc:
            warnings.append(f"equivalent FDF form not computed: {exc}")
    return matrices


# ---- do --------------------------------------------------------------------------------------

DO_OPTIONS = Map({
    "order": order_field("observer order s: a number >= sigma_min, 'min' (sigma_min, Cor. 5.1) or 'auto' (smallest "
                         "s >= sigma_min at which every detectable fault is seen)"),
    **POLE_FIELDS, **SELECTION_FIELDS, **NUMERIC_FIELDS,
    "equivalent_fdf": F(Bool("also report the equivalent FDF gain and post-filter (Thms 5.14/5.15)"), default=False),
}, exclusive=EXCLUSIVE)


def design_do(plant, opts: dict) -> DesignResult:
    """Ding 2008, Alg. 5.1 / Thm 5.7 (= Thm 5.12): DO z' = Gz + Hu + Ly, r = vy − wz − qu."""
    return parity_observer_design(plant, opts, "do", decouple=False)


def _applies_do(plant):
    if plant.m == 0:
        return "the plant has no outputs"
    return None


# ---- do-gefang -------------------------------------------------------------------------------

GEFANG_OPTIONS = Map({
    "G": F(Matrix("observer matrix G (s x s, stable)", square=True), required=True),
    "X": F(Matrix("free matrix X (s x m)"), required=True),
    "W": F(Matrix("output matrix W (rows with W T C_N^T = 0); default: a basis of all such rows")),
}, doc="Ge & Fang DO (Thm 5.8 / Alg. 5.2)")


def gefang_solution(A, C, G, X):
    """Ding 2008, Thm 5.8 / Alg. 5.2 Step 2: T = Σ_j a_j Σ_k G^k X C A^{j−1−k}, L = −c(G) X.

    c(p) = det(pI − A) = Σ a_j p^j (a_n = 1). Computed on the balanced, time-scaled data
    Â = T_b⁻¹AT_b/α, Ĝ = G/α (T = α^{n−1} T̂ T_b⁻¹, L = α^n L̂), so that powers of A stay bounded;
    T A − G T = L C follows from Cayley–Hamilton (Σ a_j C A^j = 0)."""
    from fdi_cli.numerics.parity import time_scale

    A = np.atleast_2d(np.asarray(A, float))
    n = A.shape[0]
    G = np.atleast_2d(np.asarray(G, float))
    X = np.atleast_2d(np.asarray(X, float))
    alpha, (Ah, Ch), sc = time_scale(A, C=C, output_scaling=False)
    Gh = G / alpha
    a = np.real(np.poly(Ah))[::-1]  # a[j] multiplies p^j, a[n] = 1
    s = G.shape[0]
    Gp = [np.eye(s)]
    for _ in range(n):
        Gp.append(Gp[-1] @ Gh)
    CAp = [Ch]
    for _ in range(n - 1):
        CAp.append(CAp[-1] @ Ah)
    That = np.zeros((s, n))
    for j in range(1, n + 1):
        for k in range(j):
            That += a[j] * Gp[k] @ X @ CAp[j - 1 - k]
    cG = sum(a[j] * Gp[j] for j in range(n + 1))
    T = alpha ** (n - 1) * That / sc.T[None, :]
    L = -alpha ** n * cG @ X
    a_orig = np.array([a[j] * alpha ** (n - j) for j in range(n + 1)])
    return T, L, a_orig, alpha


def design_do_gefang(plant, opts: dict) -> DesignResult:
    """Ding 2008, Thm 5.8 / Alg. 5.2 (Ge & Fang), with the truncated (5.75) restored:
    V = W T Cᵀ (CCᵀ)⁻¹, W T C_Nᵀ = 0; H = TB − LD, Q = VD; r = V y − W z − Q u."""
    from fdi_cli.model.internal import relative_transfer
    from fdi_cli.numerics.linalg import left_null_space, null_space, rank_info
    from fdi_cli.numerics.statespace import SS

    A, B, C, D = plant.A, plant.B, plant.C, plant.D
    m = plant.m
    G, X = opts["G"], opts["X"]
    s = G.shape[0]
    if X.shape != (s, m):
        raise option_error(opts, "X", f"expected an {s}x{m} (s x m) matrix, got {X.shape[0]}x{X.shape[1]}")
    from fdi_cli.numerics.statespace import SS as _SS

    if not _SS(G, np.zeros((s, 0)), np.zeros((0, s)), np.zeros((0, 0)), plant.time_domain.ts).is_stable():
        raise option_error(opts, "G", f"expected a stable matrix, got eigenvalues {np.round(np.linalg.eigvals(G), 6).tolist()}")
    if rank_info(C, 1e-12).rank < m:
        raise MethodNotApplicable("do-gefang", "rank C < m: C Cᵀ is singular (Thm 5.8 needs full row rank C)")
    T, L, a, alpha = gefang_solution(A, C, G, X)
    CN = null_space(C).T  # (n-m) x n, C C_Nᵀ = 0
    TCN = T @ CN.T
    if opts.get("W") is not None:
        W = opts["W"]
        if W.shape[1] != s:
            raise MethodNotApplicable("do-gefang", f"option W must have s = {s} columns")
        wres = float(np.linalg.norm(W @ TCN) / max(np.linalg.norm(W) * np.linalg.norm(T), 1e-300))
        if wres > 1e-8:
            raise MethodNotApplicable("do-gefang", f"option W does not satisfy W T C_Nᵀ = 0 (relative {wres:.2e})")
    else:
        W = left_null_space(TCN / max(np.linalg.norm(T), 1e-300), 1e-9) if TCN.size else np.eye(s)
        if W.shape[0] == 0:
            raise MethodNotApplicable("do-gefang", f"rank(T C_Nᵀ) = s = {s}: no W ≠ 0 with W T C_Nᵀ = 0 (Ding 2008, "
                                      "Thm 5.8); increase the order s or change X", ["do"])
    V = W @ T @ C.T @ np.linalg.inv(C @ C.T)
    H = T @ B - L @ D
    Q = V @ D
    ts = plant.time_domain.ts
    gen = SS(G, np.hstack([H, L]), -W, np.hstack([-Q, V]), ts)
    obs = DiagnosticObserver(G=G, H=H, L=L, T=T, v=V, w=W, q=Q)
    lr = luenberger_residuals(A, C, obs)
    den = np.abs(T) @ np.abs(A) + np.abs(G) @ np.abs(T) + np.abs(L) @ np.abs(C)
    elem = float(np.max(np.abs(T @ A - G @ T - L @ C) / np.maximum(den, 1e-300 + 1e-16 * den.max())))
    checks = {"order_s": s, "char_poly_a": [float(x) for x in a], "luenberger_TA_GT_LC": lr["luenberger_TA_GT_LC"],
              "luenberger_elementwise": elem, "output_VC_WT": lr["output_vC_wT"],
              "rank_TCN": rank_info(TCN / max(np.linalg.norm(T), 1e-300), 1e-9).rank if TCN.size else 0,
              "generator_eigenvalues": [[float(z.real), float(z.imag)] for z in gen.poles()],
              "known_input_decoupling": relative_transfer(plant, gen, "u"),
              "fault_relative_transfer": {f.name: relative_transfer(plant, gen, "f", [f.column])
                                          for f in plant.additive_faults}}
    if max(lr["luenberger_TA_GT_LC"], lr["output_vC_wT"]) > 1e-7:
        raise NumericsError(f"do-gefang: the Luenberger equations do not verify ({lr}); c(G) may be too large "
                            "(fast poles / large n)")
    names = tuple(f"r{i + 1}" for i in range(W.shape[0]))
    mats = {"G": G, "H": H, "L": L, "T": T, "V": V, "W": W, "Q": Q, "X": X}
    return DesignResult(ResidualGenerator(gen, "do-gefang", opts, names, mats), checks=checks)


# ---- conversions (Ding 2008, Sec. 5.7.2) -------------------------------------------------------

def do_to_fdf(A, B, C, D, obs: DiagnosticObserver, discrete: bool = False, Lf=None, poles1=None, seed: int = 0):
    """A DO as an FDF (gain L_f) followed by a post-filter R(p): r = R(p)(y − C x̂ − D u).

    * s ≤ n with T of full row rank — Ding 2008, Thm 5.14: extend T to a regular T* = [T; T_1] with
      T_1 A − G_1 T_1 = L_1 C (a Sylvester equation; G_1 = diag(poles1) stable, L_1 fixed random), set
      L_f = T*⁻¹ [L; L_1]. Then A − L_f C = T*⁻¹ diag(G, G_1) T* and R = v is constant (5.113)–(5.114).
    * otherwise — Thm 5.15 / Thm 5.3: with any stabilising L_f (given, else a Riccati gain),
      e = T x̂ − z obeys e' = G e + (T L_f − L) r_0, so R(p) = v + w (pI − G)⁻¹ (T L_f − L) of order s.

    Returns {"Lf", "R": {A, B, C, D}, "theorem", "residual"} where ``residual`` = ‖T L_f − L‖ (s ≤ n).
    """
    from scipy.linalg import solve_sylvester

    n = A.shape[0]
    s = obs.G.shape[0]
    m = C.shape[0]
    rank_T = np.linalg.matrix_rank(obs.T, tol=1e-10 * max(np.linalg.norm(obs.T), 1e-300)) if s <= n else s
    if Lf is None and s <= n and rank_T == s:
        if s == n:
            Ts = obs.T
            Lstar = obs.L
        else:
            k = n - s
            gpol = np.linalg.eigvals(obs.G)
            if poles1 is None:
                if discrete:
                    poles1 = np.linspace(0.1, 0.5, k)
                else:
                    base = max(float(np.max(np.abs(gpol))), 1.0)
                    poles1 = -base * (1.1 + 0.1 * np.arange(k))
            G1 = np.diag(np.asarray(poles1, float))
            L1 = np.random.default_rng(seed).standard_normal((k, m))
            T1 = solve_sylvester(-G1, A, L1 @ C)
            Ts = np.vstack([obs.T, T1])
            Lstar = np.vstack([obs.L, L1])
        if np.linalg.cond(Ts) > 1e12:
            raise NumericsError("do_to_fdf: T* = [T; T_1] is (nearly) singular; give poles1")
        Lf = np.linalg.solve(Ts, Lstar)
        res = float(np.linalg.norm(obs.T @ Lf - obs.L) / max(np.linalg.norm(obs.L), 1e-300))
        R = {"A": np.zeros((0, 0)), "B": np.zeros((0, m)), "C": np.zeros((obs.v.shape[0], 0)), "D": obs.v}
        theorem = "Thm 5.14 (constant post-filter)"
    else:
        if Lf is None:
            from fdi_cli.design.observer_parity.fdf import riccati_gain

            Lf = riccati_gain(A, C, np.eye(n), np.eye(m), discrete)
        R = {"A": obs.G, "B": obs.T @ Lf - obs.L, "C": obs.w, "D": obs.v}
        res = 0.0
        theorem = "Thm 5.15 / Thm 5.3 (dynamic post-filter of order s)"
    ev = np.linalg.eigvals(A - Lf @ C)
    if not is_stable(ev, discrete):
        raise NumericsError("do_to_fdf: A − L_f C is not stable")
    return {"Lf": Lf, "R": R, "theorem": theorem, "residual": res}


def fdf_to_do(A, B, C, D, Lf, Ar, Br, Cr, Dr) -> dict:
    """FDF (gain L_f) + post-filter R = D_r + C_r (pI − A_r)⁻¹ B_r as one DO (Ding 2008, eqs.
    5.131–5.134, Q = D_r D with the sign repaired):

        G = [A − L_f C, 0; B_r C, A_r],  L = [L_f; −B_r],  H = [B − L_f D; B_r D],
        W = [D_r C, C_r],  V = D_r,  Q = D_r D,  T = [I; 0];   r = V y − W z − Q u.
    """
    n = A.shape[0]
    nr = np.atleast_2d(Ar).shape[0] if np.size(Ar) else 0
    m = C.shape[0]
    Dr = np.atleast_2d(np.asarray(Dr, float))
    Ar = np.asarray(Ar, float).reshape(nr, nr)
    Br = np.asarray(Br, float).reshape(nr, m)
    Cr = np.asarray(Cr, float).reshape(Dr.shape[0], nr)
    G = np.block([[A - Lf @ C, np.zeros((n, nr))], [Br @ C, Ar]])
    L = np.vstack([Lf, -Br])
    H = np.vstack([B - Lf @ D, Br @ D])
    W = np.hstack([Dr @ C, Cr])
    T = np.vstack([np.eye(n), np.zeros((nr, n))])
    return {"G": G, "L": L, "H": H, "W": W, "V": Dr, "Q": Dr @ D, "T": T}


METHODS = [
    Method(
        name="do",
        invariance=("the parity vector is chosen with each output scaled by its default signal level 1/sqrt(R_ii) (R the "
                    "default measurement weight of fdf), not by the row norms of C: the same residual with the state in "
                    "other coordinates or the outputs in other units on 8 of 9 measured plants; on one (discrete, two "
                    "sensor faults) a similarity still changes it by 4 % (cause not analysed)"),
        section="Ding 2008, Sec. 5.5.3, Alg. 5.1 / Thm 5.7 (= Thm 5.12)",
        summary="diagnostic observer of order s from a parity vector: z' = Gz + Hu + Ly, r = vy − wz − qu "
                "(continuous or discrete, poles assigned)",
        options=DO_OPTIONS,
        conditions="m >= 1; order s >= sigma_min (Thm 5.4); any (C, A)",
        applies=_applies_do,
        design=design_do,
        priority=4,
    ),
    Method(
        name="do-gefang",
        section="Ding 2008, Sec. 5.5.4, Thm 5.8 / Alg. 5.2",
        summary="Ge & Fang diagnostic observer from a user-chosen stable G and X (T = YJ, L = −c(G)X)",
        options=GEFANG_OPTIONS,
        conditions="rank C = m; G stable; rank(T C_N^T) < s (some W with W T C_N^T = 0)",
        applies=lambda plant: None if plant.m else "the plant has no outputs",
        design=design_do_gefang,
        priority=0,
    ),
]




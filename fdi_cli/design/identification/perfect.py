"""Fault identification filters: f̂ = R(p)(M̂_u y − N̂_u u) (Ding 2008, Ch. 14).

Methods
-------
* ``fid-pfi`` — perfect fault identification, Alg. 14.1 (Thm 14.1, Cor. 14.1): the state-space left
  inverse of G_yf, in one observer of order n,

      x̃' = A x̃ + B u + E_f f̂ + K Π (y − C x̃ − D u),   f̂ = F_f⁻ (y − C x̃ − D u),

  with F_f⁻ = F_f⁺, Π = I − F_f F_f⁺. The error ε = x − x̃ obeys ε' = (A − E_f F_f⁻ C − K Π C) ε and
  f̂ − f = F_f⁻ C ε: f̂ → f for any f. The fixed eigenvalues are the invariant zeros of
  (A, E_f, C, F_f); K places the others (m > k_f). This equals Alg. 14.1's FDF + R(p) (eq. 14.8) for
  any FDF gain L; with option ``L`` the post-filter R(p) = (A_R, B_R, C_R, D_R) of (14.8) is reported
  (Example 14.1). Needs rank F_f = k_f (no zeros at ∞) and stable zeros (Cor. 14.1).
* ``fid-lcf`` — Thm 14.2: FIF by the LCF = CIOF Riccati filter with (E_f, F_f) (the same routine as
  PMin-SDFA, Thm 12.8), f̂ = (V F_f)ᵀ V (y − ŷ) (so that f̂ is f and not a rotated
  copy). With m = k_f and no closed-RHP zeros, f̂ → f; otherwise V N̂_f is co-inner and f̂ is an
  all-pass-filtered f with ‖f̂‖₂ = ‖f‖₂ (reported in the notes).
* ``fid-two-step`` — the general two-step scheme (Sec. 14.4–14.5, Alg. 14.5 with w_i = g̃_i): isolate
  with the fault isolation filter (Alg. 13.3), then q_i = g_o⁻¹ per channel. Choosing p_i(s) =
  (s + 1/τ)^{ρ_i} and μ_i = p_i(0) does both at once: f̂_i = f_i/(τ s + 1)^{ρ_i}, i.e. f_i itself for
  static channels (ρ_i = 0) and f_i low-pass filtered (band ≈ [0, 1/τ] rad/s) for dynamic ones. In
  discrete time the pole −1/τ maps to a = e^{−t_s/τ} and DC is z = 1: p_i(z) = (z − a)^{ρ_i},
  μ_i = p_i(1), f̂_i = ((1 − a)/(z − a))^{ρ_i} f_i — the ZOH equivalent of 1/(τs + 1), ρ_i times
  (the first-order ZOH pair (1 − a)/(z − a) ↔ 1/(τs + 1); a zero at ∞ of order ρ_i is a ρ_i-sample delay).

All three work in continuous and discrete time (Thm 14.1/Cor. 14.1 with the unit disc; the DT Riccati of
Thm 14.2 as reconstructed; Alg. 13.3 in z). Further FIFs: the derivative-aided and UIO-based FIFs (Alg. 14.2,
14.3) in :mod:`fdi_cli.design.identification.derivative`; the weighted, fault-size and optimal H∞ problems
(Alg. 14.4–14.7, (14.26)) in :mod:`fdi_cli.design.identification.optimal`, their disturbance-constrained
versions (14.40)–(14.47) in :mod:`fdi_cli.design.identification.constrained`; the H2 OFIP in
:mod:`fdi_cli.design.identification.h2`.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.registry import WRITING_FREE, Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.numerics.stability import unstable_mask
from fdi_cli.numerics.statespace import SS
from fdi_cli.numerics.timedomain import TimeDomain
from fdi_cli.spec.schema import F, List, Map, Matrix, Num, Poles, Str


def _faults(plant, names, method):
    from fdi_cli.design.isolation.filter import selected_faults

    fs = selected_faults(plant, names, method)
    if not fs:
        raise MethodNotApplicable(method, "no additive faults to identify")
    return fs


def _zeros_report(plant, Ef, Ff):
    from fdi_cli.numerics.zeros import transmission_zeros

    z = transmission_zeros(plant.A, Ef, plant.C, Ff)
    sc = max(1.0, float(np.max(np.abs(np.linalg.eigvals(plant.A))))) if plant.n else 1.0
    bad = list(np.asarray(z, complex)[unstable_mask(z, plant.discrete, scale=sc, zeros=True)])
    return z, bad


def _range_rows(P):
    """Orthonormal rows spanning the range of the symmetric projector P (eigenvalues 0 or 1)."""
    w, U = np.linalg.eigh((P + P.T) / 2)
    return U[:, w > 0.5].T


def pfi_prechecks(plant, faults) -> dict:
    """Cor. 14.1 (PFI possible?) and Thm 14.3–14.4 (would ẏ help? minimal derivative order)."""
    from fdi_cli.numerics.zeros import normal_rank

    cols = [f.column for f in faults]
    A, C = plant.A, plant.C
    Ef, Ff = plant.Ef[:, cols], plant.Ff[:, cols]
    kf = len(cols)
    out = {"k_f": kf, "m": plant.m, "rank_Gyf": normal_rank((A, Ef, C, Ff)).rank,
           "rank_Ff": int(np.linalg.matrix_rank(Ff)) if Ff.size else 0}
    z, bad = _zeros_report(plant, Ef, Ff)
    out["finite_zeros"] = [[float(x.real), float(x.imag)] for x in z]
    out["unstable_finite_zeros"] = [[float(x.real), float(x.imag)] for x in bad]
    out["zeros_at_infinity"] = out["rank_Ff"] < kf
    out["pfi_possible"] = bool(out["rank_Gyf"] == kf and not bad and not out["zeros_at_infinity"])
    # Thm 14.4: smallest k with rank [F_f; C E_f; …; C A^{k−1} E_f] = k_f
    M, X, order = Ff.copy(), Ef.copy(), None
    for k in range(0, plant.n + 1):
        if np.linalg.matrix_rank(M) == kf:
            order = k
            break
        M = np.vstack([M, C @ X])
        X = A @ X
    out["minimal_derivative_order"] = order
    out["derivative_helps"] = bool(order is not None and order >= 1 and not bad)
    return out


def _default_weights(plant, extra_outputs: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(Q, N) of :func:`_left_inverse_system` from the plant's default filter weights: Q, and the output normalisation
    N of :func:`fdf.output_normalisation <fdi_cli.design.observer_parity.fdf.output_normalisation>`, extended by the
    identity for ``extra_outputs`` outputs already normalised (the P ẏ of Alg. 14.2)."""
    from scipy.linalg import block_diag

    from fdi_cli.design.observer_parity.fdf import default_filter_weights, output_normalisation

    return default_filter_weights(plant)[0], block_diag(output_normalisation(plant), np.eye(extra_outputs))


def _left_inverse_system(plant, Ef, Ff, weights, poles=None):
    """The order-n left inverse of G_yf (Alg. 14.1 in one observer). ``weights`` (Q, N): the state weight of the free
    gain's Riccati equation and the output normalisation N (N R Nᵀ = I, R the measurement weight) in which F_f⁻ =
    (N F_f)⁺ N and the free output directions Π = Π_N N are taken: any left inverse F_f⁻ satisfies Alg. 14.1, this one
    and the Riccati gain do not depend on how the plant is written when (Q, N) are the default filter weights
    (:func:`fdi_cli.design.observer_parity.fdf.output_normalisation`)."""
    from fdi_cli.design.observer_parity.fdf import riccati_gain

    A, B, C, D = plant.A, plant.B, plant.C, plant.D
    n, m = plant.n, plant.m
    Q, N = weights
    Fn = np.linalg.pinv(N @ Ff)
    Fm = Fn @ N
    Pb = _range_rows(np.eye(m) - (N @ Ff) @ Fn) @ N
    A0 = A - Ef @ Fm @ C
    how = "none (m = k_f: all eigenvalues are the zeros of (A, E_f, C, F_f))"
    K = np.zeros((n, Pb.shape[0]))
    if Pb.shape[0]:
        C0 = Pb @ C
        if poles is not None:
            from fdi_cli.numerics.placement import place_poles

            try:
                K = place_poles(A0.T, C0.T, np.asarray(poles, complex)).T
            except ValueError as exc:
                raise MethodNotApplicable("fid-pfi", f"placing the free eigenvalues failed: {exc}") from None
            how = "placed"
        else:
            try:
                K = riccati_gain(A0, C0, Q, np.eye(C0.shape[0]), plant.discrete)
                how = "riccati"
            except NumericsError:
                how = "none (free part not detectable)"
    KP = K @ Pb
    Ai = A0 - KP @ C
    Bi = np.hstack([B - Ef @ Fm @ D - KP @ D, Ef @ Fm + KP])
    Ci = -Fm @ C
    Di = np.hstack([-Fm @ D, Fm])
    ts = TimeDomain.of(plant.discrete, plant.ts).ts
    return SS(Ai, Bi, Ci, Di, ts), Fm, K, how


def identity_error(plant, gen: SS, faults, npts: int = 100) -> float:
    """max over a frequency grid of ‖R_f(jω) − I‖ / 1 (f → f̂ transfer vs identity)."""
    from fdi_cli.model.internal import internal_form

    form = internal_form(plant, gen)
    fs = form.slices["f"].start
    Rf = form.system.columns([fs + f.column for f in faults])
    sc = max(1.0, float(np.max(np.abs(np.concatenate([np.linalg.eigvals(plant.A), gen.poles()])))))
    # each domain's own grid (log on the jω axis, linear up to 0.99 × Nyquist on the unit circle)
    om = np.logspace(-3, 2, npts) * sc if not gen.discrete else np.linspace(1e-3, np.pi / gen.ts * 0.99, npts)
    G = Rf.at_frequencies(om)
    return float(np.max(np.linalg.norm(G - np.eye(len(faults))[None], ord=2, axis=(1, 2))))


def _left_inverse_defect(plant, pre: dict) -> str | None:
    """The dimension and rank conditions of the left inverse (Ding 2008, Thm 14.1, Cor. 14.1) on
    :func:`pfi_prechecks`: None, or the failed one."""
    kf = pre["k_f"]
    if plant.m < kf:
        return f"m = {plant.m} < k_f = {kf}: G_yf cannot be left invertible (Thm 14.1)"
    if pre["rank_Gyf"] < kf:
        return f"rank G_yf = {pre['rank_Gyf']} < k_f = {kf}: the faults are not isolable, no left inverse (Ding 2008, Thm 14.1)"
    if pre["zeros_at_infinity"]:
        return (f"rank F_f = {pre['rank_Ff']} < k_f = {kf}: G_yf has zeros at infinity "
                "(Cor. 14.1: PFI only for faults that reach y directly); "
                + (f"ẏ up to order {pre['minimal_derivative_order']} would help (Thm 14.4); "
                   if pre["minimal_derivative_order"] else "")
                + "use fid-two-step (estimates a filtered f)")
    return None


def _lcf_defect(plant, faults) -> str | None:
    """The conditions of Thm 14.2 on the dimensions and F_f: None, or the failed one."""
    Ff = plant.Ff[:, [f.column for f in faults]]
    if plant.m != len(faults):
        return f"m = {plant.m} ≠ k_f = {len(faults)}: Thm 14.2 needs a square G_yf (co-inner = constant)"
    if np.linalg.matrix_rank(Ff @ Ff.T) < plant.m:
        return ("F_f F_fᵀ is singular (faults that do not reach every output directly): "
                "Thm 14.2 does not apply (Cor. 14.1: zeros at ∞); use fid-two-step")
    return None


def design_pfi(plant, opts: dict) -> DesignResult:
    """Ding 2008, Alg. 14.1 (Thm 14.1, Cor. 14.1): perfect fault identification by the left inverse."""
    method = "fid-pfi"
    faults = _faults(plant, opts.get("faults"), method)
    pre = pfi_prechecks(plant, faults)
    why = _left_inverse_defect(plant, pre)
    if why is not None:
        raise MethodNotApplicable(method, why)
    cols = [f.column for f in faults]
    Ef, Ff = plant.Ef[:, cols], plant.Ff[:, cols]
    gen, Fm, K, how = _left_inverse_system(plant, Ef, Ff, _default_weights(plant), opts.get("poles"))
    if not gen.is_stable():
        z = pre["unstable_finite_zeros"]
        raise MethodNotApplicable(method, f"the left inverse is unstable: eigenvalues {np.round(gen.poles(), 6).tolist()} "
                                  + (f"(zeros of (A, E_f, C, F_f) in the closed RHP: {z}) " if z else
                                     "(for E_f = 0 they are the eigenvalues of A: the plant must be stable) ")
                                  + "(Ding 2008, Cor. 14.1)")
    checks = {"prechecks": pre, "free_gain": how,
              "eigenvalues": [[float(z.real), float(z.imag)] for z in gen.poles()]}
    matrices = {"F_f_minus": Fm, "K": K}
    L = opts.get("L")
    if L is not None:
        A, C = plant.A, plant.C
        if L.shape != (plant.n, plant.m):
            raise MethodNotApplicable(method, f"option L must be n x m = {plant.n}x{plant.m}")
        AR = A - L @ C - (Ef - L @ Ff) @ Fm @ C
        matrices.update({"L": L, "R_A": AR, "R_B": (Ef - L @ Ff) @ Fm, "R_C": -Fm @ C, "R_D": Fm})
        checks["alg_14_1_postfilter"] = "R(p) = (A − LC − (E_f − L F_f)F_f⁻C, (E_f − L F_f)F_f⁻, −F_f⁻C, F_f⁻), eq. (14.8)"
    err = identity_error(plant, gen, faults)
    checks["identity_error"] = err
    notes = [f"f̂ estimates f itself (f → f̂ = I; largest deviation over the frequency grid {err:.1e})"]
    if err > 1e-6:
        raise NumericsError(f"{method}: f → f̂ is not the identity (deviation {err:.2e})")
    return _result(gen, method, opts, faults, matrices, checks, notes, [])


def _result(gen, method, opts, faults, matrices, checks, notes, warnings):
    names = tuple(f"fhat_{f.name}" for f in faults)
    est = {f.name: i for i, f in enumerate(faults)}
    rg = ResidualGenerator(gen, method, opts, names, matrices, estimates=est)
    return DesignResult(rg, checks=checks, warnings=warnings, notes=notes)


def filter_riccati_gain(A, C, E, Fm, discrete: bool):
    """Lemma 7.4/7.5 with (E_f, F_f): L, V = (·)^{-1/2} (Ding 2008, Thm 14.2)."""
    from fdi_cli.numerics.factorization import filter_riccati

    try:
        r = filter_riccati(A, C, E, Fm, discrete, "the Riccati equation of Thm 14.2")
    except NumericsError as exc:
        raise MethodNotApplicable("fid-lcf", f"{exc}: (A, C) detectable and rank[A − jωI, E_f; C, F_f] = n + m on "
                                  "the boundary are needed (Thm 14.2)") from None
    return r.L, r.V, r.P


def design_lcf(plant, opts: dict) -> DesignResult:
    """Ding 2008, Thm 14.2 (FIF via LCF = CIOF), with f̂ = (V F_f)ᵀ V (y − ŷ)."""
    from fdi_cli.design.identification.dc_zero import dc_zero_warnings

    method = "fid-lcf"
    faults = _faults(plant, opts.get("faults"), method)
    cols = [f.column for f in faults]
    Ef, Ff = plant.Ef[:, cols], plant.Ff[:, cols]
    why = _lcf_defect(plant, faults)
    if why is not None:
        raise MethodNotApplicable(method, why)
    A, B, C, D = plant.A, plant.B, plant.C, plant.D
    L, V, X = filter_riccati_gain(A, C, Ef, Ff, plant.discrete)
    W = (V @ Ff).T @ V
    ts = TimeDomain.of(plant.discrete, plant.ts).ts
    gen = SS(A - L @ C, np.hstack([B - L @ D, L]), -W @ C, np.hstack([-W @ D, W]), ts)
    if not gen.is_stable():
        raise NumericsError(f"{method}: A − LC is not stable (poles {np.round(gen.poles(), 6).tolist()})")
    pre = pfi_prechecks(plant, faults)
    err = identity_error(plant, gen, faults)
    checks = {"prechecks": pre, "riccati_solution": X, "identity_error": err,
              "eig_A_minus_LC": [[float(z.real), float(z.imag)] for z in gen.poles()]}
    notes = []
    if err <= 1e-6:
        notes.append("V N̂_f is a constant unitary matrix (no closed-RHP zeros): f̂ = (V F_f)ᵀ V (y − ŷ) = f")
    else:
        notes.append("G_yf has zeros in the closed RHP "
                     f"{pre['unstable_finite_zeros']}: V N̂_f is co-inner but not constant, so f̂ is an all-pass-"
                     "filtered f (‖f̂‖₂ = ‖f‖₂, Ding 2008, eq. 12.60), not f itself")
    warnings = dc_zero_warnings(plant, faults, method)
    return _result(gen, method, opts, faults, {"L": L, "V": V, "W": W}, checks, notes, warnings)


def _two_step_lowpass(tau: float, ts):
    """The estimate's first-order factor with unit DC gain and its ramp lag [s]: 1/(τs + 1), lag τ; in
    discrete time its ZOH equivalent (1 − a)/(z − a), a = e^{−t_s/τ}, lag t_s/(1 − a) (the DC group delay:
    (z − a)·c(k − D) = (1 − a)·c k for a ramp c k gives D = 1/(1 − a) samples)."""
    a = float(np.real(TimeDomain(ts).from_continuous_poles([-1.0 / tau])[0]))
    if ts is None:
        return a, f"1/({tau:g} s + 1)", tau
    return a, f"({1 - a:.6g}/(z − {a:.6g}))", ts / (1 - a)


def design_two_step(plant, opts: dict) -> DesignResult:
    """Ding 2008, Sec. 14.4–14.5 (GOFIP reduction 14.27–14.29, Alg. 14.5 with w_i = g̃_i): isolation by
    Alg. 13.3 with p_i = (s + 1/τ)^{ρ_i}, then q_i = g_o⁻¹ = p_i(s)/μ_i·(…): f̂_i = f_i/(τ s + 1)^{ρ_i};
    discrete plants: p_i = (z − e^{−t_s/τ})^{ρ_i}, μ_i = p_i(1) (see the module docstring)."""
    from fdi_cli.design.isolation.filter import design_isolation_filter

    method = "fid-two-step"
    tau = float(opts.get("tau", 0.1))
    pole, lp, lag = _two_step_lowpass(tau, TimeDomain.of(plant.discrete, plant.ts).ts)
    iso_opts = {"faults": opts.get("faults"), "poles": [pole], "gain": "dc", "mu": 1.0,
                "free_poles": opts.get("free_poles"), "postfilter": "off", "postfilter_poles": None}
    try:
        res = design_isolation_filter(plant, iso_opts)
    except MethodNotApplicable as exc:
        raise MethodNotApplicable(method, f"step 1 (fault isolation, Alg. 13.3): {exc.condition}") from None
    faults = _faults(plant, opts.get("faults"), method)
    rho = res.checks["prechecks"]["rho"]
    notes = []
    for f, r in zip(faults, rho):
        if r == 0:
            notes.append(f"f̂_{f.name} = f_{f.name} (static channel, ρ = 0: perfect identification)")
        else:
            notes.append(f"f̂_{f.name} = f_{f.name}·{lp}^{r}: f low-pass filtered, band ≈ [0, {1 / tau:g}] "
                         f"rad/s (zero at ∞ of order {r}: PFI impossible, Cor. 14.1); a step is tracked with an "
                         f"exponentially decaying error, a ramp with a lag of {r * lag:g} s")
    res.generator.method = method
    res.generator.options = opts
    res.generator.residuals = tuple(f"fhat_{f.name}" for f in faults)
    res.generator.estimates = {f.name: i for i, f in enumerate(faults)}
    res.notes.extend(notes)
    res.checks["estimated"] = {f.name: ("f" if r == 0 else f"f·{lp}^{r}") for f, r in zip(faults, rho)}
    return res


FAULTS_FIELD = {"faults": F(List(Str(), doc="faults to identify (default: all additive faults)"))}

PFI_OPTIONS = Map({
    **FAULTS_FIELD,
    "poles": F(Poles("eigenvalues placed by the free gain K when m > k_f (n values)")),
    "L": F(Matrix("FDF gain of Alg. 14.1 (n x m): report the post-filter R(p) of eq. (14.8)")),
})
LCF_OPTIONS = Map({**FAULTS_FIELD})
TWO_STEP_OPTIONS = Map({
    **FAULTS_FIELD,
    "tau": F(Num(exclusive_minimum=0, doc="time constant τ [s] of the estimate's low-pass 1/(τs+1)^ρ (discrete "
                 "plants: its ZOH equivalent ((1 − a)/(z − a))^ρ, a = e^{−t_s/τ})"), default=0.1),
    "free_poles": F(Poles("free eigenvalues of the isolation step when m > k_f")),
})


def _applies_pfi(plant):
    from fdi_cli.design.isolation.filter import fault_count_defect

    return fault_count_defect(plant, source="Thm 14.1")


def _identification_needs(method: str):
    """needs(plant, options) of the three methods on the faults option ``faults`` selects: the conditions each
    checks before designing (fid-pfi: Thm 14.1 and stable finite zeros, Cor. 14.1; fid-lcf: Thm 14.2; fid-two-step:
    the isolation filter's stable zeros, Alg. 13.3 without post-filter)."""
    def needs(plant, opts: dict) -> str | None:
        try:
            faults = _faults(plant, opts.get("faults"), method)
        except MethodNotApplicable as exc:
            return exc.condition
        if method == "fid-lcf":
            return _lcf_defect(plant, faults)
        pre = pfi_prechecks(plant, faults) if method == "fid-pfi" else None
        why = _left_inverse_defect(plant, pre) if pre is not None else None
        cols = [f.column for f in faults]
        bad = _zeros_report(plant, plant.Ef[:, cols], plant.Ff[:, cols])[1]
        if why is None and bad:
            why = (f"finite zeros of (A, E_f, C, F_f) not stable: {np.round(bad, 6).tolist()} (Ding 2008, Cor. 14.1"
                   + ("" if method == "fid-pfi" else "; the isolation filter of Alg. 13.3 keeps them as poles") + ")")
        return why

    return needs


METHODS = [
    Method("fid-pfi", "Ding 2008, Sec. 14.1 (Alg. 14.1, Thm 14.1, Cor. 14.1)",
           "perfect fault identification: state-space left inverse of G_yf, f̂ → f", PFI_OPTIONS,
           "rank G_yf = k_f ≤ m, rank F_f = k_f and every finite zero of (A, E_f, C, F_f) stable", _applies_pfi,
           design_pfi, priority=1, needs=_identification_needs("fid-pfi"),
           invariance=f"{WRITING_FREE} (rows compared one by one: f̂_i is in the units of its fault): F_f⁻ = (N F_f)⁺ N "
                      "and the free directions are taken on the outputs normalised by the default measurement weight "
                      "(N R Nᵀ = I), the free gain is the Riccati gain with the default state weight Q"),
    Method("fid-lcf", "Ding 2008, Sec. 14.1 (Thm 14.2)",
           "fault identification filter by the LCF = CIOF Riccati filter with (E_f, F_f)", LCF_OPTIONS,
           "m = k_f, F_f F_fᵀ > 0, Riccati solution exists", _applies_pfi, design_lcf, priority=1,
           needs=_identification_needs("fid-lcf"),
           invariance=("the same estimate in other state coordinates; it depends on the units of the faults (a sensor "
                       "fault is in the units of its output): V N̂_f is co-inner, every fault direction gets the same "
                       "gain in its own units (Ding 2008, Thm 14.2)")),
    Method("fid-two-step", "Ding 2008, Sec. 14.4–14.5 (Alg. 13.3 + Alg. 14.5)",
           "two-step fault identification: isolation filter, then q_i = g_o⁻¹; estimates f_i/(τs+1)^ρ_i "
           "(discrete: ((1 − a)/(z − a))^ρ_i f_i, a = e^{−t_s/τ})",
           TWO_STEP_OPTIONS, "the conditions of the isolation filter (Alg. 13.3) with stable zeros", _applies_pfi,
           design_two_step, priority=1, needs=_identification_needs("fid-two-step"),
           invariance=f"{WRITING_FREE} (rows compared one by one): as isolation-filter"),
]

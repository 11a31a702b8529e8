"""Fault identification filters that use ẏ (Ding 2008, Sec. 14.2).

Continuous time: ẏ (and u̇) are realised by the proper low-pass differentiator s/(τs + 1), always
together with the matching low-pass 1/(τs + 1) of the other signals of the same channel, so that the
estimate is *exactly* the fault seen through 1/(τs + 1) (no mixed approximation error):

* band: f̂ ≈ f for ω ≪ 1/τ (|1/(jωτ + 1)| ≥ 1/√2 up to ω = 1/τ rad/s);
* a step fault is tracked with an error decaying as e^{−t/τ} (plus the observer transient);
* a ramp a·t is tracked with the constant lag τ: f̂(t) → f(t − τ), i.e. error a·τ.

Discrete time (the DT counterpart of (14.11)–(14.12), not printed in the book): the forward shift
takes the place of the derivative, P y(k+1) = P C A x(k) + P C B u(k) + P C E_f f(k) + P D u(k+1) (P F_f =
0 removes f(k+1) exactly as it removes ḟ in (14.11)). It is realised causally by one sample of delay
(equivalently the backward difference y(k) − y(k−1)): the filter reads [u(k−1); u(k); y(k−1); P y(k)]
and returns, *exactly* after the observer transient, f̂(k) = f(k − 1) (lag one sample: a step is tracked
exactly, a ramp a·k·t_s with the error a·t_s). The conditions are those of Thm 14.3 with the unit disc
in place of the left half plane (C2: every finite zero of (A, E_f, C, F_f) inside |z| < 1). ``tau`` is
not used in discrete time.

Methods
-------
* ``fid-derivative`` — Thm 14.3 / Alg. 14.2. With P F_f = 0 (P: orthonormal left null space of F_f),
  the extended model (14.12) y_e = [y; P ẏ], u_e = [u; u̇], C_e = [C; P C A], D_e = [D 0; P C B  P D],
  F_f,e = [F_f; P C E_f] is fed to Alg. 14.1 (the order-n left inverse of ``fid-pfi``). Conditions
  C1 rank [F_f; P C E_f] = k_f (14.13) and C2: no finite zero of (A, E_f, C, F_f) with Re ≥ 0 (14.14).
  All of f̂ is low-passed: f̂ = f/(τs + 1).
* ``fid-uio`` — Alg. 14.3 (UIO-based FIF), reconstructed (the printed
  algorithm uses E_d for E_f and a dimensionally wrong (I − E_d,2 C) y), written coordinate-free:
  W = [W_1 W_2] a left inverse of F_f,e = [F_f; P C E_f]; H = E_f W_2 P (so H F_f = 0), T = I − H C,
  L̃ = E_f W_1 + L_0 P (L F_f = 0 keeps f out of the state error), N = T A − L̃ C stable,
  K = L̃ + N H, G = T B − K D:

      ż = N z + G u + K y,   x̂ = z + H (y − D u)                (e = x − x̂,  ė = N e for any f)
      f̂ = W_1 (y − D u − C x̂) + W_2 P (ẏ − D u̇ − C A x̂ − C B u) = f + (W_1 C + W_2 P C A) e.

  The first (algebraic) part is exact; only the ẏ part is low-passed. W is chosen so that
  W_1 F_f = diag(δ_i) whenever possible (faults reaching y directly with independent columns, S):
  then f̂_i = f_i exactly for i ∈ S and f̂_i = f_i/(τs + 1) for the others (with F_f = 0 this is the
  classical UIO, Cor. 6.6 = the conditions of Thm 14.3).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from fdi_cli.design.base import DesignResult
from fdi_cli.design.identification.perfect import (
    _applies_pfi,
    _default_weights,
    _faults,
    _left_inverse_system,
    _result,
    pfi_prechecks,
)
from fdi_cli.design.registry import WRITING_FREE, Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.numerics.statespace import SS, series
from fdi_cli.numerics.timedomain import TimeDomain
from fdi_cli.spec.schema import F, List, Map, Num, Poles, Str

DERIV = "fid-derivative"
UIO = "fid-uio"


def _left_null_rows(Ff, N):
    """P = P_N N with P F_f = 0: P_N orthonormal rows spanning the left null space of N F_f, N the output
    normalisation of the default filter weights (N R Nᵀ = I), so that P y is the same signal up to an orthogonal
    factor however the outputs are scaled (y → S y: P → U P S⁻¹)."""
    if Ff.size == 0 or not np.any(Ff):
        return N
    U, s, _ = np.linalg.svd(N @ Ff)
    r = int(np.sum(s > 1e-12 * max(s[0], 1e-300)))
    return U[:, r:].T @ N


def _common_checks(plant, faults, method):
    from fdi_cli.design.observer_parity.fdf import output_normalisation

    pre = pfi_prechecks(plant, faults)
    kf = pre["k_f"]
    cols = [f.column for f in faults]
    Ef, Ff = plant.Ef[:, cols], plant.Ff[:, cols]
    if plant.m < kf:
        raise MethodNotApplicable(method, f"m = {plant.m} < k_f = {kf}: G_yf cannot be left invertible (Thm 14.1)")
    if pre["rank_Gyf"] < kf:
        raise MethodNotApplicable(method, f"rank G_yf = {pre['rank_Gyf']} < k_f = {kf} (Ding 2008, Thm 14.3 needs "
                                  "rank G_yf = k_f)")
    P = _left_null_rows(Ff, output_normalisation(plant))
    Ffe = np.vstack([Ff, P @ plant.C @ Ef])
    rke = int(np.linalg.matrix_rank(Ffe, tol=1e-10 * max(np.linalg.norm(Ffe), 1e-300)))
    pre["rank_Ff_e"] = rke
    if rke < kf:
        o = pre["minimal_derivative_order"]
        raise MethodNotApplicable(method, f"C1 fails: rank [F_f; P C E_f] = {rke} < k_f = {kf} (Ding 2008, eq. 14.13): "
                                  + ("y(k+1)" if plant.discrete else "ẏ") + " does not remove every zero at infinity"
                                  + (f" (derivatives up to order {o} would, Thm 14.4)" if o else ""))
    if pre["unstable_finite_zeros"]:
        where = "|z| ≥ 1" if plant.discrete else "Re ≥ 0"
        raise MethodNotApplicable(method, f"C2 fails: finite zeros of (A, E_f, C, F_f) with {where}: "
                                  f"{pre['unstable_finite_zeros']} (Ding 2008, eq. 14.14; they cannot be removed "
                                  "by derivatives, eqs. 14.17–14.18)")
    return pre, Ef, Ff, P, Ffe


def _derivative_pair(k, tau, ts):
    """[x] → [x_f; ẋ_f]: CT x_f = x/(τs+1), ẋ_f = s/(τs+1) x (state ξ = x_f); DT (ts given) the one-sample
    delay pair x_f = x(k−1), ẋ_f = x(k) (state ξ = x(k−1)), the forward shift of x_f."""
    I, Z = np.eye(k), np.zeros((k, k))
    if ts is not None:
        return SS(Z, I, np.vstack([I, Z]), np.vstack([Z, I]), ts)
    return SS(-I / tau, I / tau, np.vstack([I, -I / tau]), np.vstack([Z, I / tau]))


def _lag(plant, tau):
    """The transfer of the filtered channels at points p: 1/(τs + 1) (CT) or z⁻¹ (DT): different filters."""
    if plant.discrete:
        return lambda p: 1 / p
    return lambda p: 1 / (tau * p + 1)


def _lag_checks(plant, tau):
    """What the filtered channels estimate (for checks and messages)."""
    if plant.discrete:
        return {"delay_samples": 1, "estimate": "f(k − 1)"}
    return {"tau": tau, "band_rad_s": [0.0, 1.0 / tau], "estimate": f"f/({tau:g}s + 1)"}


def _band_notes(plant, faults, tau, filtered):
    out = []
    for f, flt in zip(faults, filtered):
        if flt and plant.discrete:
            out.append(f"f̂_{f.name}(k) = f_{f.name}(k − 1): P y(k+1) realised by one sample of delay (backward "
                       f"difference); exact after the transient, a step is tracked exactly, a ramp with a lag of one "
                       f"sample ({plant.ts:g} s)")
        elif flt:
            out.append(f"f̂_{f.name} = f_{f.name}/({tau:g} s + 1): ẏ realised by s/({tau:g} s + 1); band ≈ [0, "
                       f"{1 / tau:g}] rad/s; a step is tracked with error ∝ e^(−t/{tau:g}), a ramp with a lag of "
                       f"{tau:g} s")
        else:
            out.append(f"f̂_{f.name} = f_{f.name} (seen through F_f: no derivative used, perfect identification)")
    return out


def _target_error(plant, gen, faults, tau, filtered, npts=80):
    """max over ω of ‖R_f(p) − diag(1 or lag(p))‖, p = jω or e^{jωt_s} (f → f̂ against the stated target)."""
    from fdi_cli.model.internal import internal_form

    form = internal_form(plant, gen)
    fs = form.slices["f"].start
    Rf = form.system.columns([fs + f.column for f in faults])
    # the grid of each domain's boundary (z on the upper unit circle, s = jω over five decades)
    if plant.discrete:
        pts = np.exp(1j * np.linspace(1e-3, np.pi * 0.999, npts))
    else:
        sc = max(1.0, float(np.max(np.abs(np.concatenate([np.linalg.eigvals(plant.A), gen.poles()])))))
        pts = 1j * np.logspace(-3, 2, npts) * sc
    G = Rf.freqresp(pts)
    lag = _lag(plant, tau)
    tgt = np.array([np.diag([lag(p) if fl else 1.0 for fl in filtered]) for p in pts])
    return float(np.max(np.linalg.norm(G - tgt, ord=2, axis=(1, 2))))


# ---- Alg. 14.2 ------------------------------------------------------------------------------------------

def design_derivative(plant, opts: dict) -> DesignResult:
    """Ding 2008, Sec. 14.2, Thm 14.3 and Alg. 14.2: PFI with ẏ via the extended model (14.12) and
    Alg. 14.1; ẏ, u̇ by s/(τs+1) with y, u by 1/(τs+1): f̂ = f/(τs+1). Discrete
    time: y(k+1) for ẏ, one sample of delay, f̂(k) = f(k − 1) (module docstring)."""
    method = DERIV
    faults = _faults(plant, opts.get("faults"), method)
    pre, Ef, Ff, P, Ffe = _common_checks(plant, faults, method)
    tau = float(opts.get("tau", 0.01))
    A, B, C, D = plant.A, plant.B, plant.C, plant.D
    n, m, ku, p = plant.n, plant.m, plant.ku, P.shape[0]
    Ce = np.vstack([C, P @ C @ A])
    De = np.block([[D, np.zeros((m, ku))], [P @ C @ B, P @ D]])
    Be = np.hstack([B, np.zeros((n, ku))])
    ts = TimeDomain.of(plant.discrete, plant.ts).ts
    ext = SimpleNamespace(A=A, B=Be, C=Ce, D=De, n=n, m=m + p, discrete=plant.discrete, ts=ts)
    try:
        inv, Fm, K, how = _left_inverse_system(ext, Ef, Ffe, _default_weights(plant, p), opts.get("poles"))
    except MethodNotApplicable as exc:
        raise MethodNotApplicable(method, exc.condition) from None
    if not inv.is_stable():
        raise MethodNotApplicable(method, f"the left inverse of the extended model is unstable (eigenvalues "
                                  f"{np.round(inv.poles(), 6).tolist()}; Ding 2008, Thm 14.3 C2)")
    # prefilter [u; y] → [u_e; y_e] = [u_f; u̇_f; y_f; P ẏ_f]
    lp = _derivative_pair(ku + m, tau, ts)  # [u; y] → [u_f; y_f; u̇_f; ẏ_f]
    k = ku + m
    sel = np.zeros((ku + ku + m + p, 2 * k))
    sel[:ku, :ku] = np.eye(ku)  # u_f
    sel[ku:2 * ku, k:k + ku] = np.eye(ku)  # u̇_f
    sel[2 * ku:2 * ku + m, ku:k] = np.eye(m)  # y_f
    sel[2 * ku + m:, k + ku:] = P  # P ẏ_f
    pre_f = SS(lp.A, lp.B, sel @ lp.C, sel @ lp.D, ts)
    gen = series(pre_f, inv)
    if not gen.is_stable():
        raise NumericsError(f"{method}: the filter is not stable")
    filtered = [True] * len(faults)
    err = _target_error(plant, gen, faults, tau, filtered)
    checks = {"prechecks": pre, "free_gain": how, "target_error": err, "P": P.tolist(), **_lag_checks(plant, tau),
              "eigenvalues": [[float(z.real), float(z.imag)] for z in gen.poles()]}
    if err > 1e-6:
        raise NumericsError(f"{method}: f → f̂ differs from {_lag_checks(plant, tau)['estimate']} "
                            f"(deviation {err:.2e})")
    notes = _band_notes(plant, faults, tau, filtered)
    dy = "P y(k+1)" if plant.discrete else "P ẏ"
    notes.append(f"extended model (14.12): y_e = [y; {dy}], C_e = [C; P C A], F_f,e = [F_f; P C E_f] with P F_f = 0; "
                 "Alg. 14.1 applied to it (Ding 2008, Alg. 14.2)")
    matrices = {"P": P, "C_e": Ce, "D_e": De, "F_f_e": Ffe, "F_f_e_minus": Fm, "K": K}
    return _result(gen, method, opts, faults, matrices, checks, notes, [])


# ---- Alg. 14.3 ------------------------------------------------------------------------------------------

def _structured_left_inverse(Ff, PCE, N):
    """W = [W_1 W_2] with W_1 F_f + W_2 P C E_f = I and, if possible, W_1 F_f = diag(δ_i): returns (W_1,
    W_2, δ) (δ_i = 1: f_i estimated from F_f alone). The pseudo-inverses are taken on the normalised outputs N y
    (N R Nᵀ = I; P y is normalised already, :func:`_left_null_rows`): left inverses that do not depend on the
    outputs' units."""
    W1, W2, delta, ok = _normalised_left_inverse(N @ Ff, PCE)
    return W1 @ N, W2, delta, ok


def _normalised_left_inverse(Ff, PCE):
    """:func:`_structured_left_inverse` on normalised outputs (pseudo-inverses as they are)."""
    kf = Ff.shape[1]
    Fe = np.vstack([Ff, PCE])
    nz = [i for i in range(kf) if np.linalg.norm(Ff[:, i]) > 1e-12 * max(np.linalg.norm(Ff), 1e-300)]
    S = nz
    Sb = [i for i in range(kf) if i not in S]
    ok = not S or np.linalg.matrix_rank(Ff[:, S]) == len(S)
    if ok and Sb:
        X = PCE[:, Sb]
        ok = ok and np.linalg.matrix_rank(X) == len(Sb) and (not S or np.linalg.norm(PCE[:, S]) <= 1e-12 * max(
            np.linalg.norm(PCE), 1e-300))
    if ok:
        W1 = np.zeros((kf, Ff.shape[0]))
        W1[S] = np.linalg.pinv(Ff[:, S])
        W2 = np.zeros((kf, PCE.shape[0]))
        if Sb:
            W2[Sb] = np.linalg.pinv(PCE[:, Sb])
        if np.allclose(W1 @ Ff + W2 @ PCE, np.eye(kf), atol=1e-9):
            return W1, W2, [int(i in S) for i in range(kf)], True
    W = np.linalg.pinv(Fe)
    m = Ff.shape[0]
    return W[:, :m], W[:, m:], None, False


def _uio_free_gain(A1, PC, opts: dict, discrete: bool, method: str, Q) -> tuple[np.ndarray, str]:
    """Alg. 14.3 Step 3: the free gain L_0 of N = T A − E_f W_1 C − L_0 P C, placed at ``poles`` or the
    filter-Riccati gain with state weight Q (the plant's default filter weight; P y is normalised, so its weight is
    I) after the detectability test of (P C, T A − E_f W_1 C). Returns (L_0, how)."""
    n = A1.shape[0]
    if not PC.shape[0]:
        return np.zeros((n, 0)), "none (P C empty)"
    poles = opts.get("poles")
    if poles is not None:
        from fdi_cli.numerics.placement import place_poles

        try:
            return place_poles(A1.T, PC.T, np.asarray(poles, complex)).T, "placed"
        except ValueError as exc:
            raise MethodNotApplicable(method, f"pole placement of N = TA − L̃C failed: {exc}") from None
    from fdi_cli.design.observer_parity.fdf import detectability_defect, riccati_gain

    defect = detectability_defect(A1, PC, discrete)
    if defect:
        raise MethodNotApplicable(method, f"(P C, T A − E_f W_1 C): {defect}: the UIO does not exist "
                                  "(Ding 2008, Alg. 14.3 Step 3; Cor. 6.6)")
    try:
        return riccati_gain(A1, PC, Q, np.eye(PC.shape[0]), discrete), "riccati"
    except NumericsError as exc:
        raise MethodNotApplicable(method, f"the Riccati gain for (P C, T A − E_f W_1 C) failed ({exc}); "
                                  "give option poles") from None


def _uio_fif_realisation(plant, N, G, K, H, W1, W2, P, tau: float) -> SS:
    """The filter [u; y] → f̂ of Alg. 14.3: the UIO state z, and the derivative part realised per domain.

    x̂ = z + H y − H D u;  the derivative part P(ẏ − D u̇ − C A x̂ − C B u) is realised as
      CT: states ζ = P(y − Du)/(τs+1), η = −W_2 P(C A x̂ + C B u)/(τs+1), part = W_2(P(y − Du) − ζ)/τ + η;
      DT: state η(k) = −W_2 P(C A x̂ + C B u)(k−1) (one-sample delay), part = W_2 P(y − Du)(k) + η(k).
    The two realisations are different filters (module docstring), hence the branches on the domain."""
    A, B, C, D = plant.A, plant.B, plant.C, plant.D
    n, m, kf = plant.n, plant.m, W1.shape[0]
    p = P.shape[0] if not plant.discrete else 0
    a = 1.0 if plant.discrete else 1.0 / tau  # input gain of the filter states
    Xz, Xu, Xy = np.eye(n), -H @ D, H
    ya_u, ya_y = -D, np.eye(m)  # y − D u
    Q = -W2 @ P @ C @ A
    Aeta = a * np.hstack([Q @ Xz, np.zeros((kf, p)), np.zeros((kf, kf)) if plant.discrete else -np.eye(kf)])
    Beta = a * np.hstack([Q @ Xu - W2 @ P @ C @ B, Q @ Xy])
    Ag = np.vstack([np.hstack([N, np.zeros((n, p + kf))]),
                    a * np.hstack([np.zeros((p, n)), -np.eye(p), np.zeros((p, kf))]), Aeta])
    Bg = np.vstack([np.hstack([G, K]), a * np.hstack([P @ ya_u, P @ ya_y])[:p], Beta])
    # f̂ = W_1 (y − Du − C x̂) + a W_2 (P(y − Du) − ζ) + η
    Cg = np.hstack([-W1 @ C @ Xz, -a * W2[:, :p] if p else np.zeros((kf, 0)), np.eye(kf)])
    Dg = np.hstack([W1 @ (ya_u - C @ Xu) + a * W2 @ P @ ya_u, W1 @ (ya_y - C @ Xy) + a * W2 @ P @ ya_y])
    return SS(Ag, Bg, Cg, Dg, TimeDomain.of(plant.discrete, plant.ts).ts)


def design_uio_fif(plant, opts: dict) -> DesignResult:
    """Ding 2008, Sec. 14.2, Alg. 14.3 (FIF via the UIO scheme), reconstructed coordinate-free (read with E_f for the printed E_d and M_22 F_f = 0 added): f-independent state estimate, f̂ from y − ŷ (exact part) and P(ẏ − …) (low-passed part).
    Discrete time: the same algebra with P(y(k+1) − …) delayed by one sample (that part gives f(k − 1))."""
    from fdi_cli.design.observer_parity.fdf import default_filter_weights, output_normalisation

    method = UIO
    faults = _faults(plant, opts.get("faults"), method)
    pre, Ef, Ff, P, Ffe = _common_checks(plant, faults, method)
    tau = float(opts.get("tau", 0.01))
    A, B, C, D = plant.A, plant.B, plant.C, plant.D
    n, kf = plant.n, len(faults)
    dom = TimeDomain.of(plant.discrete, plant.ts)
    W1, W2, delta, structured = _structured_left_inverse(Ff, P @ C @ Ef, output_normalisation(plant))
    H = Ef @ W2 @ P
    T = np.eye(n) - H @ C
    L0, how = _uio_free_gain(T @ A - Ef @ W1 @ C, P @ C, opts, plant.discrete, method,
                             default_filter_weights(plant)[0])
    Lt = Ef @ W1 + L0 @ P
    N = T @ A - Lt @ C
    if n and not dom.is_stable(np.linalg.eigvals(N)):
        raise MethodNotApplicable(method, f"N = TA − L̃C is not stable (eigenvalues {np.round(np.linalg.eigvals(N), 6).tolist()}): "
                                  "the UIO conditions (Cor. 6.6 / Thm 14.3 C2) fail")
    K = Lt + N @ H
    G = T @ B - K @ D
    gen = _uio_fif_realisation(plant, N, G, K, H, W1, W2, P, tau)
    if not gen.is_stable():
        raise NumericsError(f"{method}: the filter is not stable")
    if structured:
        filtered = [not d for d in delta]
        err = _target_error(plant, gen, faults, tau, filtered)
    else:
        filtered = [True] * kf
        err = None
    checks = {"prechecks": pre, "gain": how, **_lag_checks(plant, tau), "structured": structured, "target_error": err,
              "eig_N": [[float(z.real), float(z.imag)] for z in np.linalg.eigvals(N)]}
    notes = _band_notes(plant, faults, tau, filtered) if structured else [
        "the faults reaching y directly have dependent F_f columns or also act through P C E_f: f̂ = W_1F_f f + "
        f"(I − W_1F_f) {_lag_checks(plant, tau)['estimate']} (mixed)"]
    if structured and err > 1e-6:
        raise NumericsError(f"{method}: f → f̂ differs from the stated target (deviation {err:.2e})")
    notes.append("UIO: x̂ = z + H(y − Du) with H = E_f W_2 P, T = I − HC; the state error obeys ė = (TA − L̃C)e "
                 "(e(k+1) = (TA − L̃C)e(k) in discrete time) whatever f (Ding 2008, Alg. 14.3, read with E_f for the printed E_d and M_22 F_f = 0 added so that ḟ does not enter)")
    matrices = {"P": P, "W_1": W1, "W_2": W2, "H": H, "T": T, "L_tilde": Lt, "N": N, "K": K, "G": G}
    return _result(gen, method, opts, faults, matrices, checks, notes, [])


# ---- registry -------------------------------------------------------------------------------------------

_COMMON = {
    "faults": F(List(Str(), doc="faults to identify (default: all additive faults)")),
    "tau": F(Num(exclusive_minimum=0, doc="time constant τ [s] of the derivative filter s/(τs+1); the estimate "
                                          "is exact within 1/(τs+1): band [0, 1/τ] rad/s, ramp lag τ (continuous "
                                          "time; discrete plants use one sample of delay instead)"),
             default=0.01),
}
DERIV_OPTIONS = Map({**_COMMON, "poles": F(Poles("eigenvalues placed by the free gain of Alg. 14.1 on the "
                                                 "extended model (n values)"))})
UIO_OPTIONS = Map({**_COMMON, "poles": F(Poles("eigenvalues of N = TA − L̃C placed by L = L_0 P (n values)"))})


def _needs(method: str):
    """needs(plant, options) of both methods: the conditions C1/C2 of Thm 14.3 (:func:`_common_checks`) on the
    faults option ``faults`` selects, checked before designing."""
    def needs(plant, opts: dict) -> str | None:
        try:
            _common_checks(plant, _faults(plant, opts.get("faults"), method), method)
        except MethodNotApplicable as exc:
            return exc.condition
        return None

    return needs


METHODS = [
    Method(DERIV, "Ding 2008, Sec. 14.2 (Thm 14.3, Alg. 14.2)",
           "fault identification with ẏ: Alg. 14.1 on the extended model [y; Pẏ]; ẏ by s/(τs+1), f̂ = f/(τs+1) "
           "(DT: y(k+1) by one sample of delay, f̂(k) = f(k−1))",
           DERIV_OPTIONS, "rank G_yf = k_f ≤ m, rank [F_f; P C E_f] = k_f (14.13), finite zeros stable (14.14; DT: "
           "inside the unit disc)", _applies_pfi, design_derivative, priority=1, needs=_needs(DERIV),
           invariance=f"{WRITING_FREE} (rows compared one by one: f_hat_i is in the units of its fault): P is orthonormal "
                      "on the outputs normalised by the default measurement weight, then as fid-pfi"),
    Method(UIO, "Ding 2008, Sec. 14.2 (Alg. 14.3)",
           "UIO-based fault identification filter: f-independent state estimate, f̂ from y − ŷ and P(ẏ − …)",
           UIO_OPTIONS, "the conditions of Thm 14.3 (= UIO conditions, Cor. 6.6, for F_f = 0); DT: P y(k+1) delayed",
           _applies_pfi, design_uio_fif, priority=1, needs=_needs(UIO),
           invariance=f"{WRITING_FREE} (rows compared one by one): P and the left inverse W on the outputs normalised by "
                      "the default measurement weight, L_0 the Riccati gain with the default state weight Q"),
]

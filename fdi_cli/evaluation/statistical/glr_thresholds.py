"""GLR thresholds with a bounded fault under H0 for the pipeline (Ding 2008, Sec. 10.4; Algs 10.6–10.12).

Both methods set the threshold of the existing ``chi2`` evaluation J(k) = Σ_window r(j)ᵀ W r(j) (``rms``
is its square root), with W = Σ_r⁻¹ (``weight: auto``): for a white residual this *is* the whitened GLR
statistic r̃ᵀr̃ = rᵀ Σ̃_r⁻¹ r of (10.44)–(10.47), Σ̃_r = I ⊗ Σ_r — the statistic for which the
threshold (10.47) guarantees FAR ≤ α (the book's Γ = rᵀ(MMᵀ)⁻¹r of Alg 10.8 does not). No new evaluation function is therefore needed.

H0 is the book's bounded fault (10.34)/(10.58): ‖f‖_s = ((1/(s+1)) Σ fᵀf)^{1/2} ≤ L_f over the fault
window, i.e. fᵀf ≤ L̄_f² = (s+1) L_f² (10.40). The stacked window of the residual is r_w = r_0 + M f_w,
with M read from the Markov parameters of the (ZOH-discretised) f → r block of the internal form:

* ``kf-glr`` (Algs 10.6, 10.7, 10.10 numerics): fault window = evaluation window (s + 1 = N_w samples),
  M = M_{f,s} lower block Toeplitz (10.36) with the book's e(k−s) ≈ 0 (10.39);
* ``parity-glr`` (Algs 10.11, 10.12): the f → r response of a parity-space (dead-beat) generator is FIR
  of length s + 1, so M = V H_{f,s} is exact (no e(k−s) approximation) and the fault window is
  N_w + s samples (s + 1 for the book's window of one sample, ``evaluation.window`` = one sample).

Fault-free noise: the exact window covariance Σ̃ from the discrete Lyapunov equation of the internal form
(:func:`fdi_cli.evaluation.statistical.chi2.residual_covariance`; exact within the window for the parity
generator — Σ = V(I⊗Σ_ν + H_η(I⊗Σ_η)H_ηᵀ)Vᵀ of Alg 10.11). When the statistic's window kernel K equals
Σ̃⁻¹ (white residual, W = Σ_r⁻¹) the threshold is the book's J_th = ncx2.isf(α, dim r̃, δ̄²) with
δ̄² = L̄_f² λ_max(Σ̃^{-1/2} M Mᵀ Σ̃^{-1/2}) (10.47); otherwise (coloured residual or another W) it is the
conservative (√q_α(Σ λ_i χ²(1)) + √(L̄_f² λ_max(Mᵀ K M)))² (triangle inequality on the quadratic form's
square root; FAR ≤ α). Bounded deterministic disturbances add their window norm to the mean in the same way
(Sec. 11.1, as the ``chi2`` method). Option ``dof: book`` reproduces Ex. 10.1's dof = s (no FAR guarantee).
``far`` is per run unless ``evaluation.threshold.far_per: sample``, with α = 1 − (1 − far)^{1/N} as for ``chi2``
(:mod:`fdi_cli.evaluation.far`).
"""

from __future__ import annotations

import math

import numpy as np

from fdi_cli.errors import NumericsError
from fdi_cli.evaluation.far import far_convention
from fdi_cli.evaluation.registry import ThresholdMethod
from fdi_cli.spec.schema import F, List, Map, Num, Str


def fault_markov(ctx, faults, count: int) -> tuple[list[np.ndarray], list[str]]:
    """Markov parameters G_0..G_{count−1} (nr × k_f) of the ZOH-discretised f → r block (selected faults)."""
    from fdi_cli.simulate.assembly import discretise

    plant, form = ctx.plant, ctx.form
    add = [f for f in plant.faults if f.additive]
    if faults:
        names = {f.name for f in add}
        bad = [n for n in faults if n not in names]
        if bad:
            raise NumericsError(f"GLR threshold: unknown or non-additive fault(s) {bad}; additive faults: "
                                f"{sorted(names)}")
        add = [f for f in add if f.name in faults]
    if not add:
        raise NumericsError("GLR threshold: the plant has no additive fault to bound (options.faults)")
    start = form.slices["f"].start
    sys = form.system.columns([start + f.column for f in add])
    if not sys.discrete:
        if plant.ts is None:
            raise NumericsError("GLR threshold for a continuous plant needs plant.ts")
        sys = discretise(sys, float(plant.ts))
    G = [np.asarray(sys.D, float)]
    X = np.asarray(sys.B, float)
    for _ in range(1, count):
        G.append(sys.C @ X)
        X = sys.A @ X
    return G, [f.name for f in add]


def _fir_length(ctx, faults, given: int | None) -> tuple[int, float]:
    """Length s + 1 of the FIR f → r response of a parity generator (checked: the tail vanishes)."""
    n = ctx.form.system.n
    G, _ = fault_markov(ctx, faults, n + 2 + (given or 0) + 1)
    norms = np.array([np.linalg.norm(g) for g in G])
    scale = max(float(norms.max()), 1e-300)
    nz = np.flatnonzero(norms > 1e-9 * scale)
    p = int(nz.max()) + 1 if nz.size else 1
    if given is not None:
        p_req = int(given) + 1
        tail = float(norms[p_req:].max() / scale) if norms.size > p_req else 0.0
        return p_req, tail
    tail = float(norms[p:].max() / scale) if norms.size > p else 0.0
    return p, tail


def glr_threshold(ctx, scheme: str) -> dict:
    """Threshold of the chi2 (rms) evaluation for H0 ‖f‖_s ≤ L_f; ``scheme`` kf (Alg 10.6) or parity (10.11)."""
    from fdi_cli.evaluation.statistical.chi2 import (
        _disturbance_window_norm,
        probe_quadratic,
        residual_covariance,
        window_covariance,
    )

    opts = ctx.options
    if ctx.function not in ("chi2", "rms"):
        raise NumericsError(f"the {scheme}-glr threshold needs evaluation.function chi2 (or rms), "
                            f"not {ctx.function!r}")
    far = ctx.far if ctx.far is not None else 0.05
    Lf = float(opts.get("fault_bound") or 0.0)
    N = ctx.t.size if ctx.t is not None else max(4 * ctx.nw, 8)
    nr = ctx.form.system.n_outputs
    square = ctx.function == "rms"
    ev = (lambda r: ctx.evaluate(r) ** 2) if square else ctx.evaluate
    probe = probe_quadratic(ev, nr, N)
    h, W, K = probe["h"], probe["W"], probe["K"]
    if K * nr > 3000:
        raise NumericsError(f"GLR threshold: window × residuals = {K * nr} > 3000; shorten the window")
    conv_far = far_convention(far, ctx.far_per, N)  # per run: α = 1 − (1 − far)^{1/N} (evaluation.far)
    alpha = conv_far["far_per_sample_target"]
    cov = residual_covariance(ctx.form, ctx.plant, lags=K - 1)
    S = window_covariance(cov["R"], K)
    Kmat = np.kron(np.diag(h[::-1]), W)  # stacked oldest first
    M, Lw, names, info = _fault_window_matrix(ctx, scheme, opts.get("faults"), K, nr)
    Lbar2 = Lw * Lf ** 2
    w, V = np.linalg.eigh(S)
    if w.min() <= 1e-12 * max(w.max(), 1e-300):
        raise NumericsError("GLR threshold: the window covariance of the residual is singular (a residual "
                            "component carries no noise)")
    rho_d = 0.0
    if ctx.plant.disturbances and (opts.get("disturbances") or "bound") == "bound":
        rho_d = _disturbance_window_norm(ctx, K)
    dof_mode = opts.get("dof") or "theory"
    st = _quantile(w, V, M, Kmat, Lbar2, rho_d, alpha, dof_mode, K)
    value = math.sqrt(st["q"]) if square else st["q"]
    alg = "Algs 10.6, 10.7 (Sec. 10.4.1)" if scheme == "kf" else "Algs 10.11, 10.12 (Sec. 10.4.2)"
    d2, dist = st["delta2"], st["distribution"]
    out = {"value": float(value), "far_target": far, **conv_far, "alpha_per_sample": alpha,
           "fault_bound": Lf, "faults": names, "fault_window_samples": Lw, "Lbar_f2": Lbar2,
           "delta2": d2, "lambda_max": st["lambda_max"], "noncentrality": st["noncentrality"], "dof": st["dof"],
           "dof_mode": dof_mode, "whitened_statistic": st["whitened_statistic"], "window_kernel_samples": K,
           "residual_whiteness": cov["whiteness"], "disturbance_window_norm": rho_d, "distribution": dist,
           "bound": dist, **info, **st["gamma_rule"],
           "basis": f"upper {alpha:.3g} quantile of the fault-free windowed rᵀWr with the fault bounded by "
                    f"‖f‖_s ≤ {Lf:g} over {Lw} samples (δ̄² = {d2:.5g}; {dist}); Ding 2008, {alg}"}
    if dof_mode == "book":
        out["warning"] = "dof: book (= s, Ex. 10.1) is not the statistic's dof; the FAR is not guaranteed"
    return out


def _fault_window_matrix(ctx, scheme: str, faults, K: int, nr: int):
    """M_{f,s}: the stacked window of K residual samples as a map of the fault samples of the window (kf: the
    evaluation window, e(k−s) ≈ 0 (10.39); parity: the K + p − 1 samples of the FIR response of length p).
    Returns (M, the fault window Lw, the fault names, info for the report)."""
    info: dict = {}
    if scheme == "kf":
        G, names = fault_markov(ctx, faults, K)
        kf = G[0].shape[1]
        Lw = K  # fault window = evaluation window, e(k−s) ≈ 0 (10.39)
        M = np.zeros((K * nr, Lw * kf))
        for i in range(K):
            for j in range(i + 1):
                M[i * nr:(i + 1) * nr, j * kf:(j + 1) * kf] = G[i - j]
        info["assumption"] = "e(k−s) ≈ 0 (10.39): faults before the window are ignored"
        return M, Lw, names, info
    p, tail = _fir_length(ctx, faults, ctx.options.get("order"))
    if tail > 1e-6:
        raise NumericsError(f"parity-glr: the f → r response is not FIR of length {p} (relative tail "
                            f"{tail:.2e}); the scheme applies to parity-space (dead-beat) generators — "
                            "use kf-glr otherwise")
    G, names = fault_markov(ctx, faults, p)
    kf = G[0].shape[1]
    Lw = K + p - 1
    M = np.zeros((K * nr, Lw * kf))
    for i in range(K):  # residual sample k−K+1+i, fault sample k−Lw+1+j: lag = i + p − 1 − j
        for j in range(Lw):
            lag = i + p - 1 - j
            if 0 <= lag < p:
                M[i * nr:(i + 1) * nr, j * kf:(j + 1) * kf] = G[lag]
    info.update({"parity_order_s": p - 1, "fir_tail_relative": tail})
    return M, Lw, names, info


def _quantile(w, V, M, Kmat, Lbar2: float, rho_d: float, alpha: float, dof_mode: str, K: int) -> dict:
    """The upper α quantile ``q`` of the windowed statistic rᵀ K r under H0 (window covariance S = V diag(w) Vᵀ,
    fault map M with ‖f‖² ≤ L̄²_f, disturbance window norm ρ_d): the noncentral χ² (10.47) of the whitened
    statistic, else the triangle bound on a generalised χ². Also delta2, lambda_max, noncentrality, dof,
    whitened_statistic, distribution and ``gamma_rule`` (whitened: far_bound_gamma_rule, gamma; Algs 10.7/10.12)."""
    from scipy.stats import chi2, ncx2

    from fdi_cli.evaluation.statistical.chi2 import gchi2_isf

    Sih = (V * w ** -0.5) @ V.T
    Sh = (V * np.sqrt(w)) @ V.T
    lamMM = np.linalg.eigvalsh(Sih @ M @ M.T @ Sih)
    lam = np.linalg.eigvalsh(Sh @ Kmat @ Sh)
    lam_pos = lam[lam > 1e-12 * max(lam.max(), 1e-300)]
    whitened = bool(np.allclose(lam, 1.0, rtol=1e-6, atol=1e-6))
    dof = int(lam_pos.size) if dof_mode == "theory" else max(K - 1, 1)
    d2 = Lbar2 * float(lamMM.max())
    rule: dict = {}
    if whitened:
        nc = (math.sqrt(d2) + rho_d / math.sqrt(float(w.min()))) ** 2
        q = float(ncx2.isf(alpha, dof, nc)) if nc > 0 else float(chi2.isf(alpha, dof))
        dist = f"χ²({dof}{f', nc ≤ {nc:.5g}' if nc > 0 else ''}) (10.47)"
        gam = float(lamMM.min())
        rule["far_bound_gamma_rule"] = (float(ncx2.sf(gam * Lbar2, dof, nc)) if nc > 0
                                        else float(chi2.sf(gam * Lbar2, dof)))  # Alg 10.7 / 10.12
        rule["gamma"] = gam
    else:
        if dof_mode == "book":
            raise NumericsError("dof: book needs the whitened statistic (white residual, weight auto)")
        q0 = gchi2_isf(alpha, lam_pos)
        lmK = float(np.linalg.eigvalsh(Kmat).max())
        lmMKM = float(np.linalg.eigvalsh(M.T @ Kmat @ M).max()) if M.size else 0.0
        rK = math.sqrt(Lbar2 * lmMKM) + rho_d * math.sqrt(lmK)
        q = (math.sqrt(q0) + rK) ** 2
        nc = d2
        dist = (f"(√q_α(Σλ_iχ²(1)) + {rK:.4g})², {lam_pos.size} terms, λ ∈ [{lam_pos.min():.4g}, "
                f"{lam_pos.max():.4g}] (coloured residual or W ≠ Σ_r⁻¹: triangle bound)")
    return {"q": q, "delta2": d2, "lambda_max": float(lamMM.max()), "noncentrality": nc, "dof": dof,
            "whitened_statistic": whitened, "distribution": dist, "gamma_rule": rule}


_COMMON = {
    "fault_bound": F(Num("L_f: tolerated windowed RMS fault ‖f‖_s under H0 (10.34); 0 = no fault", minimum=0.0),
                     default=0.0),
    "faults": F(List(Str("fault name"), doc="additive faults entering M_{f,s} (default: all additive faults)")),
    "disturbances": F(Str("bound: bounded d shifts the mean (Sec. 11.1); ignore: noise only",
                          enum=["bound", "ignore"]), default="bound"),
    "dof": F(Str("theory: dim r̃ (default); book: s, as Ex. 10.1 prints (no FAR guarantee)",
                 enum=["theory", "book"]), default="theory"),
}

THRESHOLDS = [
    ThresholdMethod("kf-glr", "Ding 2008, Sec. 10.4.1 (Algs 10.6–10.8, 10.10)",
                    "noncentral χ² threshold of the whitened window statistic of a Kalman (or any) residual with "
                    "the fault bounded by ‖f‖_s ≤ L_f under H0 (eq. 10.47, e(k−s) ≈ 0)",
                    Map(dict(_COMMON)), lambda ctx: glr_threshold(ctx, "kf")),
    ThresholdMethod("parity-glr", "Ding 2008, Sec. 10.4.2 (Algs 10.11–10.12)",
                    "noncentral χ² threshold of rᵀΣ⁻¹r for a parity-space residual (exact window covariance, "
                    "M = V H_f,s) with ‖f‖_s ≤ L_f under H0",
                    Map({**_COMMON, "order": F(Num("parity order s (default: read from the FIR f → r response)",
                                                   integer=True, minimum=0))}),
                    lambda ctx: glr_threshold(ctx, "parity")),
]

"""Statistical residual evaluation and thresholds (Ding 2008, Ch. 10; Sec. 11.1 for bounded disturbances).

Scalar and vector tests (Secs. 10.2–10.3), each returning the threshold for the stated statistic:

* :func:`mean_test` — Alg 10.1 (σ known, J_th = z_{α/2} σ/√N) and Alg 10.2 (σ unknown, Student t);
* :func:`lr_known_mean` — Alg 10.3 (θ1 known: FAR-constrained z_α σ/√N and the LR sign rule θ1/2 with its FAR);
* :func:`glr_scalar`, :func:`glr_vector` — Algs 10.4/10.5, J_th = χ²_{n,α}/2 on S = (N/2) ȳᵀΣ⁻¹ȳ;
* :func:`variance_chi2`, :func:`variance_glr` — Sec. 10.2.4 (χ²(N−1) test; GLR with the Wilks threshold);
* :func:`neyman_pearson`, :func:`map_threshold`, :func:`bayes_threshold`, :func:`minimax_threshold` — Sec. 10.3
  for the Gaussian mean-shift problem (MAP/Bayes thresholds on ȳ with N samples; minimax by equalising the
  conditional risks, reading the garbled Sec. 10.3.4 as conditional risks).

The pipeline method ``chi2`` (registered below) sets the threshold for the ``chi2`` (or ``rms``)
evaluation of the actual residual generator under the declared Gaussian noise: the steady-state
covariance of r under w, v comes from a discrete Lyapunov equation on the ZOH-discretised internal form
(exact for the simulated held noise), the evaluation's window kernel and weight are read back from the
evaluation function itself, and the threshold is the quantile of the exact distribution of the windowed
quadratic form (a weighted sum of χ²(1); exactly χ²(n_r N_w) for a white residual with W = Σ_r⁻¹).
Deterministic bounded disturbances shift the mean: Alg 11.3's noncentral χ² (white, whitened case) or the
triangle-inequality bound otherwise (both keep FAR ≤ α for every admissible disturbance). ``far`` is per run
of the simulated duration unless ``evaluation.threshold.far_per: sample``: the per-sample level is then
α = 1 − (1 − far)^{1/N} over the N evaluated samples (:mod:`fdi_cli.evaluation.far`: exact for independent
samples, conservative for the correlated window statistic by the Gaussian correlation inequality).
"""

from __future__ import annotations

import math

import numpy as np

from fdi_cli.errors import NumericsError
from fdi_cli.evaluation.far import far_convention
from fdi_cli.evaluation.registry import ThresholdMethod
from fdi_cli.spec.schema import F, Map, Str

# ---- Secs. 10.2–10.3: elementary tests -------------------------------------------------------------


def mean_test(alpha: float, N: int, sigma: float | None = None, s: float | None = None) -> dict:
    """Alg 10.1 (σ known): J_th = z_{α/2} σ/√N on |ȳ|; Alg 10.2 (σ unknown): t_{α/2, N−1} s/√N."""
    from scipy.stats import norm, t

    if sigma is not None:
        z = float(norm.isf(alpha / 2))
        return {"value": z * sigma / math.sqrt(N), "z": z, "statistic": "|ȳ|", "algorithm": "10.1"}
    tt = float(t.isf(alpha / 2, N - 1))
    return {"value": tt * s / math.sqrt(N), "t": tt, "statistic": "|ȳ|", "algorithm": "10.2"}


def lr_known_mean(alpha: float, N: int, sigma: float, theta1: float) -> dict:
    """Alg 10.3 (θ0 = 0, θ1 > 0 known): threshold on ȳ for FAR α, and the LR sign rule ȳ > θ1/2."""
    from scipy.stats import norm

    z = float(norm.isf(alpha))
    se = sigma / math.sqrt(N)
    return {"value": z * se, "lr_sign_rule": theta1 / 2, "far_sign_rule": float(norm.sf(theta1 / (2 * se))),
            "fdr": float(norm.sf((z * se - theta1) / se)), "statistic": "ȳ", "algorithm": "10.3"}


def glr_scalar(alpha: float) -> dict:
    """Alg 10.4: S = (Σy)²/(2σ²N) > J_th = χ²_{1,α}/2 (identical to Alg 10.1)."""
    from scipy.stats import chi2

    return {"value": float(chi2.isf(alpha, 1)) / 2, "statistic": "S = N ȳ²/(2σ²)", "algorithm": "10.4"}


def glr_vector(alpha: float, n: int) -> dict:
    """Alg 10.5: S = (N/2) ȳᵀ Σ⁻¹ ȳ > J_th = χ²_{n,α}/2."""
    from scipy.stats import chi2

    return {"value": float(chi2.isf(alpha, n)) / 2, "statistic": "S = (N/2) ȳᵀΣ⁻¹ȳ", "algorithm": "10.5"}


def variance_chi2(alpha: float, N: int) -> dict:
    """Sec. 10.2.4(a): (N−1)s²/σ0² > χ²_{N−1,α}."""
    from scipy.stats import chi2

    return {"value": float(chi2.isf(alpha, N - 1)), "statistic": "(N−1)s²/σ0²", "section": "10.2.4"}


def variance_glr_statistic(y: np.ndarray, sigma0: float) -> float:
    """(10.21) corrected (N ln σ0): S = (N/2)(ρ − 1 − ln ρ), ρ = σ̂1²/σ0² (zero-mean model)."""
    y = np.asarray(y, float)
    rho = float((y ** 2).mean()) / sigma0 ** 2
    return 0.5 * y.size * (rho - 1 - math.log(rho))


def variance_glr(alpha: float) -> dict:
    """Sec. 10.2.4(b): threshold χ²_{1,α}/2 on S (Wilks, asymptotic; calibrate by Monte Carlo for small N)."""
    from scipy.stats import chi2

    return {"value": float(chi2.isf(alpha, 1)) / 2, "asymptotic": True, "section": "10.2.4"}


def neyman_pearson(alpha: float, N: int, sigma: float, theta0: float, theta1: float) -> dict:
    """Sec. 10.3.1: the most powerful test of θ0 vs θ1 at level α is ȳ ≷ θ0 ± z_α σ/√N (LR monotone in ȳ)."""
    from scipy.stats import norm

    se = sigma / math.sqrt(N)
    sgn = 1.0 if theta1 > theta0 else -1.0
    thr = theta0 + sgn * float(norm.isf(alpha)) * se
    return {"value": thr, "far": alpha, "fdr": float(norm.sf(sgn * (thr - theta1) / se)), "statistic": "ȳ"}


def bayes_threshold(N: int, sigma: float, theta0: float, theta1: float, P0: float,
                    C: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 1.0), (1.0, 0.0))) -> dict:
    """Sec. 10.3.3 (10.30): decide H1 if ln(p1/p0) > ln(P0/P1) + ln((C10 − C00)/(C01 − C11)); C[i][j] = cost of
    deciding D_i under H_j. For the Gaussian mean shift on ȳ (σ²/N): threshold on ȳ, FAR and FDR."""
    from scipy.stats import norm

    P1 = 1 - P0
    (C00, C01), (C10, C11) = C
    eta = math.log(P0 / P1) + math.log((C10 - C00) / (C01 - C11))
    var = sigma ** 2 / N
    thr = var / (theta1 - theta0) * eta + (theta1 + theta0) / 2
    se = math.sqrt(var)
    sgn = 1.0 if theta1 > theta0 else -1.0
    return {"value": thr, "llr_threshold": eta, "far": float(norm.sf(sgn * (thr - theta0) / se)),
            "fdr": float(norm.sf(sgn * (thr - theta1) / se)), "statistic": "ȳ"}


def map_threshold(N: int, sigma: float, theta0: float, theta1: float, P0: float) -> dict:
    """Sec. 10.3.2 (10.29): MAP = Bayes with symmetric costs; J_th = (σ²/N)/(θ1−θ0) ln(P0/P1) + (θ1+θ0)/2."""
    return bayes_threshold(N, sigma, theta0, theta1, P0)


def minimax_threshold(N: int, sigma: float, theta0: float, theta1: float,
                      C: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 1.0), (1.0, 0.0))) -> dict:
    """Sec. 10.3.4 (reconstructed): max over P0 of the Bayes risk; the minimax rule equalises the conditional
    risks C00(1−FAR) + C10 FAR = C01 (1−FDR) + C11 FDR. Solved for the threshold on ȳ."""
    from scipy.optimize import brentq
    from scipy.stats import norm

    (C00, C01), (C10, C11) = C
    se = sigma / math.sqrt(N)
    sgn = 1.0 if theta1 > theta0 else -1.0

    def gap(x):
        far = norm.sf(sgn * (x - theta0) / se)
        fdr = norm.sf(sgn * (x - theta1) / se)
        return (C00 * (1 - far) + C10 * far) - (C01 * (1 - fdr) + C11 * fdr)

    lo, hi = sorted([theta0, theta1])
    span = 10 * se + (hi - lo)
    x = brentq(gap, lo - span, hi + span)
    return {"value": float(x), "far": float(norm.sf(sgn * (x - theta0) / se)),
            "fdr": float(norm.sf(sgn * (x - theta1) / se)), "statistic": "ȳ"}


# ---- distributions of quadratic forms --------------------------------------------------------------------

def gchi2_sf(x: float, lam: np.ndarray) -> float:
    """P(Σ λ_i χ²(1) > x) for λ_i > 0 by Imhof's (1961) inversion formula."""
    from scipy.integrate import quad

    lam = np.asarray(lam, float)
    lam = lam[lam > 1e-14 * lam.max()]

    def integrand(u):
        th = 0.5 * np.arctan(lam * u).sum() - 0.5 * x * u
        rho = np.exp(0.25 * np.log1p((lam * u) ** 2).sum())
        return math.sin(th) / (u * rho)

    import warnings

    with warnings.catch_warnings():  # the oscillating tail converges slowly; accuracy checked by tests (MC)
        warnings.simplefilter("ignore")
        val, _ = quad(integrand, 0, np.inf, limit=500, epsabs=1e-12)
    return float(min(max(0.5 + val / math.pi, 0.0), 1.0))


def gchi2_isf(alpha: float, lam: np.ndarray) -> float:
    """Upper α quantile of Σ λ_i χ²(1): exact χ² when the λ are equal, else Imhof + root finding."""
    from scipy.optimize import brentq
    from scipy.stats import chi2

    lam = np.asarray(lam, float)
    lam = lam[lam > 1e-12 * lam.max()]
    if lam.max() - lam.min() <= 1e-9 * lam.max():
        return float(lam.mean() * chi2.isf(alpha, lam.size))
    mean, sd = lam.sum(), math.sqrt(2 * (lam ** 2).sum())
    lo = max(mean - 2 * sd, 0.0)
    hi = mean + sd * max(6.0, 3 * math.sqrt(-math.log(alpha)))
    while gchi2_sf(hi, lam) > alpha:
        hi *= 2
    return float(brentq(lambda x: gchi2_sf(x, lam) - alpha, lo, hi, xtol=1e-10 * hi))


# ---- residual covariance from the internal form ---------------------------------------------------------

def residual_covariance(form, plant, lags: int = 0) -> dict:
    """Steady-state covariance of r under the declared noise (w with Q_w, v with R_v, white per sample,
    held over the sample): discrete Lyapunov equation X = A X Aᵀ + B Q Bᵀ on the ZOH-discretised internal
    form; R(τ) = cov(r(k+τ), r(k)) for τ = 0..lags. Returns dict(R0, R (lags+1, nr, nr), white)."""
    from scipy.linalg import block_diag

    from fdi_cli.numerics.norms import stable_part
    from fdi_cli.simulate.assembly import discretise

    sl_w, sl_v = form.slices["w"], form.slices["v"]
    cols = list(range(sl_w.start, sl_w.stop)) + list(range(sl_v.start, sl_v.stop))
    mats = []
    if sl_w.stop > sl_w.start:
        if plant.Qw is None:
            raise NumericsError("process noise channels without a covariance")
        mats.append(np.asarray(plant.Qw, float))
    if sl_v.stop > sl_v.start:
        mats.append(np.asarray(plant.Rv, float) if plant.Rv is not None else np.zeros((sl_v.stop - sl_v.start,) * 2))
    if not mats or not any(np.any(M) for M in mats):
        raise NumericsError("statistical threshold: no noise is declared (noise.process / noise.measurement); "
                            "use a norm-based threshold")
    Q = block_diag(*mats)
    sys = form.system.columns(cols)
    if not sys.discrete:
        if plant.ts is None:
            raise NumericsError("statistical threshold for a continuous plant needs plant.ts (the sampled noise)")
        sys = discretise(sys, float(plant.ts))
    st = stable_part(sys, "residual covariance (the noise reaches r through an unstable mode)")
    if st.n:
        X = st.domain.lyapunov(st.A, st.B @ Q @ st.B.T)[0]
        X = (X + X.T) / 2
    else:
        X = np.zeros((0, 0))
    R = np.empty((lags + 1, st.n_outputs, st.n_outputs))
    R[0] = st.C @ X @ st.C.T + st.D @ Q @ st.D.T
    cross = st.A @ X @ st.C.T + st.B @ Q @ st.D.T  # cov(x(k+1), r(k))
    Ak = np.eye(st.n)
    for tau in range(1, lags + 1):
        R[tau] = st.C @ Ak @ cross
        Ak = Ak @ st.A
    R0 = (R[0] + R[0].T) / 2
    rel = 0.0
    if lags:
        rel = float(max(np.linalg.norm(R[k]) for k in range(1, lags + 1)) / max(np.linalg.norm(R0), 1e-300))
    return {"R0": R0, "R": R, "whiteness": rel, "white": rel < 1e-6}


def window_covariance(R: np.ndarray, K: int) -> np.ndarray:
    """Covariance of the stacked window [r(k−K+1); …; r(k)] from the autocovariances R(τ) (block Toeplitz)."""
    nr = R.shape[1]
    S = np.empty((K * nr, K * nr))
    for i in range(K):
        for j in range(K):
            tau = i - j
            S[i * nr:(i + 1) * nr, j * nr:(j + 1) * nr] = R[tau] if tau >= 0 else R[-tau].T
    return (S + S.T) / 2


def probe_quadratic(evaluate, nr: int, N: int) -> dict:
    """Read the evaluation back: J(k) = Σ_j h(k−j) r(j)ᵀ W r(j) for the chi2 (or squared rms) function.

    Unit probes at sample 0 give h·W_ii, pairs give W_ij; a random probe checks the model (NumericsError
    otherwise). Returns kernel h (trimmed where it is < 1e-12 of its max) and W.
    """
    N = max(N, 2)
    P = np.zeros((nr + nr * (nr - 1) // 2, N, nr))
    pairs = []
    for i in range(nr):
        P[i, 0, i] = 1.0
    k = nr
    for i in range(nr):
        for j in range(i + 1, nr):
            P[k, 0, i] = P[k, 0, j] = 1.0
            pairs.append((i, j, k))
            k += 1
    J = evaluate(P)
    ref = int(np.argmax(J[:nr, 0])) if nr else 0
    h = J[ref] / max(J[ref, 0], 1e-300)
    W = np.diag(J[:nr, 0] / max(h[0], 1e-300))
    for i, j, kk in pairs:
        W[i, j] = W[j, i] = 0.5 * (J[kk, 0] - W[i, i] - W[j, j])
    scale = max(float(np.abs(h).max()), 1e-300)
    K = int(np.flatnonzero(np.abs(h) > 1e-12 * scale).max()) + 1
    # check: a random probe must follow the model
    rng = np.random.default_rng(0)
    x = rng.standard_normal((1, min(N, K + 5), nr))
    Jx = evaluate(x)[0]
    q = np.einsum("ni,ij,nj->n", x[0], W, x[0])
    model = np.convolve(q, h[: x.shape[1]])[: x.shape[1]]
    if not np.allclose(Jx, model, rtol=1e-6, atol=1e-9 * max(float(np.abs(model).max()), 1e-300)):
        raise NumericsError("the evaluation function is not a windowed quadratic form Σ h(k−j) r(j)ᵀ W r(j); "
                            "the chi2 threshold applies to evaluation.function chi2 (or rms)")
    return {"h": h[:K], "W": W, "K": K}


# ---- the pipeline method -----------------------------------------------------------------------------------

def _disturbance_window_norm(ctx, K: int) -> float:
    """Bound on ‖r_d‖ over a window of K samples (Euclidean, stacked): Σ_g γ_g δ_g (l2, H∞ gain of the
    discretised d → r; Sec. 11.1 eq. 11.7) or √K γ_pp δ_g (peak bound)."""
    from fdi_cli.evaluation.norm.nominal import peak_gain_bound
    from fdi_cli.numerics.norms import hinf_norm
    from fdi_cli.simulate.assembly import discretise

    plant, form = ctx.plant, ctx.form
    tot = 0.0
    d0 = form.slices["d"].start
    for g in plant.disturbances:
        if g.bound is None:
            raise NumericsError(f"disturbance {g.name} has no bound; the chi2 threshold needs it (or "
                                "options.disturbances: ignore)")
        sys = form.system.columns([d0 + c for c in g.cols])
        if not sys.discrete:
            sysd = discretise(sys, float(plant.ts))
            # the simulated l2 bound is on ∫‖d‖² = ts Σ‖d_k‖²: the sample energy is bound²/ts
            scale = 1.0 / math.sqrt(float(plant.ts))
        else:
            sysd, scale = sys, 1.0
        if g.bound_kind == "l2":
            tot += hinf_norm(sysd) * g.bound * scale
        else:
            tot += math.sqrt(K) * peak_gain_bound(sysd) * g.bound
    return tot


def chi2_threshold(ctx) -> dict:
    """Threshold for the windowed quadratic evaluation under Gaussian noise (+ bounded d); see module doc."""
    from scipy.stats import chi2, ncx2

    opts = ctx.options
    conv = opts.get("convention") or "consistent"
    far = ctx.far if ctx.far is not None else 0.01
    N = ctx.t.size if ctx.t is not None else max(4 * ctx.nw, 8)
    conv_far = far_convention(far, ctx.far_per, N)
    nr = ctx.form.system.n_outputs
    if ctx.function not in ("chi2", "rms"):
        raise NumericsError(f"the chi2 threshold needs evaluation.function chi2 (or rms), not {ctx.function!r}")
    square = ctx.function == "rms"  # rms = sqrt(quadratic): threshold on J², reported on J
    ev = (lambda r: ctx.evaluate(r) ** 2) if square else ctx.evaluate
    probe = probe_quadratic(ev, nr, N)
    h, W, K = probe["h"], probe["W"], probe["K"]
    cov = residual_covariance(ctx.form, ctx.plant, lags=K - 1)
    alpha = conv_far["far_per_sample_target"]  # per run: 1 − (1 − far)^{1/N}, conservative (evaluation.far)
    if K * nr > 4000:
        raise NumericsError(f"chi2 threshold: window × residuals = {K * nr} > 4000; shorten the window")
    S = window_covariance(cov["R"], K)
    Kmat = np.kron(np.diag(h[::-1]), W)  # stacked order: oldest first
    w, V = np.linalg.eigh(S)
    Sh = (V * np.sqrt(np.clip(w, 0, None))) @ V.T
    lam = np.linalg.eigvalsh(Sh @ Kmat @ Sh)
    lam = lam[lam > 1e-12 * max(lam.max(), 1e-300)]
    dof = int(lam.size)
    rho = 0.0
    if ctx.plant.disturbances and (opts.get("disturbances") or "bound") == "bound":
        rho = _disturbance_window_norm(ctx, K)
    equal = lam.max() - lam.min() <= 1e-6 * lam.max()
    info = {}
    if conv == "book":
        # Ding 2008 Alg 10.6/Ex 10.1 as printed: residual taken white with Σ_r = R(0), χ² with s = N_w − 1 dof
        dof_b = max(K - 1, 1)
        lam0 = np.linalg.eigvalsh(np.linalg.cholesky(cov["R0"]).T @ W @ np.linalg.cholesky(cov["R0"]))
        scale = float(lam0.mean())
        nc = rho ** 2 * float(np.linalg.eigvalsh(W).max()) / scale if rho else 0.0
        q = scale * (ncx2.isf(alpha, dof_b, nc) if nc > 0 else chi2.isf(alpha, dof_b))
        nc_txt = f", nc={nc:.4g}" if nc else ""
        dist = f"{scale:.4g}·χ²({dof_b}{nc_txt}) (book: white, s = N_w − 1 dof)"
    elif rho == 0.0:
        q = gchi2_isf(alpha, lam)
        dist = (f"{lam.mean():.4g}·χ²({dof})" if equal else f"Σ λ_i χ²(1), {dof} terms, λ ∈ [{lam.min():.4g}, "
                f"{lam.max():.4g}] (exact, Imhof)")
    elif equal:
        s = float(lam.mean())
        nc = rho ** 2 * float(np.linalg.eigvalsh(Kmat).max()) / s
        q = s * float(ncx2.isf(alpha, dof, nc))
        dist = f"{s:.4g}·χ²({dof}, nc ≤ {nc:.4g}) (Alg 11.3, eq. 11.18)"
        info["noncentrality_bound"] = nc
    else:
        q0 = gchi2_isf(alpha, lam)
        rK = rho * math.sqrt(float(np.linalg.eigvalsh(Kmat).max()))
        q = (math.sqrt(q0) + rK) ** 2
        dist = (f"(√q_α(Σλ_iχ²(1)) + ‖K^½ r_d‖)², λ ∈ [{lam.min():.4g}, {lam.max():.4g}] (triangle bound for the "
                "disturbance-shifted mean)")
    value = math.sqrt(q) if square else q
    out = {"value": float(value), "far_target": far, **conv_far, "alpha_per_sample": alpha,
           "convention": conv, "distribution": dist, "dof": dof, "window_kernel_samples": K,
           "residual_covariance": cov["R0"].tolist(), "residual_whiteness": cov["whiteness"],
           "disturbance_window_norm": rho, "statistic": "Σ_window rᵀ W r" + (" (reported as its square root, "
                                                                           "the rms)" if square else ""),
           **info,
           "bound": dist,
           "basis": f"upper {alpha:.3g} quantile of the fault-free windowed quadratic form under the steady-state "
                    f"noise covariance (discrete Lyapunov on the internal form; {dist}); Ding 2008, Secs. 10.2.3, "
                    "10.4.1, 11.1 (Alg 11.3)" + ("" if ctx.far_per == "sample" else
                                                  f"; per-run FAR {far:g}: α = 1 − (1 − FAR)^(1/{N}), "
                                                  "conservative for the correlated window statistic")}
    if conv == "book" and not cov["white"]:
        out["warning"] = (f"convention book assumes a white residual; the residual's lag autocovariance is "
                          f"{cov['whiteness']:.2g} of its variance, so the FAR is not guaranteed")
    return out


CHI2_OPTIONS = Map({
    "convention": F(Str("consistent (exact distribution of the statistic, default) or book (white residual, "
                        "N_w − 1 dof as in Ex. 10.1)", enum=["consistent", "book"]), default="consistent"),
    "disturbances": F(Str("bound: bounded d shifts the mean (Alg 11.3); ignore: noise only",
                          enum=["bound", "ignore"]), default="bound"),
})

THRESHOLDS = [
    ThresholdMethod("chi2", "Ding 2008, Secs. 10.2.3, 10.4.1, 11.1 (Algs 10.5, 10.6, 11.3)",
                    "(noncentral) χ² quantile of the windowed rᵀWr under the Lyapunov residual covariance of the "
                    "declared Gaussian noise, for the FAR", CHI2_OPTIONS, chi2_threshold),
]


"""Adaptive threshold for stochastically uncertain systems (Ding 2008, Sec. 11.2, Alg. 11.4, Thms 11.1–11.5).

Plant (11.19)–(11.21): x(k+1) = (A + Σ p_i(k) A_i) x + (B + Σ p_i B_i) u + …, y = (C + Σ p_i C_i) x + …,
p(k) zero-mean, white, E p_i² = σ_i² (σ_i² read as the variance). The residual's distribution is
unknown, so the threshold is distribution-free: Markov's inequality on J² (corrected: the book's
Tchebycheff chain for β(N) does not bound the probability as printed),

    prob(J(k) > J_th(k)) ≤ E J(k)² / J_th(k)² = α   ⇒   J_th(k) = ( (δ²_r̄max + E‖e_J(k)‖²) / α )^{1/2},

which is (11.36) with the minimal β(N) of (11.38) (σ_r,max cancels). The book
bounds E‖(1/N) Σ e_r‖² by η/N (Thm 11.1, η from the LMIs of Thms 11.3–11.5 and ε_Φ, ε_Π); here the same
quantity is computed **exactly** from the second-moment recursion of the augmented system (11.24)–(11.25)
driven by the known plant input u(k) on the simulation grid (and the declared Gaussian noise w, v, whose
covariances enter additively), so the threshold is adaptive in u as Alg. 11.4 states and never above the
book's bound. The state of the recursion is [x_plant; x_generator; the evaluation's window (delay line)],
so the window mean (11.31), the instantaneous norm (11.28) and the rms/chi2 windows are exact:

* ``average`` / ``peak`` (J = ‖Σ_j h(k−j) r(j)‖, h read back from the evaluation): E J² from the delay line;
* ``rms`` / ``chi2`` (J² resp. J = Σ_j h(k−j) r(j)ᵀ W r(j)): E of the quadratic form from E r rᵀ
  (for chi2, Markov on J itself: J_th = E J / α).

Bounded disturbances (Thm 11.2) add the bound δ_r̄max on the mean r̄_d of the nominal d → r (energy-to-peak
or peak-to-peak gain times the bound); the extra second moment that d causes through the uncertain
parameters (A_i x_d, E_i d) is not bounded here (reported as a caveat; ``disturbances: ignore`` drops d).
The FAR claim is per sample (FAR ≤ α at every k), a bound, not an equality (Markov is conservative). ``far`` is
per run unless ``evaluation.threshold.far_per: sample``: a per-run target p gives α = p/N over the N samples (union
bound, :mod:`fdi_cli.evaluation.far`; the claim stays a bound under any dependence of the samples).
"""

from __future__ import annotations

import math

import numpy as np

from fdi_cli.errors import NumericsError
from fdi_cli.evaluation.far import far_convention
from fdi_cli.evaluation.registry import ThresholdMethod
from fdi_cli.spec.schema import Bool, F, Map, Str


def stochastic_model(ctx):
    """The typed :class:`~fdi_cli.model.uncertainty.Stochastic` model of the plant (or NumericsError)."""
    from fdi_cli.model.uncertainty import ParametricBox, Stochastic, from_spec

    U = (getattr(ctx.plant, "meta", None) or {}).get("uncertainty")
    if U is None and ctx.uncertainty is not None:
        U = from_spec(ctx.uncertainty, ctx.plant)
    if isinstance(U, ParametricBox):
        raise NumericsError("markov-adaptive: a parametric box is not white in time; declare uncertainty.stochastic")
    if not isinstance(U, Stochastic):
        raise NumericsError("markov-adaptive (Alg. 11.4) needs a stochastically uncertain plant "
                            "(uncertainty.stochastic)")
    return U


def augmented_terms(plant, generator, U):
    """(nominal SS, [perturbation SS_i]) of the internal form [u, d, f, w, v] → r, (11.24)–(11.25):
    the internal form is affine in the plant matrices, so each term is form(plant + M_i) − form(plant)."""
    from fdi_cli.model.internal import internal_form

    form0 = internal_form(plant, generator)
    S0 = form0.system
    terms = []
    for i in range(U.count):
        e = np.zeros(U.count)
        e[i] = 1.0
        Si = internal_form(U.realisation(plant, e), generator).system
        terms.append(tuple(np.asarray(getattr(Si, k), float) - np.asarray(getattr(S0, k), float)
                           for k in ("A", "B", "C", "D")))
    return form0, terms


def _linear_kernel(evaluate, nr: int, N: int) -> np.ndarray:
    """h of J(k) = ‖Σ_j h(k−j) r(j)‖ (average, peak), checked on a random probe."""
    N = max(N, 2)
    P = np.zeros((1, N, nr))
    P[0, 0, 0] = 1.0
    h = evaluate(P)[0]
    scale = max(float(np.abs(h).max()), 1e-300)
    K = int(np.flatnonzero(np.abs(h) > 1e-12 * scale).max()) + 1
    h = h[:K]
    rng = np.random.default_rng(0)
    x = rng.standard_normal((1, min(N, K + 5), nr))
    conv = np.stack([np.convolve(x[0, :, c], h)[: x.shape[1]] for c in range(nr)], axis=1)
    if not np.allclose(evaluate(x)[0], np.linalg.norm(conv, axis=1), rtol=1e-6, atol=1e-12):
        raise NumericsError("markov-adaptive: the evaluation is not ‖Σ h(k−j) r(j)‖ nor a windowed quadratic form")
    return h


def residual_moments(sys0, terms, variances, Q, su, sn, u, h=None) -> dict:
    """Exact moments of the residual of x⁺ = A(p)x + B(p)[u; n], r = C(p)x + D(p)[u; n] with white p.

    ``su``/``sn``: input columns of u and of the white noise n (covariance Q); other inputs are zero.
    Returns E r(k) and E r(k) r(k)ᵀ for every k — or, with FIR taps ``h``, of r_h(k) = Σ_j h_j r(k−j),
    through a delay line [r(k−1); …; r(k−K+1)] appended to the state. p(k), n(k) are independent of the
    state at k, so E ζ⁺ζ⁺ᵀ = Φ_0 S Φ_0ᵀ + Σ σ_i² Φ_i S Φ_iᵀ + N Q Nᵀ with S = E ζζᵀ, ζ = [x; z; u(k)]
    (the second-moment recursion behind Thms 11.1, 11.3–11.5). The initial state is zero.
    """
    A0, B0, C0, D0 = (np.asarray(M, float) for M in (sys0.A, sys0.B, sys0.C, sys0.D))
    n, nr = A0.shape[0], C0.shape[0]
    Nk = u.shape[0]
    hh = np.ones(1) if h is None else np.asarray(h, float)
    K = hh.size
    nz = (K - 1) * nr
    nX = n + nz

    def blocks(A, B, C, D, nominal):
        Bu, Du = B[:, su], D[:, su]
        ku = Bu.shape[1]
        Phi = np.zeros((nX, nX + ku))
        Phi[:n, :n] = A
        Phi[:n, nX:] = Bu
        if nz:
            Phi[n:n + nr, :n] = C
            Phi[n:n + nr, nX:] = Du
            if nominal and nz > nr:
                Phi[n + nr:, n:nX - nr] = np.eye(nz - nr)
        Psi = np.zeros((nr, nX + ku))
        Psi[:, :n] = hh[0] * C
        Psi[:, nX:] = hh[0] * Du
        if nominal:
            for j in range(1, K):
                Psi[:, n + (j - 1) * nr:n + j * nr] = hh[j] * np.eye(nr)
        return Phi, Psi

    Phi0, Psi0 = blocks(A0, B0, C0, D0, True)
    pert = [blocks(*t, False) for t in terms]
    Bn, Dn = B0[:, sn], D0[:, sn]
    Nx = np.vstack([Bn, Dn, np.zeros((max(nz - nr, 0), Bn.shape[1]))]) if nz else Bn
    Nr = hh[0] * Dn
    QN, Qr = Nx @ Q @ Nx.T, Nr @ Q @ Nr.T
    ku = Phi0.shape[1] - nX
    m = np.zeros(nX)
    P = np.zeros((nX, nX))
    mean = np.empty((Nk, nr))
    second = np.empty((Nk, nr, nr))
    S = np.empty((nX + ku, nX + ku))
    for k in range(Nk):
        uk = np.asarray(u[k], float) if ku else np.zeros(0)
        zeta = np.concatenate([m, uk])
        S[:nX, :nX] = P
        S[:nX, nX:] = np.outer(m, uk)
        S[nX:, :nX] = S[:nX, nX:].T
        S[nX:, nX:] = np.outer(uk, uk)
        R = Psi0 @ S @ Psi0.T + Qr
        Pn = Phi0 @ S @ Phi0.T + QN
        for var, (Phi_i, Psi_i) in zip(variances, pert):
            R += var * (Psi_i @ S @ Psi_i.T)
            Pn += var * (Phi_i @ S @ Phi_i.T)
        mean[k] = Psi0 @ zeta
        second[k] = (R + R.T) / 2
        m = Phi0 @ zeta
        P = (Pn + Pn.T) / 2
    return {"mean": mean, "second": second}


def mean_square_radius(A0, As, variances) -> float:
    """Spectral radius of X ↦ A_0 X A_0ᵀ + Σ σ_i² A_i X A_iᵀ (< 1: mean-square stable, Sec. 8.5 / 11.2)."""
    L = np.kron(A0, A0) + sum(v * np.kron(A, A) for v, A in zip(variances, As))
    return float(np.abs(np.linalg.eigvals(L)).max()) if L.size else 0.0


def _disturbance_mean_bound(form, plant) -> float:
    """δ_r̄max ≥ sup_k ‖r̄_d(k)‖ of the nominal d → r (Thm 11.2): l2 groups by the energy-to-peak gain
    λ_max(C W Cᵀ)^{1/2} + σ_max(D) (W the controllability Gramian), peak groups by the peak-to-peak bound."""
    from fdi_cli.evaluation.norm.nominal import peak_gain_bound

    tot = 0.0
    d0 = form.slices["d"].start
    for g in plant.disturbances:
        if g.bound is None:
            raise NumericsError(f"markov-adaptive: disturbance {g.name} has no bound (or options.disturbances: "
                                "ignore)")
        sys = form.system.columns([d0 + c for c in g.cols])
        if g.bound_kind == "l2":
            W = sys.domain.lyapunov(sys.A, sys.B @ sys.B.T)[0] if sys.n else np.zeros((0, 0))
            gain = math.sqrt(max(float(np.linalg.eigvalsh(sys.C @ W @ sys.C.T).max()), 0.0)) if sys.n else 0.0
            gain += float(np.linalg.norm(sys.D, 2)) if sys.D.size else 0.0
        else:
            gain = peak_gain_bound(sys)
        tot += gain * float(g.bound)
    return tot


def markov_adaptive(ctx) -> dict:
    """Alg. 11.4 threshold series J_th(k) = ((δ²_r̄ + E‖e_J(k)‖²)/α)^{1/2} (see the module docstring)."""
    from scipy.linalg import block_diag

    from fdi_cli.evaluation.statistical.chi2 import probe_quadratic

    plant, gen = ctx.plant, ctx.generator
    if not plant.discrete or not gen.discrete:
        raise NumericsError("markov-adaptive: the stochastic model (11.19) is a discrete-time one; declare a "
                            "discrete plant (plant.domain: discrete)")
    U = stochastic_model(ctx)
    far = ctx.far if ctx.far is not None else 0.05
    opts = ctx.options
    form, terms = augmented_terms(plant, gen, U)
    S0 = form.system
    rho = mean_square_radius(S0.A, [t[0] for t in terms], U.variances)
    if rho >= 1.0:
        raise NumericsError(f"markov-adaptive: the residual generator is not mean-square stable under the "
                            f"stochastic parameters (spectral radius of the second-moment map {rho:.4g} ≥ 1)")
    sl = form.slices
    su, sn = sl["u"], slice(sl["w"].start, sl["v"].stop)
    mats = []
    if sl["w"].stop > sl["w"].start:
        mats.append(np.asarray(plant.Qw, float) if plant.Qw is not None else np.zeros((sl["w"].stop - sl["w"].start,) * 2))
    if sl["v"].stop > sl["v"].start:
        mats.append(np.asarray(plant.Rv, float) if plant.Rv is not None else np.zeros((sl["v"].stop - sl["v"].start,) * 2))
    Q = block_diag(*mats) if mats else np.zeros((0, 0))
    N = ctx.t.size if ctx.t is not None else max(4 * ctx.nw, 8)
    conv_far = far_convention(far, ctx.far_per, N, "union")
    alpha = conv_far["far_per_sample_target"]
    ku = su.stop - su.start
    u = ctx.plant_input if ctx.plant_input is not None else ctx.known_input
    u = np.zeros((N, ku)) if u is None else np.asarray(u, float).reshape(N, -1)[:, :ku]
    nr = S0.n_outputs
    f = ctx.function
    use_d = bool(plant.disturbances) and (opts.get("disturbances") or "bound") == "bound"
    dbar = _disturbance_mean_bound(form, plant) if use_d else 0.0
    if f in ("average", "peak"):
        h = _linear_kernel(ctx.evaluate, nr, N)
        if h.size * nr > 600:
            raise NumericsError(f"markov-adaptive: window × residuals = {h.size * nr} > 600 (delay-line state)")
        mom = residual_moments(S0, terms, U.variances, Q, su, sn, u, h)
        EJ2 = np.trace(mom["second"], axis1=1, axis2=2) + (float(np.abs(h).sum()) * dbar) ** 2
        series = np.sqrt(EJ2 / alpha)
        stat = "J²"
    elif f in ("rms", "chi2"):
        ev = (lambda r: ctx.evaluate(r) ** 2) if f == "rms" else ctx.evaluate
        pr = probe_quadratic(ev, nr, N)
        h, W = pr["h"], pr["W"]
        mom = residual_moments(S0, terms, U.variances, Q, su, sn, u)
        q = np.einsum("ij,kji->k", W, mom["second"])
        EQ = np.convolve(q, h)[:N] + float(h.sum()) * float(np.linalg.eigvalsh(W).max()) * dbar ** 2
        series = np.sqrt(EQ / alpha) if f == "rms" else EQ / alpha
        EJ2 = EQ
        stat = "J²" if f == "rms" else "J"
    else:
        raise NumericsError(f"markov-adaptive: evaluation.function {f!r} is not supported (average, peak, rms, chi2)")
    adaptive = opts.get("adaptive", True)
    value = series if adaptive else float(series.max())
    out = {"value": value, "far_target": far, **conv_far, "far_bound": "per sample, FAR ≤ α (Markov)",
           "mean_square_radius": rho, "delta_rbar_max": dbar, "E_statistic_final": float(EJ2[-1]),
           "E_statistic_max": float(EJ2.max()), "parameters": U.count,
           "variances": list(map(float, U.variances)), "statistic_moment": f"E {stat}",
           "basis": f"Markov's inequality on {stat}: J_th(k) = (E {stat}(k)/α)" + ("^½" if stat == "J²" else "")
                    + f" with α = {alpha:g}, E {stat} exact from the second-moment recursion of the stochastically "
                    "uncertain augmented system driven by the known input (Ding 2008, Sec. 11.2, Alg. 11.4, "
                    "eqs. 11.24–11.38; η/N of Thm 11.1 replaced by its exact value)"}
    if use_d:
        out["caveat"] = ("δ_r̄max bounds the nominal mean of d; the second moment that d adds through the "
                         "uncertain parameters is not bounded")
    return out


OPTIONS = Map({
    "adaptive": F(Bool("threshold series over the time grid (default, driven by u) or its maximum"), default=True),
    "disturbances": F(Str("bound: add the mean bound δ_r̄max of the bounded d (Thm 11.2); ignore",
                          enum=["bound", "ignore"]), default="bound"),
})

THRESHOLDS = [
    ThresholdMethod("markov-adaptive", "Ding 2008, Sec. 11.2 (Alg. 11.4, Thms 11.1–11.5)",
                    "adaptive threshold J_th(k) = ((δ²_r̄ + E‖e_J(k)‖²)/α)^½ for stochastically uncertain plants "
                    "(Markov bound, exact second moments driven by the known input)", OPTIONS, markov_adaptive),
]

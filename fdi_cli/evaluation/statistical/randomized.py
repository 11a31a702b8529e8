"""Randomized (probabilistic-robustness) thresholds from sampled uncertainty (Ding 2008, Sec. 11.3,
Algs 11.5–11.6, eqs. 11.63–11.84).

* :func:`sample_size` — Hoeffding/Chernoff bound N ≥ ln(2/δ)/(2ε²) (11.77) for P(|ρ̂ − ρ| ≤ ε) ≥ 1 − δ; the book's
  example evaluates it with log₁₀ (10 000 instead of 23 026 for ε = 0.01, δ = 0.02): ``log_base=10`` reproduces
  that, the default is the correct natural logarithm; ``one_sided`` gives ln(1/δ)/(2ε²).
* :func:`far_estimate` — Alg 11.5: FAR_e = 1 − (1/N) #{θ^i ≤ θ} with its (ε, δ) claim.
* :func:`threshold_from_samples` — Alg 11.6: the ⌈N(1 − FAR_a + ε)⌉-th order statistic (``eps_margin`` on, default;
  off reproduces the book's Table 11.2).

Pipeline method ``randomized``: Δ sampled uniformly from the declared uncertainty (norm-bounded: scalar
uniform on [−b, b] or uniform in the spectral-norm ball by rejection; polytopic: uniform on the simplex),
per sample the exact gains γ_u(Δ) = ‖R_u(Δ)‖∞ and γ_g(Δ) = ‖R_g(Δ)‖∞ (all samples at once by the vectorised
Hamiltonian iteration of :func:`fdi_cli.numerics.hinf_batch.hinf_norms`; or peak gains) of the perturbed internal
form; the threshold generator is J_th(t) = q_u ‖u‖(t) + Σ_g q_g δ_g with the (1 − FAR/k) sample quantiles
(union bound over the k gains), scaled for the evaluation function like the norm thresholds. The claim is
P_Δ(J_fault-free ≤ J_th for all t) ≥ 1 − FAR − k ε, with confidence 1 − δ.
"""

from __future__ import annotations

import math

import numpy as np

from fdi_cli.errors import NumericsError
from fdi_cli.evaluation.registry import ThresholdMethod
from fdi_cli.numerics.hinf_batch import hinf_norms
from fdi_cli.spec.schema import F, Map, Num, Str


def sample_size(eps: float, delta: float, log_base: float | str = "e", one_sided: bool = False) -> int:
    """(11.77): N ≥ log(2/δ)/(2ε²) (natural log unless ``log_base=10``, the book's evaluation)."""
    arg = (1.0 if one_sided else 2.0) / delta
    lg = math.log(arg) if log_base in ("e", math.e) else math.log(arg, float(log_base))
    return int(math.ceil(lg / (2 * eps ** 2) - 1e-9))


def hoeffding_eps(N: int, delta: float) -> float:
    """The accuracy ε that N samples give at confidence 1 − δ (inverse of (11.77))."""
    return math.sqrt(math.log(2.0 / delta) / (2 * N))


def far_estimate(theta: np.ndarray, threshold_theta: float, delta: float) -> dict:
    """Alg 11.5 (11.79–11.82): ρ̂ = #{θ^i ≤ θ}/N, FAR_e = 1 − ρ̂, P(|FAR_e − FAR| ≤ ε) ≥ 1 − δ."""
    theta = np.asarray(theta, float)
    N = theta.size
    rho = float((theta <= threshold_theta).mean())
    return {"far": 1 - rho, "samples": N, "eps": hoeffding_eps(N, delta), "confidence": 1 - delta}


def threshold_from_samples(theta: np.ndarray, far: float, eps: float, eps_margin: bool = True) -> dict:
    """Alg 11.6 (11.83–11.84): θ^k with k the smallest ρ̂^k ≥ 1 − FAR_a (+ ε with the margin)."""
    x = np.sort(np.asarray(theta, float))
    N = x.size
    target = 1 - far + (eps if eps_margin else 0.0)
    j = int(math.ceil(N * target - 1e-9))
    if j > N:
        raise NumericsError(f"randomized threshold: 1 − FAR + ε = {target:.4g} > 1; raise the FAR or lower ε")
    return {"theta": float(x[max(j, 1) - 1]), "order_statistic": j, "samples": N}


# ---- sampling the declared uncertainty ----------------------------------------------------------------------

def sample_uncertainty(unc: dict, S: int, rng: np.random.Generator) -> list:
    """S samples: Δ matrices (norm-bounded, σ̄(Δ) ≤ bound, uniform) or simplex weights (polytopic)."""
    if unc["kind"] == "norm_bounded":
        q = np.asarray(unc["E"]).reshape(np.asarray(unc["E"]).shape[0], -1).shape[1]
        ref = next(np.asarray(unc[k]) for k in ("G", "H", "J") if unc.get(k) is not None)
        p = ref.shape[0]
        b = float(unc["bound"])
        if q * p == 1:
            return list(rng.uniform(-b, b, (S, 1, 1)))
        out = []
        r = b * math.sqrt(min(p, q))
        while len(out) < S:  # uniform in the Frobenius ball of radius b√min(p,q), accept σ̄ ≤ b
            X = rng.standard_normal((S, q, p))
            X /= np.linalg.norm(X, axis=(1, 2), keepdims=True)
            X *= r * rng.uniform(0, 1, (S, 1, 1)) ** (1.0 / (q * p))
            ok = np.linalg.norm(X, 2, axis=(1, 2)) <= b
            out.extend(list(X[ok]))
        return out[:S]
    if unc["kind"] == "polytopic":
        return list(rng.dirichlet(np.ones(len(unc["vertices"])), S))
    raise NumericsError(f"randomized threshold: uncertainty kind {unc['kind']!r} is not sampled (norm_bounded, polytopic)")


def _perturbed_forms(ctx, unc, samples):
    """Internal-form systems [u, d] → r for every sample."""
    from dataclasses import replace

    from fdi_cli.model.internal import internal_form

    plant, gen = ctx.plant, ctx.generator
    out = []
    if unc["kind"] == "norm_bounded":
        from fdi_cli.evaluation.norm.lft import reduce_lft, uncertainty_lft

        lft = reduce_lft(uncertainty_lft(plant, gen, unc, "ud"))  # drop modes cancelled in every channel
        b = float(unc["bound"])
        for D in samples:
            out.append(lft.with_delta(np.asarray(D) / b))
        return out
    verts = unc["vertices"]
    for beta in samples:
        kw = {}
        for key in ("A", "B", "C", "D", "Ed", "Fd"):
            ref = getattr(plant, key)
            kw[key] = sum(bi * (np.asarray(v[key], float).reshape(ref.shape) if v.get(key) is not None else ref)
                          for bi, v in zip(beta, verts))
        f = internal_form(replace(plant, **kw), gen)
        idx = list(range(f.slices["u"].start, f.slices["u"].stop)) + list(range(f.slices["d"].start, f.slices["d"].stop))
        out.append(f.system.columns(idx))
    return out


def _randomized(ctx) -> dict:
    from fdi_cli.evaluation.norm.threshold_generator import _uncertainty, u_measures

    opts = ctx.options
    unc = _uncertainty(ctx)
    if unc is None:
        raise NumericsError("randomized threshold: no uncertainty is declared (uncertainty.norm_bounded or polytopic)")
    far = ctx.far if ctx.far is not None else 0.05
    eps, delta = float(opts.get("eps") or 0.01), float(opts.get("delta") or 0.02)
    N = int(opts.get("samples") or sample_size(eps, delta, opts.get("log_base") or "e"))
    rng = np.random.default_rng([ctx.seed, 11])
    samples = sample_uncertainty(unc, N, rng)
    systems = _perturbed_forms(ctx, unc, samples)
    if ctx.function not in ("rms", "average", "peak"):
        raise NumericsError("randomized threshold: evaluation function must be rms, average or peak")
    plant = ctx.plant
    ku = plant.ku
    groups = list(plant.disturbances)
    sl = [list(range(0, ku))] + [[ku + c for c in g.cols] for g in groups]
    A = np.stack([s.A for s in systems])
    k = len([c for c in sl if c])
    qs, parts = [], []
    from fdi_cli.evaluation.norm.nominal import peak_gain_bound

    for i, cols in enumerate(sl):
        if not cols:
            qs.append(0.0)
            continue
        if ctx.function in ("rms", "average") and (i == 0 or groups[i - 1].bound_kind == "l2"):
            gam = hinf_norms(A, np.stack([s.B[:, cols] for s in systems]), np.stack([s.C for s in systems]),
                             np.stack([s.D[:, cols] for s in systems]), discrete=systems[0].discrete)
            kind = "l2"
        else:
            gam = np.array([peak_gain_bound(s.columns(cols)) if s.is_stable() else np.inf for s in systems])
            kind = "peak"
        q = threshold_from_samples(gam, far / k, eps, (opts.get("eps_margin") or "on") == "on")["theta"]
        if not np.isfinite(q):
            raise NumericsError("randomized threshold: more than the admissible fraction of samples is unstable")
        qs.append(q)
        parts.append({"channel": "u" if i == 0 else groups[i - 1].name, "kind": kind, "quantile": q,
                      "gain_median": float(np.median(gam[np.isfinite(gam)])), "gain_max": float(gam.max())})
    T = ctx.window_measure
    const = 0.0
    for q, g in zip(qs[1:], groups):
        const += q * g.bound / (math.sqrt(T) if (ctx.function != "peak" and g.bound_kind == "l2") else 1.0)
    Nt = ctx.t.size if ctx.t is not None else 1
    series = np.full(Nt, const)
    if ku and ctx.plant_input is not None:
        dt = 1.0 if plant.discrete else float(plant.ts)
        um = u_measures(ctx.plant_input, ctx.nw, dt, "growing")
        series = series + qs[0] * (um["l2"] / math.sqrt(T) if ctx.function != "peak" else um["peak"])
    return {"value": series, "samples": N, "eps": eps, "delta": delta, "confidence": 1 - delta,
            "sample_size_rule": f"N ≥ ln(2/δ)/(2ε²) = {sample_size(eps, delta)}", "parts": parts,
            "far_target": far,
            "claim": f"with confidence {1 - delta:g}: P_Δ(fault-free J exceeds J_th) ≤ {far:g} + {k}·{eps:g}",
            "bound": "sample quantiles of the per-Δ exact gains (union bound over the channels)",
            "basis": f"randomized threshold (Ding 2008, Sec. 11.3, Algs 11.5/11.6): (1 − FAR/{k} + ε) sample quantiles "
                     f"of the gains over {N} uncertainty samples, N from the Hoeffding bound (11.77) with natural log"}


THRESHOLDS = [
    ThresholdMethod("randomized", "Ding 2008, Sec. 11.3, Algs 11.5–11.6",
                    "sample quantiles of per-Δ gains over N ≥ ln(2/δ)/(2ε²) uncertainty samples, threshold generator "
                    "in ‖u‖ with the (ε, δ) claim reported",
                    Map({"eps": F(Num("accuracy ε", exclusive_minimum=0.0, maximum=0.5), default=0.01),
                         "delta": F(Num("1 − confidence", exclusive_minimum=0.0, maximum=0.5), default=0.02),
                         "samples": F(Num("override N", integer=True, minimum=10)),
                         "log_base": F(Str("e (correct) or 10 (the book's Sec. 11.3.5 evaluation)", enum=["e", "10"]),
                                       default="e"),
                         "eps_margin": F(Str("add ε to the quantile level (11.84)", enum=["on", "off"]), default="on")}),
                    _randomized, far_per=("run",)),
]

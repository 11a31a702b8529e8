"""Thresholds (Ding 2008, Ch. 9): the nominal norm-based threshold and the simulation threshold.

Norm-based, for bounded unknown inputs (Sec. 9.4–9.6, eqs. 9.31–9.33): with the d → r transfer
split by disturbance group g (bound δ_g) the fault-free evaluation is bounded by Σ_g γ_g δ_g, where

* RMS/average evaluation, L2-bounded d:  γ = ‖R_d‖∞ / √W  (W = window in s, or samples if discrete)
* peak evaluation, L2-bounded d:         γ = ‖R_d‖_g (generalised H2 norm, peak-to-energy gain)
* any evaluation, peak-bounded d:        γ = ∫ σ_max(h(τ)) dτ + σ_max(D) ≥ peak-to-peak gain

(the average never exceeds the RMS, and the RMS never exceeds the peak). The simulation threshold
is the empirical (1 − α) quantile of the per-run maximum of J over fault-free runs, with an
order-statistic confidence interval for the FAR it implies.
"""

from __future__ import annotations

import math

import numpy as np

from fdi_cli.errors import NumericsError, SpecError
from fdi_cli.evaluation.registry import ThresholdMethod
from fdi_cli.numerics.statespace import SS
from fdi_cli.spec.schema import F, Map, Str


def peak_gain_bound(sys: SS, rtol: float = 1e-4) -> float:
    """Upper bound of the peak-to-peak (L∞ → L∞, Euclidean) gain: ∫ ‖h(τ)‖₂ dτ + ‖D‖₂.

    The impulse response is integrated on a grid of the slowest pole's time scale until the
    tail bound is below ``rtol`` of the integral (Ding 2008, Lemma 9.2 states the LMI version).
    """
    from fdi_cli.numerics.norms import stable_part

    sys = stable_part(sys, "peak-to-peak gain")  # cancelled unstable plant modes are removed
    Dn = float(np.linalg.norm(sys.D, 2)) if sys.D.size else 0.0
    if sys.n == 0 or not np.any(sys.C) or not np.any(sys.B):
        return Dn
    lam = sys.poles()
    if sys.discrete:
        rho = float(np.max(np.abs(lam)))
        Ad, Bd = sys.A, sys.B
        nsteps = int(min(2e6, max(50, math.ceil(np.log(rtol * 1e-3) / np.log(max(rho, 1e-16))) + 10)))
        step = 1.0
    else:
        from scipy.linalg import expm

        decay = float(-np.max(lam.real))
        fastest = float(np.max(np.abs(lam)))
        horizon = -np.log(rtol * 1e-3) / decay
        step = min(1.0 / fastest, horizon / 200) / 4
        nsteps = int(min(2e6, math.ceil(horizon / step)))
        Ad, Bd = expm(sys.A * step), sys.B
    total, x = 0.0, Bd.copy()
    vals = np.empty(nsteps)
    for k in range(nsteps):
        vals[k] = np.linalg.norm(sys.C @ x, 2)
        x = Ad @ x
    if sys.discrete:
        # h(0) = D, h(k) = C A^{k-1} B for k >= 1
        total = Dn + float(vals.sum())
    else:
        total = Dn + float(np.trapezoid(vals, dx=step)) if hasattr(np, "trapezoid") else Dn + float(np.trapz(vals, dx=step))
    return total


def group_gain(sys_d: SS, function: str, bound_kind: str, window_measure: float, ts: float | None = None) -> float:
    """γ_g of one disturbance group's d → r transfer for the evaluation function.

    RMS/average evaluations of a continuous transfer sum the *sampled* residual, Σ ‖r(t_k)‖² ts, with
    inputs held between samples; sampling folds high-frequency energy back, so that sum is bounded by
    the H∞ norm of the ZOH-discretised transfer, which can exceed the continuous one (by 3 % on the DC
    motor's measurement channel). The larger of the two is used, so the bound holds for the sampled
    evaluation and for the continuous one alike.
    """
    from fdi_cli.numerics.norms import generalised_h2_norm, hinf_norm

    if bound_kind == "peak":
        return peak_gain_bound(sys_d)
    if function in ("rms", "average"):
        gamma = hinf_norm(sys_d)
        if not sys_d.discrete and ts:  # a continuous transfer evaluated on samples (docstring)
            from fdi_cli.numerics.norms import stable_part

            gamma = max(gamma, hinf_norm(stable_part(sys_d, "sampled H∞ norm").c2d(ts)))
        return gamma / math.sqrt(window_measure)
    if not sys_d.discrete and np.linalg.norm(sys_d.D) > 1e-12 * max(1.0, np.linalg.norm(sys_d.C)):
        raise NumericsError("peak evaluation with an L2-bounded disturbance that reaches r through a "
                            "feedthrough: the peak is unbounded; use evaluation.function: rms")
    return generalised_h2_norm(SS(sys_d.A, sys_d.B, sys_d.C, np.zeros_like(sys_d.D), sys_d.ts)
                               if not sys_d.discrete else sys_d)


def norm_threshold(form, plant, function: str, window_measure: float) -> dict:
    """Σ_g γ_g δ_g over the disturbance groups, with the parts reported."""
    parts = []
    total = 0.0
    d0 = form.slices["d"].start
    for g in plant.disturbances:
        cols = [d0 + c for c in g.cols]
        sys_g = form.system.columns(cols)
        if g.bound is None:
            raise NumericsError(f"disturbance {g.name} has no bound: a norm-based threshold needs one "
                                "(disturbances[].bound) or use threshold method: simulation")
        gamma = group_gain(sys_g, function, g.bound_kind, window_measure, plant.ts)
        parts.append({"disturbance": g.name, "bound_kind": g.bound_kind, "bound": g.bound, "gain": gamma,
                      "contribution": gamma * g.bound})
        total += gamma * g.bound
    return {"value": total, "parts": parts}


def quantile_threshold(run_max: np.ndarray, far: float) -> dict:
    """Empirical threshold from per-run maxima of fault-free evaluations.

    J_th is the ⌈(1−α)(N+1)⌉-th order statistic, so P(run max > J_th) ≤ α for exchangeable runs
    (conformal guarantee). The 99 % Clopper–Pearson-free interval for the run FAR at that threshold
    comes from the Beta distribution of the order statistic's coverage.
    """
    from fdi_cli.numerics.tail_probabilities import beta_quantiles

    x = np.sort(np.asarray(run_max, dtype=float))
    N = x.size
    k = int(math.ceil((1 - far) * (N + 1)))
    if k > N:
        raise NumericsError(f"{N} fault-free runs are too few for FAR {far}: need at least "
                            f"{int(math.ceil(1 / far)) - 1}; raise evaluation.threshold.runs")
    value = float(x[k - 1])
    # coverage of the k-th order statistic ~ Beta(k, N + 1 - k); FAR = 1 - coverage
    lo_cov, hi_cov = beta_quantiles([0.005, 0.995], k, N + 1 - k)
    return {"value": value, "runs": N, "order_statistic": k,
            "far_interval_99": [float(1 - hi_cov), float(1 - lo_cov)]}


#: a threshold at most this many times the rounding level of the residual (:func:`rounding_level`) is "at
#: rounding level": it separates the fault-free simulation only because that reproduces the model exactly
ROUNDING_LEVEL_FACTOR = 1e3


def rounding_level(generator: SS, w: np.ndarray, ts: float, evaluate_fn, measured: float = 0.0) -> float:
    """The evaluation J that rounding alone can give the residual of ``generator`` ([u; y] → r) on the
    input signals ``w`` (N, ku + m) of one fault-free run: the larger of

    * ε_mach · max_k J(Σ_j |r_j|)(k), r_j the generator's response to input channel j alone: the residual is the
      sum of these terms, and where they cancel exactly (decoupling) rounding of this size is left; the
      per-channel sum makes the scale independent of the channels' units;
    * ``measured``: J of a response that is zero in exact arithmetic, as simulated (the pipeline passes the
      known-input response of r), which shows the rounding of the whole simulation chain.

    Standard floating-point reasoning, not from Ding 2008.
    """
    from fdi_cli.simulate.assembly import discretise
    from fdi_cli.simulate.lti import simulate

    g = discretise(generator, ts)
    w = np.asarray(w, dtype=float)
    k = w.shape[1]
    # the responses to each channel alone as k runs of one recursion, run j driven by channel j only: the same bits
    # as k single-channel simulations (the other products are exact zeros; rows are independent, lti.ROW_ALIGN)
    alone = np.zeros((k,) + w.shape)
    alone[np.arange(k), :, np.arange(k)] = w.T
    Y = simulate(g, alone)
    terms = sum(np.abs(Y[j]) for j in range(k))
    scale = float(np.max(evaluate_fn(np.asarray(terms)[None]))) if w.shape[1] else 0.0
    return max(np.finfo(float).eps * scale, float(measured))


def _norm(ctx) -> dict:
    if ctx.function not in ("rms", "average", "peak"):
        raise NumericsError(f"norm-based threshold for evaluation function {ctx.function!r} is not defined; "
                            "use rms, average or peak (or threshold method chi2 / simulation)")
    if (ctx.options or {}).get("forgetting") is not None:
        raise NumericsError("norm-based threshold with a forgetting-factor evaluation is not defined")
    nt = norm_threshold(ctx.form, ctx.plant, ctx.function, ctx.window_measure)
    out = {"value": nt["value"], "parts": nt["parts"],
           "basis": "worst-case gain of d → r times the disturbance bounds (Ding 2008, Sec. 9.4–9.6); a bound "
                    "on the fault-free evaluation for every disturbance within its bound"}
    if ctx.plant.Qw is not None or ctx.plant.Rv is not None:
        out["warning"] = "noise is declared but a norm-based threshold does not cover it"
    return out


def _simulation(ctx) -> dict:
    """Empirical threshold: the (1 − FAR) order statistic of the per-run maxima of J (``far_per: run``), or of
    every evaluated sample of J pooled over the runs (``far_per: sample``; samples of one run are correlated, so
    no FAR interval is given for that convention)."""
    from fdi_cli.evaluation.far import far_convention

    # enough independent runs that the (1 − α) order statistic is well inside the sample
    runs = int(ctx.options.get("runs") or max(ctx.default_runs, math.ceil(5 / ctx.far)))
    sampled = ctx.options.get("plants") == "sampled"
    if sampled and ctx.fault_free_sampled is None:
        raise SpecError("evaluation.threshold.options.plants", "plants: sampled needs a norm-bounded, polytopic, "
                        "parametric or multimodel uncertainty section and the linear model simulated (white "
                        "parameters, uncertainty.stochastic, are no set of constant plants to sample)")
    if sampled:
        with np.errstate(all="ignore"):  # a sampled plant may be unstable: its runs diverge and count as alarms
            J = ctx.evaluate(ctx.fault_free_sampled(runs, SAMPLED_THRESHOLD_STREAM).r)
        J = np.where(np.isfinite(J).all(axis=1, keepdims=True), J, np.inf)
    else:
        J = ctx.evaluate(ctx.fault_free(runs, 2).r)
    per_sample = ctx.far_per == "sample"
    qt = quantile_threshold(J.ravel() if per_sample else J.max(axis=1), ctx.far)
    if per_sample:
        qt = {"value": qt["value"], "runs": runs, "samples_pooled": qt["runs"], "order_statistic": qt["order_statistic"]}
    where = ("on plants sampled from the declared uncertainty (vertices first; Ding 2008, Sec. 11.3: the FAR over "
             "the uncertainty as a probability)" if sampled else "on the nominal plant")
    what = "every evaluated sample of J pooled" if per_sample else "the per-run maximum of J"
    conv = far_convention(ctx.far, ctx.far_per, J.shape[1])
    conv["far_relation"] = (f"1 − (1 − α)^N over N = {J.shape[1]} samples if they were independent; for comparison "
                            f"only: the threshold is set empirically on {what}, and the samples of J are correlated")
    return {**qt, "far_target": ctx.far, **conv, "plants": "sampled" if sampled else "nominal",
            "basis": f"empirical (1 − FAR) quantile of {what} over fault-free runs independent "
                     f"of the assessment runs, {where}"}


#: random stream of the fault-free runs on sampled plants that set a ``plants: sampled`` simulation threshold
#: (the assessment's sampled runs use another)
SAMPLED_THRESHOLD_STREAM = 12

THRESHOLDS = [
    ThresholdMethod("norm", "Ding 2008, Sec. 9.4–9.6 (nominal plant)",
                    "J_th = Σ_g γ_g δ_g: worst-case gain of each disturbance group times its bound",
                    Map({}), _norm, far_per=()),
    ThresholdMethod("simulation", "empirical (Monte Carlo) threshold",
                    "(1 − FAR) order statistic of fault-free per-run maxima of J, with its 99 % FAR interval",
                    Map({"plants": F(Str("fault-free runs on the nominal plant, or on plants sampled from the declared "
                                         "uncertainty (the FAR then holds over the uncertainty)",
                                         enum=["nominal", "sampled"]), default="nominal")}),
                    _simulation, needs_simulation=True),
]

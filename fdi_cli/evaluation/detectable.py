"""The smallest fault a threshold guarantees to detect (Ding 2008, Sec. 12.1: the set of detectable faults
Ω_DE of Def. 12.6, the detection condition (12.17) and the norm-based FDR of Def. 12.7, eq. 12.13, whose
δ_f,min this is for one fault direction in steady state).

For one additive fault f of size φ and evaluation J, the residual is r = r_f + r_d (+ r_u under uncertainty).
The rms, peak and average evaluations (Ding 2008, Sec. 9.3) are norms of the windowed residual, so
J(r) ≥ J(r_f) − J(r_d + r_u) (triangle inequality), and an alarm J(r) > J_th is guaranteed once

    J(r_f) > J_th + J_d,max,

with J_d,max a bound on the fault-free evaluation:

* norm-based thresholds (``norm``: Σ_g γ_g δ_g of Secs. 9.4–9.6; ``norm-lmi``/``generator``: the same bound over
  the declared uncertainty, Secs. 9.4–9.8): J_d,max is the computed bound before any margin or floor, the
  supremum of the fault-free J over every disturbance within its bound (rms: γ = ‖R_d‖∞/√W for an l2 bound,
  peak: the generalised H2 norm for an l2 bound, any evaluation: the peak-to-peak gain for a peak bound);
  the guarantee then holds for every admissible disturbance;
* statistical thresholds (``simulation``, ``randomized`` and the χ²/GLR ones): J_th itself bounds the fault-free
  J of every run without a false alarm, so J_d,max = J_th and the guarantee holds in those runs (a share
  1 − FAR of them), not for every disturbance.

Constant fault, steady state: r_f → R_f(0)φ, whose rms, peak and average all equal ‖R_f(0)‖₂|φ|, so

    φ_min = (J_th + J_d,max) / ‖R_f(0)‖₂.

Sinusoidal fault φ sin(ωt), steady state, on the sampled residual (the simulation holds the fault over each
sample, so the sampled r_f is the ZOH-discretised R_f^d(e^{jωts})φ sin(ωkts + ψ)): the mean of ‖r_f(k)‖² over
the run is ‖R_f^d(e^{jωts})‖²φ²/2, so some window's rms and some sample's peak reach ‖R_f^d(e^{jωts})‖φ/√2, and

    φ_min,sin(ω) = √2 (J_th + J_d,max) / ‖R_f^d(e^{jωts})‖₂,

reported at the worst frequency (the largest φ_min,sin) of a log-spaced grid from one period per simulated
run to just below the Nyquist frequency. The average evaluation suppresses a sinusoid (no sinusoidal size).

Step fault, transient included: a fault constant from its onset on gives r_f(k) = φ s_f(k), s_f the sampled unit
step response of R_f; the same inequality at the best instant within one run length after the onset gives

    φ_min,step = (J_th + J_d,max) / max_k J(s_f)(k)  ≤  φ_min (J(s_f) tends to ‖R_f(0)‖₂),

the size of a step fault detected at the latest at that instant, for every admissible disturbance (or every run
without a false alarm). A design whose residual only shows the transient of a step (an observer's R_f(0) is small
when its gain is large against a slow plant) detects steps far below φ_min.

Not available: other evaluation functions (trend, chi2), a fault the design does not see, R_f(0) = 0 (a
constant fault vanishes from r in steady state, e.g. absorbed by an integrator), a threshold without one of
the bounds above. The fault transfer is that of the nominal plant.
"""

from __future__ import annotations

import math

import numpy as np

from fdi_cli.numerics.defaults import defaults

#: thresholds whose computed value bounds the fault-free J for every admissible disturbance (and uncertainty)
NORM_BOUND_THRESHOLDS = ("norm", "norm-lmi", "generator")
#: evaluation functions that are norms of the windowed residual and equal ‖r‖ for a constant r
CONSTANT_FUNCTIONS = ("rms", "peak", "average")
#: evaluation functions for which some window (rms) or sample (peak) of a sinusoid reaches its rms value
SINE_FUNCTIONS = ("rms", "peak")
#: frequencies of the grid for the worst frequency of a sinusoidal fault
SINE_GRID_POINTS = 400
#: the grid ends this fraction of the Nyquist frequency below it (a sampled sinusoid at Nyquist alternates sign)
NYQUIST_FRACTION = 0.99
#: samples of the unit step response without a simulation section (with one: the run length)
STEP_HORIZON_SAMPLES = 1000


def fault_free_bound(threshold: dict) -> tuple[float, str] | None:
    """(J_d,max, what it bounds) for an applied threshold dict of the pipeline, or None."""
    if threshold["method"] in NORM_BOUND_THRESHOLDS:
        return float(threshold["computed"]), "every disturbance within its bound" + (
            " and every admissible uncertainty" if threshold["method"] != "norm" and
            (threshold.get("uncertainty") or "nominal plant") != "nominal plant" else " (nominal plant)")
    return float(threshold["value"]), "the runs without a false alarm (J_d,max = J_th)"


def rule_text(function: str, J_th: float, bound: tuple[float, str] | None) -> str:
    if bound is None:
        return "not available: the threshold bounds no fault-free evaluation"
    J_d, what = bound
    sine = ("; sinusoidal: √2 (J_th + J_d,max) / ‖R_f(e^(jω ts))‖₂ at the worst frequency"
            if function in SINE_FUNCTIONS else "")
    return (f"triangle inequality on the {function} evaluation (Ding 2008, Sec. 12.1, (12.17)): constant, in steady "
            f"state: (J_th + J_d,max) / ‖R_f(0)‖₂; step, at its best instant: (J_th + J_d,max) / max_k J(unit step "
            f"response)(k){sine}; J_th = {J_th:.4g}, J_d,max = {J_d:.4g} over {what}")


def smallest_detectable(plant, form, function: str, J_th: float, bound: tuple[float, str] | None,
                        duration: float | None, sensitive: dict, evaluate_fn) -> dict:
    """{fault: {constant, step: {magnitude, after [s]}, sinusoidal: {magnitude, frequency [Hz]} | None, rule,
    reason?}} for every additive fault of ``plant`` with the generator's internal ``form`` (the formulas in the
    module docstring); ``evaluate_fn`` maps r (runs, N, n_r) to J (runs, N)."""
    from fdi_cli.model.plant import zoh
    from fdi_cli.numerics.norms import stable_part
    from fdi_cli.numerics.statespace import SS
    from fdi_cli.simulate.lti import simulate

    rule = rule_text(function, J_th, bound)
    out = {}
    for f in plant.additive_faults:
        entry = {"constant": None, "step": None, "sinusoidal": None, "rule": rule}
        out[f.name] = entry
        if bound is None:
            continue
        if function not in CONSTANT_FUNCTIONS:
            entry["reason"] = f"the {function} evaluation is not a norm of the residual"
            continue
        if not sensitive.get(f.name, True):
            entry["reason"] = "the design does not see this fault"
            continue
        total = J_th + bound[0]
        Rf = stable_part(form.fault(plant, f.name), "fault transfer")
        ts = plant.ts
        if not Rf.discrete:
            Ad, Bd = zoh(Rf.A, Rf.B, ts)
            Rf = SS(Ad, Bd, Rf.C, Rf.D, ts)
        nyquist = math.pi / ts
        low = 2 * math.pi / duration if duration else nyquist * 1e-4
        omega = np.geomspace(min(low, NYQUIST_FRACTION * nyquist), NYQUIST_FRACTION * nyquist, SINE_GRID_POINTS)
        gains = np.linalg.norm(Rf.at_frequencies(omega)[:, :, 0], axis=1)
        dc = float(np.linalg.norm(Rf.freqresp(np.array([1.0 + 0j]))[0]))
        if not np.isfinite(dc) or dc <= defaults["zero_gain_rtol"] * float(gains.max(initial=0.0)):
            entry["reason"] = "R_f(0) = 0: a constant fault vanishes from the residual in steady state"
        else:
            entry["constant"] = total / dc
        horizon = int(round((duration or ts * STEP_HORIZON_SAMPLES) / ts))
        J_step = evaluate_fn(simulate(Rf, np.ones((horizon, 1))))[0]
        k = int(np.argmax(J_step))
        if J_step[k] > 0:
            entry["step"] = {"magnitude": total / float(J_step[k]), "after": k * ts}
        if function in SINE_FUNCTIONS:
            i = int(np.argmin(gains))
            if gains[i] > defaults["zero_gain_rtol"] * float(gains.max(initial=0.0)):
                entry["sinusoidal"] = {"magnitude": math.sqrt(2.0) * total / float(gains[i]),
                                       "frequency": float(omega[i] / (2 * math.pi))}
    return out

"""The one false-alarm-rate convention of ``evaluation.threshold.far``.

``far`` is the probability that a fault-free run of the spec's simulation duration raises at least one alarm
(``far_per: run``, the default); ``far_per: sample`` asks for the probability that one evaluated sample alarms
(the test level α of Ding 2008, Secs. 10.2–10.4). Over the N evaluated samples of a run the two are related by

* ``independent``: p_run = 1 − (1 − α)^N, i.e. α = 1 − (1 − p_run)^{1/N}. Exact for independent samples. For the
  windowed quadratic statistics of the χ² family (J_k = zᵀ K_k z, K_k ⪰ 0, z the zero-mean Gaussian noise
  sequence) the events {J_k ≤ J_th} are symmetric convex sets in z, so by the Gaussian correlation inequality
  (Royen 2014) P(no alarm in the run) ≥ (1 − α)^N: the relation is *conservative* (measured per-run FAR ≤
  target), and the more the window correlates neighbouring samples the lower the measured per-run FAR. With a
  bounded disturbance shifting the mean, the per-sample threshold is itself a bound and the claim is
  approximate. We use this relation, not a calibration by simulation, because it keeps the χ² thresholds
  analytic and never optimistic; an exact per-run FAR under correlation is what ``method: simulation`` gives.
* ``union``: α = p_run / N (Bonferroni), valid under any dependence; for thresholds that are themselves
  bounds (Markov's inequality), so that the per-run claim stays a guarantee.

Standard probability, not from Ding 2008 (the book states its tests per sample).
"""

from __future__ import annotations

import math

#: the conventions of ``evaluation.threshold.far_per``
FAR_PER = ("run", "sample")


def per_sample_level(far: float, far_per: str, samples: int, relation: str = "independent") -> float:
    """The per-sample test level α that a FAR target ``far`` (per ``far_per``) gives over ``samples`` samples.

    Parameters
    ----------
    far : float
        Target false-alarm rate, 0 < far < 1.
    far_per : {"run", "sample"}
        Convention of ``far`` (see the module docstring).
    samples : int
        Evaluated samples N of one run.
    relation : {"independent", "union"}
        α = 1 − (1 − far)^{1/N} or far / N for ``far_per`` run.

    Returns
    -------
    float
        α; ``far`` itself for ``far_per`` sample.
    """
    if far_per == "sample":
        return float(far)
    n = max(int(samples), 1)
    if relation == "union":
        return float(far) / n
    return -math.expm1(math.log1p(-float(far)) / n)


def per_run_rate(alpha: float, samples: int, relation: str = "independent") -> float:
    """The per-run FAR that a per-sample level α gives over ``samples`` samples: 1 − (1 − α)^N (independent
    samples; an upper value for the χ² family, see the module docstring) or min(1, N α) (union bound)."""
    n = max(int(samples), 1)
    if relation == "union":
        return min(1.0, n * float(alpha))
    return -math.expm1(n * math.log1p(-float(alpha)))


def far_convention(far: float, far_per: str, samples: int, relation: str = "independent") -> dict:
    """The threshold's FAR targets in both conventions, for ``result.json`` (``threshold``) and the report.

    Returns
    -------
    dict
        ``far_per``, ``far_per_run_target``, ``far_per_sample_target`` (α), ``far_samples`` (N) and
        ``far_relation`` (the rule connecting them, in words).
    """
    alpha = per_sample_level(far, far_per, samples, relation)
    run = float(far) if far_per == "run" else per_run_rate(alpha, samples, relation)
    rule = {"independent": f"1 − (1 − α)^N over N = {samples} samples (exact for independent samples, "
                           "conservative for the correlated windowed χ² statistics)",
            "union": f"union bound p_run ≤ N α over N = {samples} samples"}[relation]
    return {"far_per": far_per, "far_per_run_target": run, "far_per_sample_target": alpha,
            "far_samples": int(samples), "far_relation": rule}

"""A-posteriori checks of the LMI threshold gains (Ding 2008, Ch. 9): a certified gain must not be below the exact
gain (H∞, generalised H2 or peak-to-peak, Sec. 9.1) of the nominal residual dynamics and of the dynamics at sampled
admissible constant Δ (‖Δ‖ = 1). A violation means the solver returned a wrong certificate (NumericsError).
The exact gains at sampled Δ also give the output scaling of the SDPs (:func:`sampled_exact_max`).
"""

from __future__ import annotations

import math

import numpy as np

from fdi_cli.errors import NumericsError
from fdi_cli.evaluation.norm.lft import LFT
from fdi_cli.numerics.statespace import SS


def exact_gain(sys: SS, kind: str) -> float:
    """The exact gain of ``kind`` ("l2": H∞ norm, "genh2": generalised H2 norm of the strictly proper part, "peak":
    the peak-to-peak gain divided by √(inputs), a lower bound of the Euclidean peak gain) of a stable system."""
    from fdi_cli.numerics.norms import generalised_h2_norm, hinf_norm, peak_to_peak_details

    if kind == "l2":
        return hinf_norm(sys)
    if kind == "genh2":
        if sys.discrete:  # the strictly proper part: the feedthrough is bounded by (9.57) separately
            return generalised_h2_dt_strict(sys)
        return generalised_h2_norm(SS(sys.A, sys.B, sys.C, np.zeros_like(sys.D), sys.ts))
    # Euclidean peak gain ≥ max row ℓ1 gain / sqrt(#inputs)... use the component-wise lower bound
    d = peak_to_peak_details(sys)
    return d["value"] / math.sqrt(max(sys.n_inputs, 1))


def generalised_h2_dt_strict(sys):
    """Discrete peak-of-(C x) over energy of w: sqrt(λmax(C W Cᵀ)), W the gramian of (A, B)."""
    W = sys.domain.lyapunov(sys.A, sys.B @ sys.B.T)[0]
    M = sys.C @ W @ sys.C.T
    return math.sqrt(max(float(np.linalg.eigvalsh((M + M.T) / 2).max()), 0.0))


def sample_deltas(lft: LFT, samples: int = 6, seed: int = 0) -> list[np.ndarray]:
    """Admissible constant Δ (q × p): zero, then ``samples`` random directions with ‖Δ‖ = 1 (±1 when scalar)."""
    rng = np.random.default_rng(seed)
    deltas = [np.zeros((lft.q, lft.p))]
    if lft.q and lft.p:
        if lft.q == 1 and lft.p == 1:
            return [np.zeros((1, 1)), np.ones((1, 1)), -np.ones((1, 1))]
        for _ in range(samples):
            D = rng.standard_normal((lft.q, lft.p))
            deltas.append(D / np.linalg.norm(D, 2))
    return deltas


def sampled_exact_max(lft: LFT, kind: str) -> float:
    """max of the exact gains at sampled admissible constant Δ (stable ones only): a lower bound of γ,
    used to scale the SDP. 0 when none can be computed."""
    from fdi_cli.numerics.norms import stable_part

    best = 0.0
    for D in sample_deltas(lft):
        try:
            sys = lft.with_delta(D)
            if not sys.is_stable():
                sys = stable_part(sys)
            best = max(best, float(exact_gain(sys, kind)))
        except (NumericsError, np.linalg.LinAlgError, ValueError):
            continue
    return best


def check_sampled(lft: LFT, gamma: float, kind: str, samples: int = 6, seed: int = 0):
    """Re-verify an LMI gain: it must be ≥ the exact gain of the nominal system and of sampled constant Δ
    (‖Δ‖ = 1, random and sign directions). A violation means the solver returned a wrong certificate."""
    from fdi_cli.numerics.norms import stable_part

    for D in sample_deltas(lft, samples, seed):
        sys = lft.with_delta(D)
        if not sys.is_stable():
            try:
                sys = stable_part(sys)
            except NumericsError:
                raise NumericsError(f"LMI {kind} gain certificate contradicted: the system is unstable at a sampled "
                                    "admissible Δ") from None
        try:
            ex = exact_gain(sys, kind)
        except NumericsError:
            continue
        if ex > gamma * (1 + 1e-5) + 1e-12:
            raise NumericsError(f"LMI {kind} gain γ = {gamma:.6g} is below the exact gain {ex:.6g} at a sampled "
                                "admissible Δ: the solver's certificate did not verify")


def check_vertices(vertices, gamma, kind):
    """Re-verify a polytopic gain against the exact gain at every vertex (NumericsError when below one)."""
    for i, v in enumerate(vertices):
        ex = exact_gain(v, kind)
        if ex > gamma * (1 + 1e-5) + 1e-12:
            raise NumericsError(f"polytopic LMI {kind} gain γ = {gamma:.6g} is below the exact gain {ex:.6g} at "
                                f"vertex {i + 1}: the certificate did not verify")


__all__ = ["check_sampled", "check_vertices", "exact_gain", "generalised_h2_dt_strict", "sample_deltas",
           "sampled_exact_max"]

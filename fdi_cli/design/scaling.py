"""Residual scaling: the designed generator's output r multiplied by one factor so that its fault gains are O(1).

A residual generator is defined up to a regular output transformation (Ding 2008, Sec. 5.5 and 6.2: any
r → V r with V regular is again a residual generator of the same family); the design methods fix it by their own
normalisations, which can leave gains of 1e-17 in the plant's units. This module multiplies r by one positive
factor per *independently evaluated residual* before the threshold is computed, so that the exported generator,
the reported gains and the threshold are all those of the scaled residual (``design.scaling`` in the spec,
``-o scaling=none`` on the command line to keep the design's own normalisation).

Why the verdicts cannot change: every evaluation function is homogeneous in r (rms, peak, average, trend of
degree 1; chi2 of degree 2, or 0 with the weight Σ_r⁻¹), and every threshold method is computed from the scaled
generator, so J and J_th scale alike. The factor is a power of two, which makes the scaling exact in floating
point: the simulated residuals, their evaluation, the numerical floor and the rounding level are multiplied by
it bit for bit, so alarms, FAR, FDR, delays and verdicts are identical with and without scaling. One factor
serves the whole residual vector (every row and every group of a bank): the detection evaluation takes the norm
over all rows, and a factor per row or group would change that norm.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from fdi_cli.errors import NumericsError
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.statespace import SS

#: ``design.scaling`` values: the default scales by the smallest fault gain, ``none`` keeps the design's output
SCALINGS = ("fault-gain", "none")
SCALING_DEFAULT = "fault-gain"

#: the rule of ``fault-gain``, in words (result.json ``scaling.rule`` and the report)
RULE = ("r is multiplied by one factor s = 2^k, k = round(−log₂ g), so that g, the smallest gain of r to an "
        "additive fault it is sensitive to (relative transfer > {sens:g}), becomes s·g ∈ [2^−½, 2^½); a fault's "
        "gain is its DC gain ‖R_f(0)‖₂ where that exceeds {sens:g} × ‖R_f‖∞, else its peak gain ‖R_f‖∞; a "
        "residual sensitive to no additive fault takes for g its largest gain from the measured signals, "
        "‖[R_u R_y]‖∞ of the generator. One factor for the whole residual vector (all rows and groups: the "
        "detection evaluation is a norm over all of them); a power of two, so that scaling is exact in floating "
        "point and J, the threshold and every alarm scale with it bit for bit")


def dc_gain(sys: SS) -> float | None:
    """‖G(0)‖₂ (continuous) or ‖G(1)‖₂ (discrete); None for a pole at DC.

    Parameters
    ----------
    sys : SS

    Returns
    -------
    float or None
    """
    try:
        pt = np.array([1.0 + 0j]) if sys.discrete else np.array([0j])
        return float(np.linalg.norm(sys.freqresp(pt)[0], 2))
    except np.linalg.LinAlgError:
        return None


def scale_generator(generator, factor: float):
    """The generator with r → factor · r (C and D multiplied; states, poles and inputs unchanged).

    Parameters
    ----------
    generator : ResidualGenerator
    factor : float
        Positive.

    Returns
    -------
    ResidualGenerator
    """
    s = generator.system
    return replace(generator, system=SS(s.A, s.B, factor * s.C, factor * s.D, s.ts))


def _fault_gain(Rf: SS) -> tuple[float, str, float]:
    """(gain, "dc_gain" | "hinf", ‖R_f‖∞) of one stable fault column by the rule of :data:`RULE`."""
    from fdi_cli.numerics.norms import hinf_norm

    peak = hinf_norm(Rf, zero_test=False)  # sensitive by the relative transfer: no zero shortcut
    dc = dc_gain(Rf)
    if dc is not None and dc > defaults["sensitivity_rtol"] * peak:
        return dc, "dc_gain", peak
    return peak, "hinf", peak


def _reference(plant, generator, peaks: dict) -> dict | None:
    """The smallest sensitive fault gain of a stable generator: {fault, kind, gain}; None without additive faults
    the residual is sensitive to. ``peaks`` receives ‖R_f‖∞ of every sensitive fault (computed for the rule)."""
    from fdi_cli.model.internal import internal_form, relative_transfer
    from fdi_cli.numerics.norms import stable_part

    form = internal_form(plant, generator.system, generator.state_map)
    best = None
    for f in plant.additive_faults:
        if relative_transfer(plant, generator.system, "f", [f.column]) <= defaults["sensitivity_rtol"]:
            continue
        gain, kind, peaks[f.name] = _fault_gain(stable_part(form.fault(plant, f.name)))
        if gain > 0 and math.isfinite(gain) and (best is None or gain < best["gain"]):
            best = {"fault": f.name, "kind": kind, "gain": gain}
    return best


def _not_scaled(mode: str, reason: str) -> dict:
    return {"mode": mode, "rule": RULE.format(sens=defaults["sensitivity_rtol"]), "factor": 1.0, "exponent": 0,
            "factors": [1.0], "reference": None, "reason": reason}


#: design checks that certify an absolute gain or threshold of the design's own residual: such a design keeps its
#: normalisation, so that the certificate (``fdi export`` ``certificate``, the report) stays true of the export
CERTIFIED = {"certified_gamma_dr": "the design certifies the d → r gain γ of its own residual over the uncertainty "
                                   "(Ding 2008, Ch. 8)",
             "gamma_ref": "the design certifies its distance γ_ref to the reference residual (Ding 2008, Ch. 8)",
             "mean_square_certificate": "the design certifies mean and variance bounds of its own residual over the "
                                        "white parameters (Ding 2008, Sec. 8.5)",
             "threshold_l2": "the integrated design fixes its own threshold for this residual (Ding 2008, Ch. 12)"}


def residual_scaling(plant, generator, mode: str = SCALING_DEFAULT,
                     checks: dict | None = None) -> tuple[object, dict, dict]:
    """Scale a designed residual generator by the rule of :data:`RULE` (``mode`` ``fault-gain``) or not at all.

    Parameters
    ----------
    plant : Plant
        The plant the generator was designed for.
    generator : ResidualGenerator
        The design's generator [u; y] → r.
    mode : {"fault-gain", "none"}
    checks : dict, optional
        The design's verification numbers: a design with a :data:`CERTIFIED` entry is not scaled.

    Returns
    -------
    (ResidualGenerator, dict, dict)
        The scaled generator; the record for result.json: ``mode``, ``rule``, ``factor`` (s), ``exponent``
        (k, s = 2^k), ``factors`` (one per independently evaluated residual: a single entry), ``reference``
        ({fault (null for the measured-signal gain), kind: dc_gain | hinf | generator_hinf, gain_before,
        gain_after} or null) and ``reason`` (why not scaled, else null); and ‖R_f‖∞ of the scaled residual
        for each fault whose norm the rule computed (s times the verified norm before scaling: exact, s being a
        power of two), for the design indices to reuse.

    Raises
    ------
    ValueError
        An unknown ``mode`` (programming error: the spec schema enumerates them).
    """
    if mode not in SCALINGS:
        raise ValueError(f"unknown residual scaling {mode!r}")  # programming error: the schema enumerates them
    if mode == "none":
        return generator, _not_scaled(mode, "design.scaling: none (the design's own normalisation)"), {}
    if generator.estimates:
        return generator, _not_scaled(mode, "the residuals estimate the faults in the faults' own units "
                                            "(Ding 2008, Ch. 14)"), {}
    certified = [why for key, why in CERTIFIED.items() if key in (checks or {})]
    if certified:
        return generator, _not_scaled(mode, certified[0]), {}
    if not generator.system.is_stable():
        return generator, _not_scaled(mode, "the generator is unstable: its gains are undefined"), {}
    peaks = {}
    try:
        ref = _reference(plant, generator, peaks)
        if ref is None:
            from fdi_cli.numerics.norms import hinf_norm

            ref = {"fault": None, "kind": "generator_hinf", "gain": hinf_norm(generator.system)}
    except NumericsError as exc:
        return generator, _not_scaled(mode, f"the gains could not be computed ({exc})"), {}
    g = float(ref.pop("gain"))
    if not (g > 0 and math.isfinite(g)):
        return generator, _not_scaled(mode, "the residual has no nonzero gain"), {}
    k = int(round(-math.log2(g)))
    factor = math.ldexp(1.0, k)
    record = {"mode": mode, "rule": RULE.format(sens=defaults["sensitivity_rtol"]), "factor": factor,
              "exponent": k, "factors": [factor], "reference": {**ref, "gain_before": g, "gain_after": factor * g},
              "reason": None}
    return scale_generator(generator, factor), record, {name: factor * peak for name, peak in peaks.items()}


def describe(scaling: dict | None) -> str | None:
    """One sentence for the report: the factor, what it normalised, or why the residual is not scaled."""
    if not scaling:
        return None
    if scaling["reason"]:
        return f"Residual not scaled: {scaling['reason']}."
    ref = scaling["reference"]
    what = {"dc_gain": f"DC gain to {ref['fault']}", "hinf": f"peak gain ‖R_f‖∞ to {ref['fault']}",
            "generator_hinf": "largest gain from the measured signals (sensitive to no additive fault)"}[ref["kind"]]
    return (f"Residual scaled by 2^{scaling['exponent']} = {scaling['factor']:.3g} so that its smallest fault gain "
            f"({what}) is {ref['gain_after']:.3g} (before scaling {ref['gain_before']:.3g}); every gain, matrix and "
            "threshold shown is of the scaled residual (the design matrices and verification numbers listed are the "
            f"method's own, before scaling). Rule: {scaling['rule']}.")

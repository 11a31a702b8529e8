"""What every Ch. 8 design certifies and reports (Ding 2008, Ch. 8): the independent robust d → r certificate of
the exported generator, the post-filter collapse and the certificate for ``fdi export --json``."""

from __future__ import annotations

import numpy as np

from fdi_cli.design.robust.conditions import _solvers
from fdi_cli.errors import NumericsError
from fdi_cli.numerics.defaults import defaults


def _common_checks(plant, unc, gen, L, V, opts, stop=None, deadline=None) -> tuple[dict, list]:
    """Independent certificate of the d → r gain of the exported generator over the uncertainty (``stop()``: the
    time budget, which ends the splitting of the polytope; ``deadline``: the wall-clock cap of its LMI solves, a cut
    certificate is reported as missing, with the cap named)."""
    from fdi_cli.analysis.robust_generators import generator_hinf_bound

    checks, warnings = {}, []
    cl = np.linalg.eigvals(plant.A - L @ plant.C)
    checks["eig_A_minus_LC"] = [complex(z) for z in np.round(cl, 10)]
    checks["L_norm"] = float(np.linalg.norm(L, 2))
    if plant.kd:
        try:
            cert = generator_hinf_bound(plant, unc, gen, "d", solvers=_solvers(opts), stop=stop, deadline=deadline)
            checks["certified_gamma_dr"] = cert["gamma"]
            checks["certified_gamma_dr_lemma"] = cert["lemma"]
            checks["certified_gamma_dr_margins"] = cert["margins"]
            if "worst_vertex" in cert:
                checks["dr_vertex_gains"] = cert["vertex_gains"]
                checks["dr_worst_vertex"] = cert["worst_vertex"]
        except NumericsError as exc:
            checks["certified_gamma_dr"] = None
            checks["certified_gamma_dr_missing"] = str(exc)
            warnings.append(f"no robust d → r certificate: {exc}")
    kappa = opts.get("L_bound")
    if kappa is not None and checks["L_norm"] > float(kappa) * (1 + 1e-6):
        raise NumericsError(f"norm cap violated after the solve: ‖L‖₂ = {checks['L_norm']:.6g} > L_bound = {kappa}")
    return checks, warnings


def postfilter_collapse(plant, gen, V, Vref) -> tuple[dict, str | None]:
    """Whether the design's post-filter collapsed (Sec. 8.3: min ‖r_ref − r‖ is attained trivially by r → 0 when the
    uncertainty is too large to track r_ref): ‖V‖₂ or the nominal ‖f → r‖∞ of the exported generator below
    defaults["collapse_rtol"] of the reference's. Returns (checks, warning or None); every Ch. 8 design reports it."""
    from fdi_cli.model.internal import internal_form
    from fdi_cli.numerics.norms import hinf_norm

    nv, nr = float(np.linalg.norm(V, 2)), float(np.linalg.norm(Vref, 2))
    checks = {"V_norm": nv, "V_ref_norm": nr}
    why = None
    if nv < defaults["collapse_rtol"] * nr:
        why = f"‖V‖₂ = {nv:.2e} against ‖V_ref‖₂ = {nr:.3g}"
    elif plant.kf:
        try:
            rf = hinf_norm(internal_form(plant, gen).block("f"))
            checks["nominal_fr_hinf"] = rf
            if rf < defaults["collapse_rtol"] * nr * max(float(np.linalg.norm(plant.Ff, 2)), 1e-300) and not np.any(plant.Ef):
                why = f"nominal ‖f → r‖∞ = {rf:.2e}"
        except NumericsError:
            pass
    checks["postfilter_collapse"] = why is not None
    if why is None:
        return checks, None
    return checks, (f"the post-filter collapsed ({why}): r ≈ 0, so the residual is useless although the certificate "
                    "holds; fix V (option V: opt or identity), give a smaller uncertainty or the norm cap L_bound")


#: what the mean-square certificates of the stochastic designs (Ding 2008, Sec. 8.5) cover
WHITE_PARAMETERS = ("zero-mean white random parameters p_i(k) of the declared variances, independent from sample to "
                    "sample (time-varying), x(0) = x̂(0) = 0")


def mean_square_certificate(kind: str, bounds: dict, statement: str, uncertified: tuple = ()) -> dict:
    """The certificate of a stochastic design (Ding 2008, Sec. 8.5) for :func:`certificate`: mean and variance
    bounds of the residual, not an H∞ bound of d → r.

    Parameters
    ----------
    kind : str
        What is bounded (the per-sample bounds of Thms 8.2–8.3, or the accumulated ones of Alg. 8.4).
    bounds : dict
        The certified numbers by name (α1, α2, γ1, γ2, or α, γ) and their factors.
    statement : str
        The inequalities the numbers enter, as the design's notes state them.
    uncertified : tuple of str
        Names in ``bounds`` that the design computed without certifying them.

    Returns
    -------
    dict
        ``kind``, ``bounds`` (name → number), ``statement``, ``uncertified`` (names) and ``covers``.
    """
    return {"kind": kind, "bounds": {k: float(v) for k, v in bounds.items()}, "statement": statement,
            "uncertified": list(uncertified), "covers": WHITE_PARAMETERS}


def certificate(checks: dict, plant) -> dict | None:
    """The robust certificate of a Ch. 8 design for ``fdi export --json``: the certified d → r gain γ of the exported
    generator, the lemma, the uncertainty it covers (constant or time-varying parameters), the loop (open, or closed
    by the declared controller) and the ``kind`` of bound; for a stochastic design (Sec. 8.5) its mean-square bounds
    (``bounds``, ``statement``, ``uncertified``; ``gamma_dr`` null: no H∞ bound). None when the design has none.
    ``gamma_dr_missing``: why γ is null (the failed certificate LMI, or a mean-square design), else null."""
    from fdi_cli.model.loop import controller_of
    from fdi_cli.model.uncertainty import get_uncertainty

    ms = checks.get("mean_square_certificate")
    if "certified_gamma_dr" not in checks and "gamma_ref" not in checks and ms is None:
        return None
    unc = get_uncertainty(plant)
    lemma = str(checks.get("certified_gamma_dr_lemma") or "")
    covers = ("constant uncertain parameters" if "constant" in lemma else
              "time-varying uncertain parameters (common Lyapunov matrix)" if lemma else None)
    kind = ("H∞ bound of the d → r gain over the uncertainty" if checks.get("certified_gamma_dr") is not None else
            "H∞ bound of the distance to the reference residual (γ_ref)")
    missing = (None if checks.get("certified_gamma_dr") is not None else
               "a mean-square design: its bounds are in bounds, no H∞ bound of d → r" if ms is not None else
               checks.get("certified_gamma_dr_missing", "the design certifies no d → r gain"))
    out = {"gamma_dr": checks.get("certified_gamma_dr"), "lemma": lemma or None, "covers": covers,
           "gamma_ref": checks.get("gamma_ref"), "uncertainty": getattr(unc, "kind", None),
           "loop": "closed (declared controller)" if controller_of(plant) is not None else "open",
           "postfilter_collapse": checks.get("postfilter_collapse"), "kind": kind, "gamma_dr_missing": missing}
    if ms is not None:
        out.update(ms)
    return out

"""The status lines every output opens with: the requirement status in words, the design selection's counts and the
warnings that qualify all verdicts of an assessment (console, report, result.json)."""

from __future__ import annotations


def requirement_status(result: dict) -> str:
    """The requirement status of a ``result.json`` in words, as the console and the report show it: "met" only
    when requirements are declared and all are met; "not assessable" with its cause for the items that a diverging
    simulation or an unstable installation on sampled plants makes meaningless; qualified when the threshold is at
    rounding level and when the FAR requirement was checked on the nominal plant only while the sampled plants
    exceed it, or an FDR requirement is missed on the sampled plants."""
    items, declared, threshold = result["requirements"], result["requirements_declared"], result["threshold"]
    failed = [i for i in items if not i["met"] and i.get("assessable", True)]
    unassessable = [i for i in items if i.get("assessable") is False]
    if failed or unassessable:
        def listed(rows):
            return "; ".join(f"{i['what']} {i['required']} (achieved {_short(i.get('achieved_text', i['achieved']))})"
                             for i in rows)

        parts = [f"not met: {listed(failed)}"] if failed else []
        if unassessable:  # the requirements, then why: the items that name the cause carry it as achieved_text
            named = [f"{i['what']} {i['required']}" for i in unassessable if "achieved_text" not in i]
            causes = [i["achieved_text"] for i in unassessable if "achieved_text" in i]
            parts.append("not assessable: " + (", ".join(named) + " — " if named else "") + "; ".join(causes))
        return "; ".join(parts) + ("" if declared else " (no requirements declared)")
    if not declared:
        return "no requirements declared"
    if (threshold or {}).get("at_rounding_level"):
        return "met, but only in a simulation that reproduces the model exactly (the threshold is at rounding level)"
    qualified = result.get("requirements_qualified") or []
    return "met" + (f", but {'; '.join(qualified)}" if qualified else "")


def selection_counts(sel: dict) -> str:
    """The design selection's candidates in words (console and report): how many were assessed and with how many
    runs, which the size rule skipped, how many the screening left out and how many failed."""
    rows = sel["candidates"]
    if sel.get("screening_rule"):
        designed = sum(r.get("screening") is not None for r in rows)
        parts = [f"{designed} designed and screened, none assessed by Monte Carlo at n = {sel['states']}"]
    else:
        parts = [f"{sel.get('assessed', sum(r['status'] == 'assessed' for r in rows))} assessed, {sel['runs']} runs each"]
    skipped = [r["method"] for r in rows if r["status"].startswith("skipped")]
    if skipped:
        parts.append(f"skipped by the size rule at n = {sel.get('states')}: {', '.join(skipped)}")
    if sel.get("screened_out"):
        parts.append(f"{sel['screened_out']} screened out by the screening index")
    failed = sum(r["status"].startswith("failed") for r in rows)
    if failed:
        parts.append(f"{failed} could not be designed or assessed")
    return "; ".join(parts)


def _short(x) -> str:
    from fdi_cli.numfmt import sig

    return sig(x)


def assessment_warnings(threshold: dict, assessment: dict) -> list[str]:
    """Warnings that qualify every verdict of the assessment: a diverging simulation, a threshold at rounding
    level, a linearisation of the simulated nonlinear plant beyond ``linearisation_rtol`` of the spec's linear
    model, a FAR so high that the threshold does not separate the fault-free runs."""
    from fdi_cli.evaluation.norm.nominal import ROUNDING_LEVEL_FACTOR
    from fdi_cli.numerics.defaults import defaults
    from fdi_cli.simulate.montecarlo import FAR_SEPARATION_LEVEL

    out = []
    if assessment.get("divergence"):
        out.append(f"the simulation diverges ({assessment['divergence']['reason']}): FAR, FDR and the verdicts "
                   "describe the divergence, not the detection system; declare the controller that stabilises the "
                   "plant (spec key controller), or assess a stable model")
    fu = assessment.get("far_uncertain") or {}
    if fu.get("unstable_plants"):
        out.append(f"{fu['unstable_plants']} of the {fu['plants']} plants sampled from the declared {fu['uncertainty']} "
                   f"uncertainty give an unstable installation (its fastest mode grows by up to {fu['growth']:.3g}× "
                   "over one run): their runs grow without bound, so the FAR and FDR over the sampled plants measure "
                   "that instability, "
                   "not the residual generator; the controller does not stabilise the declared uncertainty (declare a "
                   "smaller uncertainty, or a controller that is robust to it)")
    if threshold.get("at_rounding_level"):
        out.append(f"the threshold {threshold['value']:.3g} is at rounding level (≤ {ROUNDING_LEVEL_FACTOR:g} × "
                   f"{threshold['rounding_level']:.3g}, the residual that floating-point rounding alone produces): "
                   "the fault-free simulation reproduces the model exactly, so FAR and detections rest on exact "
                   "decoupling and any model mismatch would alarm; declare evaluation.threshold.floor (or noise, "
                   "disturbance bounds or uncertainty) for a threshold with a margin")
    lin = assessment.get("linearisation") or {}
    if (lin.get("worst_relative") or 0.0) > defaults["linearisation_rtol"]:
        out.append(f"the nonlinear plant's linearisation differs from the spec's linear model by "
                   f"{lin['worst_relative']:.3g} (relative, worst matrix; tolerance linearisation_rtol = "
                   f"{defaults['linearisation_rtol']:g}): the design and its threshold are for another plant than "
                   "the one simulated, so FAR and verdicts measure the model mismatch too; correct the linear model "
                   "or the operating point")
    if assessment["far"] >= FAR_SEPARATION_LEVEL:
        out.append(f"FAR {assessment['far']:.3g}: the threshold does not separate the fault-free runs (alarms in "
                   f"{assessment['false_alarm_runs']} of {assessment['runs']}); no scenario can be called detected")
    return out

"""One spec end to end: check → design → threshold → assess → report; and batch.

Pure orchestration: every mathematical step lives in a stage module. The result is a plain
JSON-serialisable dict following the result.json contract (docs/contract.rst), plus the arrays the report plots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fdi_cli import progress
from fdi_cli.assessment import assess  # the assessment stage, re-exported: fdi_cli.pipeline.assess
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.numerics.defaults import defaults

#: requirements.far_on when the spec does not set it: the FAR requirement holds on the nominal and the sampled plants
FAR_ON_DEFAULT = "both"
#: requirements.fdr_on when the spec does not set it: the FDR requirement holds on the nominal plant and on the worst
#: of the sampled plants
FDR_ON_DEFAULT = "both"


@dataclass
class DesignOutcome:
    label: str
    result: object  # DesignResult
    form: object  # InternalForm
    plant_used: object  # plant in the generator's domain
    smallest_detectable: dict | None = None  # fault -> sizes the threshold guarantees to detect (detectable.py)
    scaling: dict | None = None  # the residual scaling applied after the design (design/scaling.py)


@dataclass
class Outcome:
    spec: object
    check: dict | None
    designs: list[DesignOutcome]
    threshold: dict | None = None
    assessment: dict | None = None
    requirements: dict | None = None
    signals: dict = field(default_factory=dict)  # arrays for the plots
    warnings: list[str] = field(default_factory=list)
    comparison: dict | None = None  # integrated design: detection per fault at the same FAR (Ch. 12)
    selection: dict | None = None  # objective-driven default design: the candidates' table (select_method)

    @property
    def primary(self) -> DesignOutcome:
        return self.designs[0]


# ---- design ------------------------------------------------------------------------------------

def design_one(spec, choice, method_override=None, option_overrides=None) -> DesignOutcome:
    from fdi_cli.design.registry import check_applies, choose_method, get_method
    from fdi_cli.design.scaling import residual_scaling
    from fdi_cli.model.internal import internal_form, plant_in_domain
    from fdi_cli.model.options import validate_options

    plant = spec.plant
    name = method_override or choice.method
    notes = []
    if name is None:
        method = choose_method(plant)
        notes.append(f"no method named in the spec and no simulation to assess candidates on: chose "
                     f"'{method.name}' ({method.section}), the applicable method of highest registry priority")
    else:
        try:
            method = get_method(name)
        except KeyError:
            from fdi_cli.design.registry import unknown_method_message
            from fdi_cli.errors import SpecError

            raise SpecError("--method", unknown_method_message(name)) from None
    overridden = bool(method_override) and method_override != choice.method
    options = {} if overridden else dict(choice.options)  # the spec's options are for its own method
    option_overrides = dict(option_overrides or {})
    scaling_mode = _scaling_mode(choice, option_overrides.pop("scaling", None))
    options.update(option_overrides)
    opts = validate_options(method.options, options, choice.path, spec.context, option_overrides)
    check_applies(method, plant, opts)
    result = method.design(plant, opts)
    result.notes[:0] = notes
    result.generator, scaling, peaks = residual_scaling(plant, result.generator, scaling_mode, result.checks)  # before thresholds
    gen = result.generator
    form, pdom = internal_form(plant, gen.system, gen.state_map), plant_in_domain(plant, gen.system)
    result.indices = design_indices(plant, gen, form, peaks)
    if result.indices["known_input_decoupling"] > defaults["known_input_rtol"]:
        raise NumericsError(f"{method.name}: the generator does not decouple the known input "
                            f"(relative ‖R_u‖ = {result.indices['known_input_decoupling']:.2e} > "
                            f"{defaults['known_input_rtol']:g})")
    ignored = ignored_sections(spec, method)
    result.warnings.extend(ignored)
    return DesignOutcome(method.name if overridden else (choice.label or method.name), result, form, pdom,
                         scaling=scaling)


def _scaling_mode(choice, override) -> str:
    """``design.scaling`` of the spec entry, or ``-o scaling=…`` (exit 2 for an unknown value)."""
    from fdi_cli.design.scaling import SCALINGS

    if override is None:
        return choice.scaling
    if override not in SCALINGS:
        from fdi_cli.errors import SpecError

        raise SpecError("-o scaling", f"expected one of {', '.join(SCALINGS)}, got {override!r}")
    return override


def ignored_sections(spec, method) -> list[str]:
    out = []
    if spec.uncertainty is not None:
        # the assessment samples plants from a norm-bounded, polytopic or parametric uncertainty (_under_uncertainty)
        sampled = (spec.uncertainty["kind"] != "stochastic" and spec.simulation is not None
                   and spec.simulation.get("plant") != "nonlinear")
        simulated = ("the assessment runs on the nominal plant and on plants sampled from it" if sampled
                     else "the simulation uses the nominal plant")
        if not method.uses_uncertainty:
            out.append(f"uncertainty ({spec.uncertainty['kind']}) is declared but method '{method.name}' designs "
                       f"for the nominal plant; it is not used in the design; {simulated}")
        else:
            out.append(f"{simulated}; the design's certificate over the uncertainty is in its checks "
                       "(certified_gamma_dr)")
    if spec.nonlinear is not None and (spec.simulation or {}).get("plant") != "nonlinear":
        out.append("plant.nonlinear is declared but the simulation uses the linear model "
                   "(simulation.plant: nonlinear assesses the design on it)")
    if spec.plant.multiplicative_faults:
        names = ", ".join(f.name for f in spec.plant.multiplicative_faults)
        out.append(f"multiplicative faults ({names}) are not part of the design; they are simulated "
                   "as parameter changes of the plant")
    return out


def design_indices(plant, gen, form, peaks: dict | None = None) -> dict:
    """Achieved indices of a generator, computed from its implementation form composed with the
    plant (never from the design's own matrices).

    ``peaks``: ‖R_f‖∞ per fault verified by :func:`fdi_cli.design.scaling.residual_scaling` (times its power-of-two
    factor); reused from HINF_MINIMAL_ORDER states of the composed system on (a norm costs seconds there).
    """
    from fdi_cli.design.scaling import dc_gain
    from fdi_cli.model.internal import relative_transfer
    from fdi_cli.numerics.norms import HINF_MINIMAL_ORDER, h2_norm, hinf_norm, stable_part

    sysg = gen.system
    idx = {"known_input_decoupling": relative_transfer(plant, sysg, "u")}
    stable = sysg.is_stable()
    Rd = form.block("d")
    if Rd.n_inputs:  # scale-free: ≤ decoupling_rtol means R_d ≡ 0 up to rounding (the report prints 0, decoupled)
        idx["Rd_relative"] = relative_transfer(plant, sysg, "d")
    if stable and Rd.n_inputs:
        idx["Rd_hinf"] = hinf_norm(Rd)
        try:
            idx["Rd_h2"] = h2_norm(Rd)  # inf for a continuous-time feedthrough (h2_norm says so itself)
        except NumericsError as exc:  # a Lyapunov solution that does not verify: no number, and why
            idx["Rd_h2"], idx["Rd_h2_error"] = None, str(exc)
        if sysg.discrete and idx["Rd_h2"] is not None:
            # discrete time, by Parseval: ‖R_d‖₂ ≤ √min(rows, columns) ‖R_d‖∞; a Gramian value above that bound is the
            # rounding of a non-minimal composition whose R_d cancels (an exactly decoupled UIO measured 1.8e-4 for
            # ‖R_d‖∞ = 8e-10: the square root of a rounding-level trace)
            idx["Rd_h2"] = min(idx["Rd_h2"], math.sqrt(min(Rd.C.shape[0], Rd.B.shape[1])) * idx["Rd_hinf"])
    known = dict(peaks or {}) if stable and form.system.n >= HINF_MINIMAL_ORDER else {}
    faults = {}
    for f in plant.additive_faults:
        Rf = stable_part(form.fault(plant, f.name)) if stable else form.fault(plant, f.name)
        rel = relative_transfer(plant, sysg, "f", [f.column])
        # no zero shortcut: the fault's size is decided by its relative transfer, so that ‖R_f‖∞ ≥ its DC gain
        peak = (known[f.name] if f.name in known else hinf_norm(Rf, zero_test=False)) if stable else None
        faults[f.name] = {"hinf": peak, "dc_gain": dc_gain(Rf), "relative_transfer": rel}
    idx["faults"] = faults
    idx["sensitive_to"] = {name: bool(v["relative_transfer"] > defaults["sensitivity_rtol"]) for name, v in faults.items()}
    if stable and plant.kf:
        from fdi_cli.numerics.norms import hminus_details

        hm = hminus_details(stable_part(form.block("f")))  # cancelled plant modes removed first
        idx["Rf_hminus"] = {"value": hm["value"], "omega": hm["omega"], "method": "frequency sweep (whole axis)"}
        if "Rd_hinf" in idx:
            idx["hminus_hinf_ratio"] = hm["value"] / idx["Rd_hinf"] if idx["Rd_hinf"] > 0 else math.inf
    if "Rd_hinf" in idx and faults:
        idx["sensitivity_robustness_ratio"] = {
            name: (v["hinf"] / idx["Rd_hinf"] if idx["Rd_hinf"] > 0 else math.inf) for name, v in faults.items()}
    return idx


# ---- threshold and assessment: fdi_cli.assessment ---------------------------------------------

def smallest_detectable_sizes(spec, outcome: DesignOutcome, threshold: dict | None) -> dict:
    """Per additive fault, the smallest constant and sinusoidal sizes the threshold guarantees to detect
    (:mod:`fdi_cli.evaluation.detectable`). ``threshold`` is the assessed design's; a design shown beside it
    (``threshold`` None) gets its own nominal norm threshold Σ_g γ_g δ_g when every disturbance is bounded and
    no noise is declared, else no sizes."""
    from fdi_cli.evaluation.detectable import CONSTANT_FUNCTIONS, fault_free_bound, smallest_detectable
    from fdi_cli.evaluation.functions import evaluate
    from fdi_cli.simulate.montecarlo import window_samples

    plant, function = spec.plant, spec.evaluation["function"]
    nw = window_samples(spec.evaluation.get("window"), plant.ts)
    ev_opts = spec.evaluation.get("options") or {}
    sim = spec.simulation or {}
    duration = float(sim["duration"]) * plant.time_domain.time_unit if sim else None
    if threshold is not None:
        J_th, bound = float(threshold["value"]), fault_free_bound(threshold)
    elif (function in CONSTANT_FUNCTIONS and plant.Qw is None and plant.Rv is None
          and all(g.bound is not None for g in plant.disturbances) and outcome.result.generator.system.is_stable()):
        from fdi_cli.evaluation.norm.nominal import norm_threshold

        J_th = float(norm_threshold(outcome.form, plant, function, nw * plant.time_domain.sample_duration(plant.ts))["value"])
        bound = (J_th, "every disturbance within its bound (nominal plant; this design's own norm threshold, "
                       "not the assessed one)")
    else:
        J_th, bound = 0.0, None
    return smallest_detectable(plant, outcome.form, function, J_th, bound, duration,
                               outcome.result.indices.get("sensitive_to", {}),
                               lambda r: evaluate(r, function, nw, ev_opts))


def _per_scenario(req, scenario: str, fault: str):
    """A requirement given for all scenarios (a number) or by scenario or fault name (a mapping)."""
    if isinstance(req, dict):
        return req.get(scenario, req.get(fault))
    return req


def _fdr_items(name: str, sc: dict, need: float, fdr_on: str, under: dict | None, items: list, qualified: list):
    """The FDR requirement ``need`` of scenario ``name`` (nominal statistics ``sc``; ``under``: the assessment over
    the sampled plants or None) as requirement items, or a qualification (:func:`check_requirements`)."""
    su = (under or {}).get("scenarios", {}).get(name)
    worst = su.get("fdr_min") if su is not None else None
    if fdr_on != "sampled" or worst is None:
        items.append({"what": f"fdr[{name}]", "required": f">= {need}", "achieved": sc["fdr"],
                      "met": sc["fdr"] >= need})
    if worst is None:
        return
    if fdr_on != "nominal":
        items.append({"what": f"fdr[{name}][worst sampled plant]", "required": f">= {need}", "achieved": worst,
                      "met": worst >= need})
    elif worst < need:
        qualified.append(f"fdr[{name}] is checked on the nominal plant only (requirements.fdr_on: nominal): on the "
                         f"{under['plants']} plants sampled from the declared uncertainty the worst plant's FDR is "
                         f"{worst:.3g} < {need:g} (plant {su['fdr_worst_plant']}; pooled FDR {su['fdr']:.3g})")


def check_requirements(spec, assessment: dict | None, design: DesignOutcome) -> dict:
    """The spec's requirements against the assessment: {"declared", "met", "items"}.

    ``declared`` says whether the spec states any requirement. A FAR requirement is checked on the nominal plant
    (item ``far``) and, when the assessment also ran on plants sampled from a declared uncertainty
    (``_under_uncertainty``), on those (item ``far[sampled plants]``); ``requirements.far_on`` (nominal, sampled,
    both; default both) keeps one of the two. With ``far_on: sampled`` and no sampled plants (no norm-bounded,
    polytopic or parametric uncertainty) the FAR requirement is checked on the nominal plant, the only one
    assessed; with ``far_on: nominal`` a sampled-plant FAR above the requirement is kept in ``qualified`` (the
    status says "met, but …"). An FDR requirement is checked on the nominal plant (item ``fdr[s]``) and, with
    sampled plants, on the worst of them (item ``fdr[s][worst sampled plant]``: the lowest FDR of a sampled plant
    over its own runs, ``fdr_min``); ``requirements.fdr_on`` (nominal, sampled, both; default both) keeps one of
    the two, and with ``fdr_on: nominal`` a worst sampled plant below the requirement is kept in ``qualified``. A
    simulated fault the design cannot see adds a failed ``detectable[f]`` item whether or not requirements are
    declared."""
    req = spec.requirements or {}
    items, qualified = [], []
    if assessment is not None:
        far_on = req.get("far_on") or FAR_ON_DEFAULT
        fu = assessment.get("far_uncertain")
        if req.get("far") is not None and (far_on != "sampled" or fu is None):
            items.append({"what": "far", "required": f"<= {req['far']}", "achieved": assessment["far"],
                          "met": assessment["far"] <= req["far"]})
        if req.get("far") is not None and far_on != "nominal" and fu is not None:
            items.append({"what": "far[sampled plants]", "required": f"<= {req['far']}", "achieved": fu["far"],
                          "met": fu["far"] <= req["far"]})
        elif req.get("far") is not None and fu is not None and fu["far"] > req["far"]:
            count = f"{fu['plants']} " if fu.get("plants") else ""
            qualified.append(f"the FAR requirement is checked on the nominal plant only (requirements.far_on: "
                             f"nominal): on the {count}plants sampled from the declared uncertainty the FAR is "
                             f"{fu['far']:.3g} > {req['far']:g}")
        for name, sc in assessment["scenarios"].items():
            need = _per_scenario(req.get("fdr"), name, sc["fault"])
            if need is not None:
                _fdr_items(name, sc, need, req.get("fdr_on") or FDR_ON_DEFAULT, assessment.get("uncertainty"),
                           items, qualified)
            limit = _per_scenario(req.get("max_delay"), name, sc["fault"])
            if limit is not None:
                d = sc["delay_mean"]
                items.append({"what": f"delay[{name}]", "required": f"<= {limit}", "achieved": d,
                              "met": d is not None and d <= limit})
    if assessment is not None and assessment.get("divergence"):
        items.append({"what": "simulation", "required": "finite, bounded signals", "achieved": None,
                      "achieved_text": assessment["divergence"]["reason"], "met": False})
    unassessable = _not_assessable(spec, assessment, items)
    undetectable = []
    sens = design.result.indices.get("sensitive_to", {})
    for sc in (spec.simulation or {}).get("scenarios") or []:
        if sens.get(sc["fault"]) is False:
            undetectable.append(sc["fault"])
    for f in sorted(set(undetectable)):
        items.append({"what": f"detectable[{f}]", "required": "R_f != 0", "achieved": None, "achieved_text": "R_f = 0",
                      "met": False})
    declared = any(v is not None for k, v in req.items() if k not in ("far_on", "fdr_on"))
    return {"declared": declared, "met": all(i["met"] for i in items), "items": items, "qualified": qualified,
            "assessable": unassessable is None, "not_assessable": unassessable}


def _not_assessable(spec, assessment: dict | None, items: list) -> str | None:
    """Mark the requirement items that a diverging simulation makes meaningless (``assessable: false``, not met)
    and return why, or None. The nominal simulation diverged: every item. Plants sampled from the declared
    uncertainty give an unstable installation (their residual grows without bound, so no finite threshold bounds
    it): the items checked on those plants, and every item when the threshold was set over them
    (``evaluation.threshold.options.plants: sampled``); an item ``installation[sampled plants]`` says which and why."""
    if assessment is None:
        return None
    fu = assessment.get("far_uncertain") or {}
    over_sampled = ((spec.evaluation.get("threshold") or {}).get("options") or {}).get("plants") == "sampled"
    why = None
    if assessment.get("divergence"):
        why = f"the simulation diverges ({assessment['divergence']['reason']})"
    if fu.get("unstable_plants"):
        sampled = (f"{fu['unstable_plants']} of the {fu['plants']} plants of the declared {fu['uncertainty']} "
                   f"uncertainty give an unstable installation (its fastest mode grows by up to {fu['growth']:.3g}× "
                   "over one run): the residual grows without bound on them, so a threshold, FAR or FDR over them "
                   "is meaningless")
        if over_sampled or any(i["what"] == "far[sampled plants]" for i in items):
            items.append({"what": "installation[sampled plants]", "required": "stable on every sampled plant",
                          "achieved": None, "achieved_text": sampled, "met": False})
        why = why or (sampled + (" (the threshold is set over them)" if over_sampled else ""))
        if not over_sampled and not assessment.get("divergence"):
            for i in items:
                if i["what"].endswith(("[sampled plants]", "[worst sampled plant]")):
                    i.update(met=False, assessable=False)
            return why if any(i.get("assessable") is False for i in items) else None
    if why is None:
        return None
    for i in items:
        if not i["what"].startswith("detectable["):
            i.update(met=False, assessable=False)
    return why


# ---- one spec ------------------------------------------------------------------------------------

def run_check(spec) -> dict | None:
    try:
        from fdi_cli.analysis import check_plant
    except ImportError:
        return None
    return check_plant(spec.plant)


#: Monte Carlo runs per candidate of the design selection (at most the spec's runs); the winner is re-assessed
#: with the full runs
SELECTION_RUNS = 50
#: above this many plant states the design selection assesses no candidate by Monte Carlo: the winner is the
#: candidate of best screening index (screening_index); the others are designed and their index shown (SCREENING_RULE)
SCREENING_STATES = 20
#: frequencies of the screening index's grid (screening_index)
SCREENING_POINTS = 40
#: the selection's ranking, in words (select_method)
SELECTION_RULE = ("requirements met first, then fewer failed requirements, then more scenarios detected, then the "
                  "higher mean FDR, then the shorter median detection delay, then book order")
#: the screening, in words (select_method, above SCREENING_STATES plant states)
SCREENING_RULE = (f"above {SCREENING_STATES} plant states no candidate is assessed by Monte Carlo during the selection "
                  "(its norm threshold alone costs an H∞ norm per disturbance group of the composed system): the "
                  "winner is the candidate of best screening index, more scenario faults the residual is sensitive "
                  "to first, then exact decoupling of d (R_d = 0), then the higher geometric mean over those faults "
                  "of the sensitivity/robustness ratio max_ω ‖R_f‖ / max_ω ‖R_d‖ on a frequency grid (Ding 2008, "
                  "Sec. 7.2), then the lower generator order, then book order; it is assessed with the full runs")


def _selection_key(row: dict) -> tuple:
    delay = row["median_delay"]
    return (not row["requirements_met"], row["failed_requirements"], -row["detected"], -row["mean_fdr"],
            math.inf if delay is None else delay)


_KEY_WORDS = ("it meets the requirements", "fewer requirements fail", "more scenarios are detected",
              "its mean FDR is higher", "its median detection delay is shorter")


def screening_index(spec, generator) -> dict:
    """The design selection's screening index of a designed candidate: frequency-domain sizes of the generator
    composed with the plant on a grid of SCREENING_POINTS frequencies (no H∞ norm, no threshold, no simulation).

    Parameters
    ----------
    spec : Spec
        The loaded spec (its scenarios name the faults that count).
    generator : ResidualGenerator
        The candidate's generator (``DesignResult.generator``).

    Returns
    -------
    dict
        ``sensitive``: how many scenario faults (additive) the residual is sensitive to (relative transfer above
        ``sensitivity_rtol``, as :func:`design_indices`); ``decoupled``: R_d = 0 (relative transfer at most
        ``decoupling_rtol``); ``ratio``: the geometric mean over those faults of max_ω ‖R_f(jω)‖ / max_ω
        ‖R_d(jω)‖ on the grid, the sensitivity/robustness ratio of Ding 2008, Sec. 7.2 read on a grid; None when
        R_d = 0, no fault is seen or no disturbance is declared; ``order``: the generator's order.
    """
    from fdi_cli.model.internal import plant_in_domain, relative_transfer, transfer_at
    from fdi_cli.numerics.norms import frequency_grid
    from fdi_cli.numerics.statespace import SS

    plant, sysg = spec.plant, generator.system
    names = sorted({sc["fault"] for sc in spec.simulation.get("scenarios") or []})
    cols = [plant.fault(f).column for f in names if plant.fault(f).additive]
    seen = [c for c in cols if relative_transfer(plant, sysg, "f", [c]) > defaults["sensitivity_rtol"]]
    decoupled = bool(plant.kd) and relative_transfer(plant, sysg, "d") <= defaults["decoupling_rtol"]
    ratio = None
    if seen and plant.kd and not decoupled:
        p = plant_in_domain(plant, sysg)
        omega = frequency_grid([SS(p.A, p.B, p.C, p.D, sysg.ts), sysg], SCREENING_POINTS)
        pts = sysg.domain.boundary_points(omega)
        Rd, Rf = transfer_at(plant, sysg, "d", list(range(plant.kd)), pts), transfer_at(plant, sysg, "f", seen, pts)
        if np.all(np.isfinite(Rd)) and np.all(np.isfinite(Rf)):  # a grid point on a pole: no ratio
            peak_d, peaks_f = max(np.linalg.norm(R, 2) for R in Rd), np.linalg.norm(Rf, axis=1).max(axis=0)
            if peak_d > 0 and np.all(peaks_f > 0):
                ratio = float(np.exp(np.mean(np.log(peaks_f / peak_d))))
    return {"sensitive": len(seen), "decoupled": decoupled, "ratio": ratio, "order": int(sysg.n)}


def _screening_key(row: dict) -> tuple:
    ix = row["screening"]
    return (-ix["sensitive"], not ix["decoupled"], -(ix["ratio"] or 0.0), ix["order"])


def _screening_winner(spec, rows: list[dict], designs: dict) -> tuple[dict, str]:
    """Above SCREENING_STATES plant states: the designed candidate of best screening index (:func:`_screening_key`,
    stable: book order among equals) that :func:`design_one` designs too; the others are screened out. Returns its
    row and the reason in words."""
    from fdi_cli.errors import FdiError

    order = sorted((r for r in rows if "status" not in r), key=_screening_key)
    for r in order:
        r["status"] = "screened out"
    for i, r in enumerate(order):
        try:
            designs[r["method"]] = design_one(spec, spec.designs[0], r["method"])
        except FdiError as exc:
            r["status"] = f"failed: {exc}"
            continue
        r.update(status="chosen by screening", rank=1)
        ix = r["screening"]
        what = "R_d = 0" if ix["decoupled"] else ("no R_d" if ix["ratio"] is None else f"ratio {ix['ratio']:.3g}")
        nxt = next((o["method"] for o in order[i + 1:]), None)
        return r, (f"the best screening index at n = {spec.plant.n} (sensitive to {ix['sensitive']} scenario "
                   f"faults, {what})" + (f", ahead of '{nxt}'" if nxt else ""))
    raise MethodNotApplicable("auto", "no candidate method could be designed (" + "; ".join(
        f"{r['method']}: {r['status']}" for r in rows) + ")")


def _assessed_row(spec, d, runs, seed) -> dict:
    """The selection table's entry of one assessed candidate (the fields of SELECTION_RULE, the FARs)."""
    with np.errstate(all="ignore"):
        _, a, _ = assess(spec, d, runs, seed)
    req = check_requirements(spec, a, d)
    verdicts = list(a["verdict"].values())
    delays = [v["median_delay"] for v in verdicts if v["verdict"] == "detected" and v["median_delay"] is not None]
    return {"status": "assessed", "requirements_met": bool(req["met"]),
            "failed_requirements": sum(not i["met"] for i in req["items"]),
            "detected": sum(v["verdict"] == "detected" for v in verdicts),
            "mean_fdr": float(np.mean([v["fdr"] for v in verdicts])) if verdicts else 0.0,
            "median_delay": float(np.median(delays)) if delays else None,
            "far": a["far"], "far_sampled": (a.get("far_uncertain") or {}).get("far")}


def _stable_design(spec, name: str, full: bool):
    """A candidate with its default options: :func:`design_one` (``full``), or for screening only the method's own
    design (no residual scaling, no achieved indices); MethodNotApplicable for an unstable generator."""
    if full:
        d = design_one(spec, spec.designs[0], name)
        gen = d.result.generator
    else:
        from fdi_cli.design.registry import get_method
        from fdi_cli.model.options import validate_options

        m = get_method(name)
        d = None
        gen = m.design(spec.plant, validate_options(m.options, {}, spec.designs[0].path, spec.context, {})).generator
    if not gen.system.is_stable():
        raise MethodNotApplicable(name, "the residual generator is unstable")
    return d, gen


def _design_candidates(spec, methods, say) -> tuple[list[dict], dict]:
    """Every candidate designed with its default options unless the size rule skips it, with its screening index:
    the table's rows (book order) and the designs by name (DesignOutcome; None above SCREENING_STATES states, where
    only the screening's winner gets the full :func:`design_one`)."""
    from fdi_cli.design.registry import size_defect
    from fdi_cli.errors import FdiError

    rows, designs = [], {}
    full = spec.plant.n <= SCREENING_STATES
    for m in progress.track(methods, "design selection: designs", lambda m: m.name):
        row = {"method": m.name, "section": m.section, "cost": m.cost, "chapter": m.chapter}
        rows.append(row)
        skip = size_defect(m, spec.plant.n)
        if skip is not None:
            row["status"] = f"skipped: {skip}"
            continue
        say(f"design selection: designing {m.name}")
        try:
            designs[m.name], gen = _stable_design(spec, m.name, full)
            row["screening"] = screening_index(spec, gen)
        except FdiError as exc:
            row["status"] = f"failed: {exc}"
    return rows, designs


def _reason(ranked: list[dict]) -> str:
    if len(ranked) == 1:
        return "the only candidate that could be designed and assessed"
    win, second = ranked[0], ranked[1]
    kw, kr = _selection_key(win), _selection_key(second)
    i = next((j for j in range(len(kw)) if kw[j] != kr[j]), None)
    return (f"ranked above '{second['method']}' because " + _KEY_WORDS[i] if i is not None else
            f"tied with '{second['method']}' on every criterion, first in book order")


def select_method(spec, seed=None, include_expensive: bool = False, say=None) -> tuple[str, dict, DesignOutcome]:
    """Objective-driven default design (a spec without a method): every candidate method
    (:func:`~fdi_cli.design.registry.candidate_methods`) that the size rule
    (:func:`~fdi_cli.design.registry.size_defect`) keeps is designed with its default options; those the screening
    keeps (all up to SCREENING_STATES plant states, else SCREENING_RULE) are assessed on the spec's scenarios with
    the same seed and threshold rule and min(SELECTION_RUNS, runs) runs; the winner ranks first by SELECTION_RULE.
    Returns (the winner's name, ``design_selection``: candidates table, winner, reason, counts; the winner's
    DesignOutcome, the design :func:`design_one` gives it with its default options)."""
    from fdi_cli.design.registry import candidate_methods
    from fdi_cli.errors import FdiError

    say = say or (lambda msg: None)
    runs = min(SELECTION_RUNS, int(spec.simulation["runs"]))
    rows, designs = _design_candidates(spec, candidate_methods(spec.plant, include_expensive), say)
    if spec.plant.n > SCREENING_STATES:
        win, reason = _screening_winner(spec, rows, designs)
    else:
        for r in progress.track([r for r in rows if "status" not in r], "design selection: assessments",
                                lambda r: r["method"]):
            say(f"design selection: assessing {r['method']} ({runs} runs)")
            try:
                r.update(_assessed_row(spec, designs[r["method"]], runs, seed))
            except FdiError as exc:
                r["status"] = f"failed: {exc}"
        ranked = sorted((r for r in rows if r["status"] == "assessed"), key=_selection_key)  # stable: book order
        if not ranked:
            raise MethodNotApplicable("auto", "no candidate method could be designed and assessed ("
                                      + "; ".join(f"{r['method']}: {r['status']}" for r in rows) + ")")
        for i, r in enumerate(ranked):
            r["rank"] = i + 1
        win, reason = ranked[0], _reason(ranked)
    count = {k: sum(r["status"].startswith(k) for r in rows) for k in ("assessed", "screened", "skipped", "failed")}
    return win["method"], {
        "candidates": rows, "winner": win["method"], "reason": reason, "runs": runs, "rule": SELECTION_RULE,
        "include_expensive": include_expensive, "states": spec.plant.n, "assessed": count["assessed"],
        "screened_out": count["screened"], "skipped": count["skipped"], "failed": count["failed"],
        "screening_rule": SCREENING_RULE if spec.plant.n > SCREENING_STATES else None,
    }, designs[win["method"]]


def run_design(spec, method=None, options=None, runs=None, seed=None, simulate=True, progress=None,
               include_expensive: bool = False, before_assessment=None) -> Outcome:
    """Check, design, threshold, assessment and requirements for one spec; ``progress(message)`` is called at each stage (the CLI
    passes one that writes to a terminal's stderr). A spec that names no method (and no ``method``) gets the
    winner of :func:`select_method` (``include_expensive``: expensive candidates too), assessed with the full runs.
    ``before_assessment(outcome)`` is called when the assessment starts (the CLI starts drawing the report then)."""
    say = progress or (lambda msg: None)
    say("structural check")
    check = run_check(spec)
    choices = spec.designs[:1] if method else spec.designs
    selection = chosen = None
    if (not method and len(choices) == 1 and choices[0].method is None and simulate
            and spec.simulation is not None):
        method, selection, chosen = select_method(spec, seed, include_expensive, say)
    say(f"design ({', '.join(method or c.method or 'auto' for c in choices)})")
    # the selection's design of the winner is design_one's with the default options: reused unless -o options
    designs = [chosen if chosen is not None and not options else design_one(spec, c, method, options) for c in choices]
    if selection is not None:
        designs[0].result.notes[:0] = [f"no method named in the spec: chose '{method}' by assessing "
                                       f"{len(selection['candidates'])} candidate methods (design selection); "
                                       + selection["reason"]]
    out = Outcome(spec, check, designs, warnings=list(spec.warnings), selection=selection)
    for d in designs:
        out.warnings.extend(f"[{d.label}] {w}" for w in d.result.warnings)
    if simulate and spec.simulation is not None:
        if not designs[0].result.generator.system.is_stable():
            raise MethodNotApplicable(designs[0].label, "the residual generator is unstable; cannot assess it")
        if before_assessment is not None:
            before_assessment(out)
        say(f"threshold and Monte Carlo assessment ({runs or spec.simulation['runs']} runs, "
            f"{len(spec.simulation.get('scenarios') or [])} scenarios)")
        out.threshold, out.assessment, out.signals = assess(spec, designs[0], runs, seed)
        from fdi_cli.report.status import assessment_warnings

        out.warnings.extend(assessment_warnings(out.threshold, out.assessment))
        for i, d in enumerate(designs):
            d.smallest_detectable = smallest_detectable_sizes(spec, d, out.threshold if i == 0 else None)
    out.requirements = check_requirements(spec, out.assessment, designs[0])
    if out.threshold is not None and out.requirements["not_assessable"]:
        out.threshold["not_assessable"] = out.requirements["not_assessable"]
    integrated = next((d for d in designs if d.result.generator.method == "integrated"), None)
    if integrated is not None:  # Ding 2008, Sec. 12.2.4: the same FAR for every method, who detects what
        from fdi_cli.design.integrated.comparison import compare_at_far

        far = integrated.result.generator.options.get("far") or 0.0
        out.comparison = compare_at_far(spec.plant, float(far))
    return out

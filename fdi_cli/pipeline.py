"""One spec end to end: check → design → threshold → assess → report; and batch.

Pure orchestration: every mathematical step lives in a stage module. The result is a plain
JSON-serialisable dict following the result.json contract (docs/contract.rst), plus the arrays the report plots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fdi_cli import progress
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.numerics.defaults import defaults

#: requirements.far_on when the spec does not set it: the FAR requirement holds on the nominal and the sampled plants
FAR_ON_DEFAULT = "both"
#: plants sampled for a ``plants: sampled`` simulation threshold (each gets runs / plants fault-free runs)
THRESHOLD_SAMPLED_PLANTS = 100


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
    check_applies(method, plant)
    result = method.design(plant, opts)
    result.notes[:0] = notes
    result.generator, scaling, peaks = residual_scaling(plant, result.generator, scaling_mode, result.checks)  # before thresholds
    gen = result.generator
    form, pdom = internal_form(plant, gen.system), plant_in_domain(plant, gen.system)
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


# ---- threshold and assessment -----------------------------------------------------------------

def verdict_rule(level: float) -> str:
    """The detection verdict's rule in words (simulate.montecarlo.detection_verdict), for the JSON and the report."""
    return (f"detected: among the runs whose alarm was off at the onset, the share alarming at or after the onset "
            f"(FDR) is above the FAR of the fault-free runs by a one-sided Fisher exact test at level {level:g}; "
            f"not detectable by this design: the fault's relative transfer to the residual (‖R_f‖ over its "
            f"uncancelled terms |R_y||G_yf|, scale-free) is ≤ {defaults['sensitivity_rtol']:g}, a numerical cancellation; "
            "not detected: otherwise")


def assess(spec, outcome: DesignOutcome, runs=None, seed=None) -> tuple[dict, dict, dict]:
    """Threshold, Monte Carlo FAR/FDR/delays, and the signals for plotting."""
    from fdi_cli.evaluation.functions import evaluate, prepare_options
    from fdi_cli.evaluation.norm.nominal import ROUNDING_LEVEL_FACTOR, rounding_level
    from fdi_cli.evaluation.registry import ThresholdContext, get_threshold
    from fdi_cli.model.options import validate_options
    from fdi_cli.simulate.montecarlo import (
        VERDICT_LEVEL,
        SimulationSetup,
        alarms,
        detection_statistics,
        detection_verdict,
        divergence,
        far_statistics,
        fault_free_runs,
        scenario_runs,
        window_samples,
    )

    plant = spec.plant
    ev = spec.evaluation
    sim = spec.simulation
    ts = plant.ts
    function = ev["function"]
    ev_opts = ev.get("options") or {}
    nw = window_samples(ev.get("window"), ts)
    window_s = nw * ts
    th_spec = ev["threshold"]
    n_runs = int(runs if runs is not None else sim["runs"])
    seed = int(seed if seed is not None else sim["seed"])
    gen = outcome.result.generator.system
    setup = SimulationSetup(plant, spec.controller, gen, sim, n_runs, seed, ts)

    ev_opts = prepare_options(function, ev_opts, outcome.form, plant)  # e.g. chi2 weight Σ_r⁻¹

    def J_of(r):
        return evaluate(r, function, nw, ev_opts)

    def independent_runs(count: int, stream: int):
        return fault_free_runs(SimulationSetup(plant, spec.controller, gen, sim, int(count), seed, ts), stream)[0]

    def sampled_runs(count: int, stream: int):
        from fdi_cli.model.uncertainty import get_uncertainty
        from fdi_cli.simulate.uncertain import sampled_plant_runs

        sub = SimulationSetup(plant, spec.controller, gen, sim, int(count), seed, ts)
        with np.errstate(all="ignore"):
            return sampled_plant_runs(sub, get_uncertainty(plant), min(int(count), THRESHOLD_SAMPLED_PLANTS), stream)

    from fdi_cli.executor import current
    from fdi_cli.simulate.chunked import PLOT_RUNS

    # on a Dask cluster (--scheduler) the statistics come from chunks there (a bank's isolation assessment needs
    # every run here), the plots from the first runs
    chunked = current().distributed and not outcome.result.generator.groups
    span = (0, min(n_runs, PLOT_RUNS)) if chunked else None
    base, asm, exo = fault_free_runs(setup, stream=1, span=span)
    method = get_threshold(th_spec["method"])
    opts = validate_options(method.options, th_spec.get("options") or {}, "evaluation.threshold", spec.context)
    if th_spec.get("runs"):
        opts["runs"] = th_spec["runs"]
    ctx = ThresholdContext(plant=plant, form=outcome.form, generator=gen, function=function, nw=nw,
                           window_measure=nw * plant.time_domain.sample_duration(ts), options=opts, far=th_spec.get("far"),
                           evaluate=J_of, fault_free=independent_runs, known_input=exo.common, t=base.t,
                           default_runs=n_runs, seed=seed, uncertainty=spec.uncertainty,
                           plant_input=base.u0 if spec.controller is not None else exo.common,
                           fault_free_sampled=sampled_runs if _samples_plants(spec) else None,
                           far_per=th_spec.get("far_per") or "run")
    threshold = {"function": function, "window": window_s, "window_samples": nw, "method": method.name,
                 "section": method.section}
    computed = method.compute(ctx)
    series = np.asarray(computed.pop("value"), dtype=float) * th_spec.get("margin", 1.0)
    threshold.update(computed)
    threshold["computed"] = float(series.max()) if series.ndim else float(series)
    # numerical floor: 10 × the larger of the known-input response of r (zero in exact arithmetic) and the rounding
    # level at the simulated signal magnitudes (an exactly decoupled d still leaves rounding in r: measured up to
    # 2.3 × that level on 30 random decoupled plants, tests/pipeline/test_decoupled_random_plants.py)
    Jk = J_of(base.extra["r_known_input"][None])
    rounding = rounding_level(gen, np.concatenate([base.u0, base.y0], axis=1), ts, J_of,
                              float(Jk.max()) if Jk.size else 0.0)
    floor = 10 * max(float(Jk.max()) if Jk.size else 0.0, rounding if np.isfinite(rounding) else 0.0)
    if np.any(series < floor):
        threshold["numerical_floor"] = floor
        series = np.maximum(series, floor)
    declared = th_spec.get("floor")
    if declared is not None:  # the user's lower limit: J_th = max(computed, floor)
        threshold["floor"] = {"declared": float(declared), "applied": bool(np.any(series < declared))}
        series = np.maximum(series, float(declared))
        floor = max(floor, float(declared))
    threshold["rounding_level"] = rounding
    threshold["at_rounding_level"] = bool(np.min(series) <= ROUNDING_LEVEL_FACTOR * rounding)
    if series.ndim == 0:
        threshold["value"] = float(series)
    else:
        threshold.update({"adaptive": True, "value": float(series.max()), "value_min": float(series.min()),
                          "value_final": float(series[-1])})

    nonlinear = sim.get("plant") == "nonlinear"
    if nonlinear:  # the design's threshold (above) stays that of the linear model; assess on the true plant
        from fdi_cli.model.linearise import compare_linearisation
        from fdi_cli.simulate.nonlinear import nonlinear_fault_free_runs, nonlinear_scenario_runs

        no = sim.get("nonlinear") or {}
        base, asm, exo = nonlinear_fault_free_runs(
            setup, 1, spec.nonlinear, generator_mode=no.get("generator") or "auto",
            controller_mode=no.get("controller") or "continuous", substeps=no.get("substeps"), span=span)
        cmp = compare_linearisation(asm.model)
    J0 = J_of(base.r)
    a0 = alarms(J0, series)
    far0 = far_statistics(a0)
    if chunked:
        from fdi_cli.simulate.chunked import assessment_statistics

        mc = assessment_statistics(spec, setup, ev_opts, nw, series)
        far0 = mc["far"]
    assessment = {"runs": n_runs, "seed": seed, **far0, "fdr": {}, "delay": {}, "scenarios": {}, "verdict": {},
                  "verdict_level": VERDICT_LEVEL, "verdict_rule": verdict_rule(VERDICT_LEVEL),
                  "plant": "nonlinear" if nonlinear else "linear"}
    diverged = divergence(base, None if nonlinear else asm.system)
    if diverged is not None:
        assessment["divergence"] = diverged
    sensitive = outcome.result.indices.get("sensitive_to", {})
    if nonlinear:
        assessment["linearisation"] = {k: cmp[k] for k in ("worst_relative", "equilibrium_residual_norm")}
    else:
        under = _under_uncertainty(plant, setup, n_runs, J_of, series, sim.get("scenarios") or [], sensitive,
                                   mc["task"] if chunked else None)
        if under is not None:
            assessment["far_uncertain"], assessment["uncertainty"] = under
    signals = {"t": base.t, "J_fault_free": J0[0], "y0": base.y0, "u0": base.u0, "scenarios": {},
               "J_fault_free_max": J0.max(axis=1), "threshold": series}
    bank = bool(outcome.result.generator.groups)
    sc_runs = {}  # kept for the isolation assessment of a bank (not simulated twice)
    for sc in progress.track(sim.get("scenarios") or [], f"Monte Carlo ({n_runs} runs): fault scenarios", lambda sc: sc["name"]):
        runs_sc = (nonlinear_scenario_runs if nonlinear else scenario_runs)(setup, sc, base, asm, exo)
        if bank:
            sc_runs[sc["name"]] = runs_sc
        J = J_of(runs_sc.r)
        st = mc["scenarios"][sc["name"]] if chunked else detection_statistics(alarms(J, series), base.t, sc["start"])
        assessment["scenarios"][sc["name"]] = {"fault": sc["fault"], **st}
        assessment["fdr"][sc["name"]] = st["fdr"]
        assessment["delay"][sc["name"]] = st["delay_mean"]
        assessment["verdict"][sc["name"]] = detection_verdict(st, far0, sensitive.get(sc["fault"], True))
        lo, mid, hi = np.percentile(J, [5, 50, 95], axis=0)
        signals["scenarios"][sc["name"]] = {"J_band": (lo, mid, hi), "J0": J[0], "start": sc["start"],
                                            "fault": sc["fault"], "r0": runs_sc.r[0]}
    if bank:
        ths = _group_thresholds(outcome, plant, method.name, th_spec, ctx, independent_runs, J_of, floor)
        from fdi_cli.isolation.assessment import assess_bank

        assessment["isolation"] = assess_bank(spec, outcome, setup, base, asm, exo, lambda i, grp: ths[i],
                                              runs_by_scenario=sc_runs)
        signals["isolation_thresholds"] = ths
    return threshold, assessment, signals


def _samples_plants(spec) -> bool:
    """Whether the assessment samples plants from the declared uncertainty (:func:`_under_uncertainty`)."""
    from fdi_cli.model.uncertainty import get_uncertainty

    unc = get_uncertainty(spec.plant)
    return unc is not None and unc.kind != "stochastic" and (spec.simulation or {}).get("plant") != "nonlinear"


def _under_uncertainty(plant, setup, n_runs: int, J_of, series, scenarios, sensitive: dict,
                       chunk_task=None) -> tuple[dict, dict] | None:
    """FAR of fault-free runs, and FDR / detection delays of every fault scenario on the same runs, spread over
    plants sampled from the declared norm-bounded, polytopic or parametric uncertainty (vertices first), with the
    nominal design, evaluation and threshold (Ding 2008, Ch. 8: the installation runs on an uncertain plant).

    Returns (``far_uncertain``: the fault-free statistics, ``uncertainty``: {far, fdr, delay, scenarios, ...}
    keyed like the nominal assessment, with a ``verdict`` per scenario against the FAR of these runs) or None
    without such an uncertainty. With ``chunk_task`` (a :class:`~fdi_cli.simulate.chunked.MonteCarloTask`) the
    runs are simulated in chunks of run groups on the current executor. Diverging runs (an unstable sampled plant)
    get J = ∞: they raise alarms, counted in ``diverged_runs``."""
    from fdi_cli.model.uncertainty import get_uncertainty
    from fdi_cli.simulate.montecarlo import alarms, detection_statistics, detection_verdict, far_statistics
    from fdi_cli.simulate.uncertain import model_set_far, per_plant_rates, rate_spread, sampled_plant_runs

    unc = get_uncertainty(plant)
    if unc is None or unc.kind == "stochastic":
        return None
    count = min(n_runs, unc.count if unc.kind == "multimodel" else 50)  # a model set: every model (enumerated)

    def evaluated(r):
        with np.errstate(all="ignore"):  # a sampled plant may be unstable: its runs diverge
            J = J_of(r)
        finite = np.isfinite(J).all(axis=1)
        return np.where(np.isfinite(J), J, np.inf), int((~finite).sum())

    if chunk_task is not None:  # chunks of run groups on the cluster (fdi_cli.simulate.chunked): the same numbers
        from dataclasses import replace

        from fdi_cli.simulate.chunked import monte_carlo

        mc = monte_carlo(replace(chunk_task, uncertain={"uncertainty": unc, "plants": count, "stream": 9}))
        far_u, stats = {**mc["far"], "plants": count, "uncertainty": unc.kind}, mc["scenarios"]
        spread, fdr_spread = None, {}  # per-plant rates: in process only
    else:
        with np.errstate(all="ignore"):
            runs = sampled_plant_runs(setup, unc, count, stream=9, scenarios=scenarios)
        count = len(runs.extra["plants"])
        J, diverged = evaluated(runs.r)
        far_u = {**far_statistics(alarms(J, series)), "plants": count, "uncertainty": unc.kind,
                 "diverged_runs": diverged, "unstable_plants": len(runs.extra["unstable"]["plants"]),
                 "growth": runs.extra["unstable"]["growth"]}
        group = runs.extra["group"]
        far_u["far_per_plant"] = spread = rate_spread(per_plant_rates(alarms(J, series), group, count), worst="max")
        stats, fdr_spread = {}, {}
        for sc in scenarios:
            Jf, div_f = evaluated(runs.extra["scenario_r"][sc["name"]])
            af = alarms(Jf, series)
            stats[sc["name"]] = {**detection_statistics(af, runs.t, sc["start"]), "diverged_runs": div_f}
            fdr_spread[sc["name"]] = rate_spread(per_plant_rates(af, group, count, runs.t, sc["start"]))
    out = {"plants": count, "uncertainty": unc.kind, "runs": far_u["runs"], "far": far_u["far"], "fdr": {},
           "delay": {}, "scenarios": {}, "verdict": {}, "far_max_plant": spread["max"] if spread else None,
           "fdr_min": {}, "fdr_median": {}}
    if spread is not None:
        out.update(model_set_far(unc, spread["per_plant"], count))
    for sc in scenarios:
        st, fs = stats[sc["name"]], fdr_spread.get(sc["name"])
        out["scenarios"][sc["name"]] = {"fault": sc["fault"], **st}
        if fs is not None:
            out["scenarios"][sc["name"]].update(fdr_min=fs["min"], fdr_median=fs["median"],
                                                fdr_worst_plant=fs["worst_plant"], fdr_per_plant=fs["per_plant"])
            out["fdr_min"][sc["name"]], out["fdr_median"][sc["name"]] = fs["min"], fs["median"]
        out["fdr"][sc["name"]] = st["fdr"]
        out["delay"][sc["name"]] = st["delay_mean"]
        out["verdict"][sc["name"]] = detection_verdict(st, far_u, sensitive.get(sc["fault"], True))
    return far_u, out


def _group_thresholds(outcome, plant, method: str, th_spec, ctx, independent_runs, J_of, floor) -> list:
    """One threshold per residual group of a bank (Ding 2008, Ch. 13 decision logic): norm-based
    per group for the norm method, else empirical with the FAR split over the groups."""
    from fdi_cli.isolation.assessment import norm_group_thresholds, quantile_group_thresholds

    groups = outcome.result.generator.groups
    if method == "norm":
        ths = norm_group_thresholds(outcome.form, plant, groups, ctx.function, ctx.window_measure)
    else:
        far = th_spec.get("far") or 0.01
        runs = max(ctx.default_runs, math.ceil(5 * len(groups) / far))
        ths = [d["value"] for d in quantile_group_thresholds(independent_runs(runs, 3).r, groups, J_of, far,
                                                             ctx.far_per)]
    margin = th_spec.get("margin", 1.0)
    return [max(float(t) * margin, floor) for t in ths]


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


def check_requirements(spec, assessment: dict | None, design: DesignOutcome) -> dict:
    """The spec's requirements against the assessment: {"declared", "met", "items"}.

    ``declared`` says whether the spec states any requirement. A FAR requirement is checked on the nominal plant
    (item ``far``) and, when the assessment also ran on plants sampled from a declared uncertainty
    (``_under_uncertainty``), on those (item ``far[sampled plants]``); ``requirements.far_on`` (nominal, sampled,
    both; default both) keeps one of the two. With ``far_on: sampled`` and no sampled plants (no norm-bounded,
    polytopic or parametric uncertainty) the FAR requirement is checked on the nominal plant, the only one
    assessed; with ``far_on: nominal`` a sampled-plant FAR above the requirement is kept in ``qualified`` (the
    status says "met, but …"). A simulated fault the design cannot see adds a failed ``detectable[f]`` item whether
    or not requirements are declared."""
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
                items.append({"what": f"fdr[{name}]", "required": f">= {need}", "achieved": sc["fdr"],
                              "met": sc["fdr"] >= need})
            limit = _per_scenario(req.get("max_delay"), name, sc["fault"])
            if limit is not None:
                d = sc["delay_mean"]
                items.append({"what": f"delay[{name}]", "required": f"<= {limit}", "achieved": d,
                              "met": d is not None and d <= limit})
    if assessment is not None and assessment.get("divergence"):
        items.append({"what": "simulation", "required": "finite, bounded signals",
                      "achieved": assessment["divergence"]["reason"], "met": False})
    undetectable = []
    sens = design.result.indices.get("sensitive_to", {})
    for sc in (spec.simulation or {}).get("scenarios") or []:
        if sens.get(sc["fault"]) is False:
            undetectable.append(sc["fault"])
    for f in sorted(set(undetectable)):
        items.append({"what": f"detectable[{f}]", "required": "R_f != 0", "achieved": "R_f = 0", "met": False})
    declared = any(v is not None for k, v in req.items() if k != "far_on")
    return {"declared": declared, "met": all(i["met"] for i in items), "items": items, "qualified": qualified}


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
#: the selection's ranking, in words (select_method)
SELECTION_RULE = ("requirements met first, then fewer failed requirements, then more scenarios detected, then the "
                  "higher mean FDR, then the shorter median detection delay, then book order")


def _selection_key(row: dict) -> tuple:
    delay = row["median_delay"]
    return (not row["requirements_met"], row["failed_requirements"], -row["detected"], -row["mean_fdr"],
            math.inf if delay is None else delay)


_KEY_WORDS = ("it meets the requirements", "fewer requirements fail", "more scenarios are detected",
              "its mean FDR is higher", "its median detection delay is shorter")


def select_method(spec, seed=None, include_expensive: bool = False, say=None) -> tuple[str, dict]:
    """Objective-driven default design (a spec without a method): every candidate method
    (:func:`~fdi_cli.design.registry.candidate_methods`) is designed with its default options and assessed on the
    spec's scenarios with the same seed and threshold rule and min(SELECTION_RUNS, runs) runs; the winner ranks
    first by SELECTION_RULE. Returns (the winner's name, ``design_selection``: candidates table, winner, reason)."""
    from fdi_cli.design.registry import candidate_methods
    from fdi_cli.errors import FdiError

    say = say or (lambda msg: None)
    runs = min(SELECTION_RUNS, int(spec.simulation["runs"]))
    rows = []
    for m in progress.track(candidate_methods(spec.plant, include_expensive), "design selection: candidates", lambda m: m.name):
        say(f"design selection: {m.name} ({runs} runs)")
        row = {"method": m.name, "section": m.section, "cost": m.cost}
        try:
            d = design_one(spec, spec.designs[0], m.name)
            if not d.result.generator.system.is_stable():
                raise MethodNotApplicable(m.name, "the residual generator is unstable")
            with np.errstate(all="ignore"):
                _, a, _ = assess(spec, d, runs, seed)
        except FdiError as exc:
            rows.append({**row, "status": f"failed: {exc}"})
            continue
        req = check_requirements(spec, a, d)
        verdicts = list(a["verdict"].values())
        delays = [v["median_delay"] for v in verdicts if v["verdict"] == "detected" and v["median_delay"] is not None]
        rows.append({**row, "status": "assessed", "requirements_met": bool(req["met"]),
                     "failed_requirements": sum(not i["met"] for i in req["items"]),
                     "detected": sum(v["verdict"] == "detected" for v in verdicts),
                     "mean_fdr": float(np.mean([v["fdr"] for v in verdicts])) if verdicts else 0.0,
                     "median_delay": float(np.median(delays)) if delays else None,
                     "far": a["far"], "far_sampled": (a.get("far_uncertain") or {}).get("far")})
    ranked = sorted((r for r in rows if r["status"] == "assessed"), key=_selection_key)  # stable: book order
    if not ranked:
        raise MethodNotApplicable("auto", "no candidate method could be designed and assessed ("
                                  + "; ".join(f"{r['method']}: {r['status']}" for r in rows) + ")")
    win = ranked[0]
    if len(ranked) == 1:
        reason = "the only candidate that could be designed and assessed"
    else:
        second = ranked[1]
        kw, kr = _selection_key(win), _selection_key(second)
        i = next((j for j in range(len(kw)) if kw[j] != kr[j]), None)
        reason = (f"ranked above '{second['method']}' because " + _KEY_WORDS[i] if i is not None else
                  f"tied with '{second['method']}' on every criterion, first in book order")
    for i, r in enumerate(ranked):
        r["rank"] = i + 1
    return win["method"], {"candidates": rows, "winner": win["method"], "reason": reason, "runs": runs,
                           "rule": SELECTION_RULE, "include_expensive": include_expensive}


def run_design(spec, method=None, options=None, runs=None, seed=None, simulate=True, progress=None,
               include_expensive: bool = False) -> Outcome:
    """Check, design, threshold, assessment and requirements for one spec; ``progress(message)`` is called at each stage (the CLI
    passes one that writes to a terminal's stderr). A spec that names no method (and no ``method``) gets the
    winner of :func:`select_method` (``include_expensive``: expensive candidates too), assessed with the full runs."""
    say = progress or (lambda msg: None)
    say("structural check")
    check = run_check(spec)
    choices = spec.designs[:1] if method else spec.designs
    selection = None
    if (not method and len(choices) == 1 and choices[0].method is None and simulate
            and spec.simulation is not None):
        method, selection = select_method(spec, seed, include_expensive, say)
    say(f"design ({', '.join(method or c.method or 'auto' for c in choices)})")
    designs = [design_one(spec, c, method, options) for c in choices]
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
        say(f"threshold and Monte Carlo assessment ({runs or spec.simulation['runs']} runs, "
            f"{len(spec.simulation.get('scenarios') or [])} scenarios)")
        out.threshold, out.assessment, out.signals = assess(spec, designs[0], runs, seed)
        from fdi_cli.report.status import assessment_warnings

        out.warnings.extend(assessment_warnings(out.threshold, out.assessment))
        for i, d in enumerate(designs):
            d.smallest_detectable = smallest_detectable_sizes(spec, d, out.threshold if i == 0 else None)
    out.requirements = check_requirements(spec, out.assessment, designs[0])
    integrated = next((d for d in designs if d.result.generator.method == "integrated"), None)
    if integrated is not None:  # Ding 2008, Sec. 12.2.4: the same FAR for every method, who detects what
        from fdi_cli.design.integrated.comparison import compare_at_far

        far = integrated.result.generator.options.get("far") or 0.0
        out.comparison = compare_at_far(spec.plant, float(far))
    return out

"""The assessment stage of :mod:`fdi_cli.pipeline`: the threshold of one design (its method, margin and floors)
and the Monte Carlo assessment — FAR of fault-free runs, FDR / detection delays / verdict of every fault scenario,
on the nominal plant, over plants sampled from the declared uncertainty, or on the nonlinear plant — with the
signals the report plots. Orchestration only: the mathematics lives in the evaluation and simulation stages.
"""

from __future__ import annotations

import math

import numpy as np

from fdi_cli import progress
from fdi_cli.numerics.defaults import defaults

#: plants sampled for a ``plants: sampled`` simulation threshold (each gets runs / plants fault-free runs)
THRESHOLD_SAMPLED_PLANTS = 100


def verdict_rule(level: float) -> str:
    """The detection verdict's rule in words (simulate.montecarlo.detection_verdict), for the JSON and the report."""
    from fdi_cli.simulate.montecarlo import FAR_SEPARATION_LEVEL

    return (f"detected: among the runs whose alarm was off at the onset, the share alarming at or after the onset "
            f"(FDR) is above the FAR of the fault-free runs by a one-sided Fisher exact test at level {level:g}, "
            f"and the FAR is below {FAR_SEPARATION_LEVEL:g} (a threshold most fault-free runs cross separates "
            "nothing); "
            f"not detectable by this design: the fault's relative transfer to the residual (‖R_f‖ over its "
            f"uncancelled terms |R_y||G_yf|, scale-free) is ≤ {defaults['sensitivity_rtol']:g}, a numerical cancellation; "
            "not detected: otherwise")


def assess(spec, outcome, runs=None, seed=None) -> tuple[dict, dict, dict]:
    """Threshold, Monte Carlo FAR/FDR/delays, and the signals for plotting.

    Parameters
    ----------
    spec : Spec
        The loaded spec (evaluation, simulation, requirements).
    outcome : DesignOutcome
        The design to assess (:func:`fdi_cli.pipeline.design_one`).
    runs, seed : int, optional
        Monte Carlo runs and seed (default: the spec's ``simulation``).

    Returns
    -------
    threshold, assessment, signals : dict
        The threshold's JSON entry, the assessment's JSON entry and the arrays the report plots.
    """
    from fdi_cli.evaluation.functions import evaluate, prepare_options
    from fdi_cli.executor import current
    from fdi_cli.simulate.chunked import PLOT_RUNS
    from fdi_cli.simulate.montecarlo import (
        VERDICT_LEVEL,
        SimulationSetup,
        alarms,
        divergence,
        far_statistics,
        fault_free_runs,
        window_samples,
    )

    plant, ev, sim = spec.plant, spec.evaluation, spec.simulation
    function = ev["function"]
    nw = window_samples(ev.get("window"), plant.ts)
    n_runs = int(runs if runs is not None else sim["runs"])
    seed = int(seed if seed is not None else sim["seed"])
    gen = outcome.result.generator.system
    setup = SimulationSetup(plant, spec.controller, gen, sim, n_runs, seed, plant.ts)
    ev_opts = prepare_options(function, ev.get("options") or {}, outcome.form, plant)  # e.g. chi2 weight Σ_r⁻¹

    def J_of(r):
        return evaluate(r, function, nw, ev_opts)

    def independent_runs(count: int, stream: int):
        return fault_free_runs(SimulationSetup(plant, spec.controller, gen, sim, int(count), seed, plant.ts), stream)[0]

    # on a Dask cluster (--scheduler) the statistics come from chunks there (a bank's isolation assessment needs
    # every run here), the plots from the first runs
    chunked = current().distributed and not outcome.result.generator.groups
    span = (0, min(n_runs, PLOT_RUNS)) if chunked else None
    base, asm, exo = fault_free_runs(setup, stream=1, span=span)
    ctx = _threshold_context(spec, outcome, nw, n_runs, seed, J_of, independent_runs, base, exo)
    threshold, series, floor = _threshold(ctx, ev["threshold"], base, J_of)

    nonlinear = sim.get("plant") == "nonlinear"
    if nonlinear:  # the design's threshold (above) stays that of the linear model; assess on the true plant
        base, asm, exo, cmp = _nonlinear_fault_free(spec, setup, span)
    J0 = J_of(base.r)
    far0 = far_statistics(alarms(J0, series))
    mc = None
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
    sc_runs = _scenario_assessment(spec, setup, (base, asm, exo), J_of, series, far0, sensitive, nonlinear, mc,
                                   assessment, signals, keep_runs=bank)
    if bank:
        from fdi_cli.isolation.assessment import assess_bank

        ths = _group_thresholds(outcome, plant, threshold["method"], ev["threshold"], ctx, independent_runs, J_of,
                                floor)
        assessment["isolation"] = assess_bank(spec, outcome, setup, base, asm, exo, lambda i, grp: ths[i],
                                              runs_by_scenario=sc_runs)
        signals["isolation_thresholds"] = ths
    return threshold, assessment, signals


def _nonlinear_fault_free(spec, setup, span):
    """The fault-free runs (base, assembly, exogenous inputs) on the spec's nonlinear plant, and the comparison of
    that plant with its linearisation."""
    from fdi_cli.model.linearise import compare_linearisation
    from fdi_cli.simulate.nonlinear import nonlinear_fault_free_runs

    no = spec.simulation.get("nonlinear") or {}
    base, asm, exo = nonlinear_fault_free_runs(
        setup, 1, spec.nonlinear, generator_mode=no.get("generator") or "auto",
        controller_mode=no.get("controller") or "continuous", substeps=no.get("substeps"), span=span)
    return base, asm, exo, compare_linearisation(asm.model)


def _threshold_context(spec, outcome, nw: int, n_runs: int, seed: int, J_of, independent_runs, base, exo):
    """The :class:`~fdi_cli.evaluation.registry.ThresholdContext` of the spec's threshold method: the design, the
    evaluation, the fault-free runs (nominal, and over sampled plants where the uncertainty asks for it)."""
    from fdi_cli.evaluation.registry import ThresholdContext, get_threshold
    from fdi_cli.model.options import validate_options
    from fdi_cli.simulate.montecarlo import SimulationSetup

    plant, sim, th_spec = spec.plant, spec.simulation, spec.evaluation["threshold"]
    gen = outcome.result.generator.system

    def sampled_runs(count: int, stream: int):
        from fdi_cli.model.uncertainty import get_uncertainty
        from fdi_cli.simulate.uncertain import sampled_plant_runs

        sub = SimulationSetup(plant, spec.controller, gen, sim, int(count), seed, plant.ts)
        with np.errstate(all="ignore"):
            return sampled_plant_runs(sub, get_uncertainty(plant), min(int(count), THRESHOLD_SAMPLED_PLANTS), stream)

    method = get_threshold(th_spec["method"])
    opts = validate_options(method.options, th_spec.get("options") or {}, "evaluation.threshold", spec.context)
    if th_spec.get("runs"):
        opts["runs"] = th_spec["runs"]
    return ThresholdContext(plant=plant, form=outcome.form, generator=gen, function=spec.evaluation["function"],
                            nw=nw, window_measure=nw * plant.time_domain.sample_duration(plant.ts), options=opts,
                            far=th_spec.get("far"), evaluate=J_of, fault_free=independent_runs,
                            known_input=exo.common, t=base.t, default_runs=n_runs, seed=seed,
                            uncertainty=spec.uncertainty,
                            plant_input=base.u0 if spec.controller is not None else exo.common,
                            fault_free_sampled=sampled_runs if _samples_plants(spec) else None,
                            far_per=th_spec.get("far_per") or "run")


def _threshold(ctx, th_spec: dict, base, J_of) -> tuple[dict, np.ndarray, float]:
    """The threshold's JSON entry, its value (a number or, adaptive, a series over time) after the spec's margin
    and the floors, and the floor applied (numerical, or the user's ``floor`` when larger)."""
    from fdi_cli.evaluation.norm.nominal import ROUNDING_LEVEL_FACTOR, rounding_level
    from fdi_cli.evaluation.registry import get_threshold

    method = get_threshold(th_spec["method"])
    threshold = {"function": ctx.function, "window": ctx.nw * ctx.plant.ts, "window_samples": ctx.nw,
                 "method": method.name, "section": method.section}
    computed = method.compute(ctx)
    series = np.asarray(computed.pop("value"), dtype=float) * th_spec.get("margin", 1.0)
    threshold.update(computed)
    threshold["computed"] = float(series.max()) if series.ndim else float(series)
    # numerical floor: 10 × the larger of the known-input response of r (zero in exact arithmetic) and the rounding
    # level at the simulated signal magnitudes (an exactly decoupled d still leaves rounding in r: measured up to
    # 2.3 × that level on 30 random decoupled plants, tests/pipeline/test_decoupled_random_plants.py)
    Jk = J_of(base.extra["r_known_input"][None])
    rounding = rounding_level(ctx.generator, np.concatenate([base.u0, base.y0], axis=1), ctx.plant.ts, J_of,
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
    return threshold, series, floor


def _scenario_assessment(spec, setup, fault_free, J_of, series, far0: dict, sensitive: dict, nonlinear: bool, mc,
                         assessment: dict, signals: dict, keep_runs: bool) -> dict:
    """FDR, delays and verdict of every fault scenario into ``assessment``, its J band into ``signals``; returns
    the scenario runs when ``keep_runs`` (a bank: kept for its isolation assessment, not simulated twice), else {}."""
    from fdi_cli.simulate.montecarlo import alarms, detection_statistics, detection_verdict, scenario_runs

    base, asm, exo = fault_free
    if nonlinear:
        from fdi_cli.simulate.nonlinear import nonlinear_scenario_runs
    n_runs = assessment["runs"]
    sc_runs = {}
    for sc in progress.track(spec.simulation.get("scenarios") or [], f"Monte Carlo ({n_runs} runs): fault scenarios",
                             lambda sc: sc["name"]):
        runs_sc = (nonlinear_scenario_runs if nonlinear else scenario_runs)(setup, sc, base, asm, exo)
        if keep_runs:
            sc_runs[sc["name"]] = runs_sc
        J = J_of(runs_sc.r)
        st = mc["scenarios"][sc["name"]] if mc is not None else detection_statistics(alarms(J, series), base.t,
                                                                                       sc["start"])
        assessment["scenarios"][sc["name"]] = {"fault": sc["fault"], **st}
        assessment["fdr"][sc["name"]] = st["fdr"]
        assessment["delay"][sc["name"]] = st["delay_mean"]
        assessment["verdict"][sc["name"]] = detection_verdict(st, far0, sensitive.get(sc["fault"], True))
        lo, mid, hi = np.percentile(J, [5, 50, 95], axis=0)
        signals["scenarios"][sc["name"]] = {"J_band": (lo, mid, hi), "J0": J[0], "start": sc["start"],
                                            "fault": sc["fault"], "r0": runs_sc.r[0]}
    return sc_runs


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
    keyed like the nominal assessment, with a ``verdict`` per scenario over the sampled plants,
    :func:`~fdi_cli.simulate.uncertain.verdict_over_plants`: "detected" only when every sampled plant detects the
    fault; the test on the pooled runs is kept as ``pooled_verdict``) or None without such an uncertainty. With
    ``chunk_task`` (a :class:`~fdi_cli.simulate.chunked.MonteCarloTask`) the runs are simulated in chunks of run
    groups on the current executor (the same numbers). Diverging runs (an unstable sampled plant) get J = ∞: they
    raise alarms, counted in ``diverged_runs``."""
    from fdi_cli.model.uncertainty import get_uncertainty
    from fdi_cli.simulate.uncertain import count_rates, model_set_far, rate_spread

    unc = get_uncertainty(plant)
    if unc is None or unc.kind == "stochastic":
        return None
    count = min(n_runs, unc.count if unc.kind == "multimodel" else 50)  # a model set: every model (enumerated)
    if chunk_task is not None:  # chunks of run groups on the cluster (fdi_cli.simulate.chunked): the same numbers
        from dataclasses import replace

        from fdi_cli.simulate.chunked import monte_carlo

        mc = monte_carlo(replace(chunk_task, uncertain={"uncertainty": unc, "plants": count, "stream": 9}))
        far_u, stats, per = {**mc["far"], "plants": count, "uncertainty": unc.kind}, mc["scenarios"], mc["per_plant"]
    else:
        far_u, stats, per = _sampled_in_process(setup, unc, count, J_of, series, scenarios)
        count = far_u["plants"]
    plant_runs, plant_alarms = per["far"]
    far_rates = count_rates(plant_runs, plant_alarms, plant_runs)
    far_u["far_per_plant"] = spread = rate_spread(far_rates, worst="max")
    out = {"plants": count, "uncertainty": unc.kind, "runs": far_u["runs"], "far": far_u["far"], "fdr": {},
           "delay": {}, "scenarios": {}, "verdict": {}, "far_max_plant": spread["max"], "fdr_min": {},
           "fdr_median": {}, "verdict_rule": SAMPLED_VERDICT_RULE, **model_set_far(unc, spread["per_plant"], count)}
    for sc in scenarios:
        name = sc["name"]
        counted, detected = per["scenarios"][name]
        fs = rate_spread(count_rates(counted, detected, plant_runs))
        out["scenarios"][name] = {"fault": sc["fault"], **stats[name], "fdr_min": fs["min"],
                                  "fdr_median": fs["median"], "fdr_worst_plant": fs["worst_plant"],
                                  "fdr_per_plant": fs["per_plant"]}
        out["fdr_min"][name], out["fdr_median"][name] = fs["min"], fs["median"]
        out["fdr"][name] = stats[name]["fdr"]
        out["delay"][name] = stats[name]["delay_mean"]
        out["verdict"][name] = _sampled_verdict(stats[name], far_u, counted, detected, far_rates,
                                                sensitive.get(sc["fault"], True))
        out["scenarios"][name]["p_value_per_plant"] = out["verdict"][name].pop("plant_p_values")
    return far_u, out


#: the verdict over the sampled plants, in words (simulate.uncertain.verdict_over_plants), for the JSON and the report
SAMPLED_VERDICT_RULE = (
    "over the sampled plants: the detection test on each plant (its runs off at the onset against the fault-free "
    "runs of all sampled plants; its own FAR below the separation level too); detected only when every sampled "
    "plant detects the fault, else not detected, with the plants detected counted and the worst plant named; "
    "pooled_verdict: the test on the runs of all plants together")


def _sampled_verdict(st: dict, far_u: dict, counted, detected, far_rates, sensitive: bool) -> dict:
    """One scenario's verdict entry over the sampled plants: the pooled test's fields
    (:func:`~fdi_cli.simulate.montecarlo.detection_verdict`, its verdict as ``pooled_verdict``) with the verdict
    over the plants (:func:`~fdi_cli.simulate.uncertain.verdict_over_plants`)."""
    from fdi_cli.simulate.montecarlo import detection_verdict
    from fdi_cli.simulate.uncertain import verdict_over_plants

    pooled = detection_verdict(st, far_u, sensitive)
    over = verdict_over_plants(counted, detected, far_u["runs"], far_u["false_alarm_runs"], far_rates, sensitive)
    return {**pooled, "pooled_verdict": pooled["verdict"], **over}


def _sampled_in_process(setup, unc, count: int, J_of, series, scenarios) -> tuple[dict, dict, dict]:
    """The runs on ``count`` sampled plants in this process: the fault-free statistics (with the unstable sampled
    installations), the statistics of every scenario, and the counts per plant (as
    :func:`fdi_cli.simulate.chunked.monte_carlo`'s ``per_plant``)."""
    from fdi_cli.simulate.montecarlo import alarms, detection_statistics, far_statistics
    from fdi_cli.simulate.uncertain import plant_counts, sampled_plant_runs

    def evaluated(r):
        with np.errstate(all="ignore"):  # a sampled plant may be unstable: its runs diverge
            J = J_of(r)
        finite = np.isfinite(J).all(axis=1)
        return np.where(np.isfinite(J), J, np.inf), int((~finite).sum())

    with np.errstate(all="ignore"):
        runs = sampled_plant_runs(setup, unc, count, stream=9, scenarios=scenarios)
    count = len(runs.extra["plants"])
    J, diverged = evaluated(runs.r)
    a0, group = alarms(J, series), runs.extra["group"]
    far_u = {**far_statistics(a0), "plants": count, "uncertainty": unc.kind, "diverged_runs": diverged,
             "unstable_plants": len(runs.extra["unstable"]["plants"]), "growth": runs.extra["unstable"]["growth"]}
    stats, per = {}, {"far": plant_counts(a0, group, count), "scenarios": {}}
    for sc in scenarios:
        Jf, div_f = evaluated(runs.extra["scenario_r"][sc["name"]])
        af = alarms(Jf, series)
        stats[sc["name"]] = {**detection_statistics(af, runs.t, sc["start"]), "diverged_runs": div_f}
        per["scenarios"][sc["name"]] = plant_counts(af, group, count, runs.t, sc["start"])
    return far_u, stats, per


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

"""Write a report folder atomically: everything goes to a temporary sibling folder, which is
renamed onto ``reports/<spec>/`` only when complete (no half-written report survives a failure), and
only over a folder that holds nothing but an earlier fdi report (:mod:`fdi_cli.report.folder`)."""

from __future__ import annotations

import shutil
from pathlib import Path

from fdi_cli import __version__
from fdi_cli.jsontext import dumps as json_text  # json.dumps(…, indent=2): the same text, fast
from fdi_cli.report import markdown
from fdi_cli.report.folder import check_out_folder, replace_folder, temporary_folder
from fdi_cli.report.plots import (
    comparison_plot,
    evaluation_plot,
    fault_transfer_plot,
    frequency_plot,
    isolability_plot,
    rates_plot,
)


def write_report(out, folder: Path, processes: int | None = None, draft: ReportDraft | None = None) -> dict:
    """Write plots, report.md, report.html, result.json for the pipeline outcome ``out``.

    ``processes``: 1 draws the figures here, 2 on this and a forked helper process, None (default) on two
    when the machine has two cores (:func:`fdi_cli.report.jobs.run_jobs`); the files are the same. ``draft``: the
    :class:`ReportDraft` begun before the assessment of ``out``, whose processes draw the figures then.

    Raises :class:`~fdi_cli.errors.UsageError` (exit 2) when ``folder`` holds files fdi did not write.
    """
    from fdi_cli.report.jsonout import finite_json, result_json

    folder = check_out_folder(folder)
    begun = draft is not None and draft.early is not None
    tmp = draft.tmp if begun else temporary_folder(folder)
    try:
        figures = _figures(out, tmp, processes, draft.early if begun else None)
        formats = out.spec.report.get("formats") or ["html", "md", "json"]
        paths = {}
        if "md" in formats:
            paths["md"] = str(folder / "report.md")
        if "html" in formats:
            paths["html"] = str(folder / "report.html")
        paths["json"] = str(folder / "result.json")
        result = result_json(out, paths)
        (tmp / "result.json").write_text(json_text(finite_json(result), allow_nan=False))
        md = markdown.render(out, result, figures)
        if "md" in formats:
            (tmp / "report.md").write_text(md)
        if "html" in formats:
            from fdi_cli.report.html import render_html

            (tmp / "report.html").write_text(render_html(md, tmp, out.spec.name))
        replace_folder(tmp, folder, __version__)
        return result
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


class ReportDraft:
    """A report begun before the design's assessment (``fdi design``).

    :meth:`begin`, called by the pipeline when the assessment starts, creates the temporary report folder and
    starts a figure process (:class:`~fdi_cli.report.jobs.EarlyFigures`): it imports matplotlib and draws the
    figures that need only the design while the assessment runs; :func:`write_report` with this draft has it
    draw the rest (on two processes). Where two processes cannot draw
    (:func:`~fdi_cli.report.jobs.parallel_possible`) nothing is started and write_report draws as without a
    draft; the files are the same. A context manager: leaving it stops the process and removes the temporary
    folder unless write_report has made it the report.

    Parameters
    ----------
    folder : Path
        The report folder (checked, :func:`~fdi_cli.report.folder.check_out_folder`).
    """

    def __init__(self, folder: Path):
        self.folder = folder
        self.tmp = None
        self.early = None

    def begin(self, out) -> None:
        """Start drawing the figures of ``out`` (designed, its assessment about to start) where possible."""
        from fdi_cli.report.jobs import EarlyFigures, parallel_possible
        from fdi_cli.report.plots import agg_pyplot

        if not parallel_possible():
            return
        self.tmp = temporary_folder(self.folder)
        first = [job for job, late in _figure_jobs(out, self.tmp, assessed=True) if not late]
        self.early = EarlyFigures(agg_pyplot, first,
                                  lambda final: [job for job, late in _figure_jobs(final, self.tmp) if late])

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        if self.early is not None:
            self.early.close()
        if self.tmp is not None and self.tmp.exists():
            shutil.rmtree(self.tmp, ignore_errors=True)


def _figures(out, tmp: Path, processes: int | None = None, begun=None) -> dict:
    """Draw the report's figures (on two processes where possible, :mod:`fdi_cli.report.jobs`; by the
    :class:`~fdi_cli.report.jobs.EarlyFigures` ``begun`` before the assessment) and collect their entries in
    report order."""
    from fdi_cli.report.jobs import run_jobs
    from fdi_cli.report.plots import agg_pyplot

    jobs = _figure_jobs(out, tmp)
    if begun is not None:
        first, later = (iter(results) for results in begun.finish(out))
        results = [next(later) if late else next(first) for _, late in jobs]
    else:
        agg_pyplot()  # imported before the fork: the helper inherits it (0.6 s CPU not spent twice)
        results = run_jobs([job for job, _ in jobs], processes)
    figs = {"scenarios": {}}
    for entries in results:
        for key, value in entries.items():
            if key in ("scenarios", "estimates"):
                figs.setdefault(key, {}).update(value)
            else:
                figs[key] = value
    return figs


def _drawn(key: str, fname: str, drawn) -> dict:
    """The figure entry of a plot function's return value: nothing when it returned False (nothing to draw)."""
    return {} if drawn is False else {key: fname}


def _figure_jobs(out, tmp: Path, assessed: bool | None = None) -> list:
    """The figure jobs of ``out`` in report order, each (job, late): a function without arguments returning figure
    entries, and whether it needs the assessment (late False: the design alone; ``assessed``: whether ``out``
    is or will be assessed, default ``out.assessment is not None``)."""
    name, d = out.spec.name, out.primary
    assessed = out.assessment is not None if assessed is None else assessed
    jobs = []
    if out.check is not None and len(out.check.get("faults", [])) > 1 and "isolability" in out.check:
        jobs.append((lambda: _drawn("isolability", "isolability.png", isolability_plot(
            tmp / "isolability.png", out.check, f"{name}: pairwise isolability")), False))
    jobs.append((lambda: _drawn("fault_transfer", "fault_transfer.png", fault_transfer_plot(
        tmp / "fault_transfer.png", out.spec.plant, f"{name}: fault and disturbance transfer matrices G_yf, G_yd")),
        False))
    jobs.append((lambda: _drawn("frequency", "frequency.png", frequency_plot(
        tmp / "frequency.png", d.form, d.plant_used, f"{name}: singular values of R_d and R_f ({d.label})")), False))
    if len(out.designs) > 1 and out.spec.plant.kf:
        jobs.append((lambda: _drawn("comparison", "comparison.png", comparison_plot(
            tmp / "comparison.png", out.designs, d.plant_used,
            f"{name}: fault sensitivity relative to robustness, per design")), False))
    if assessed:
        for i, scenario in enumerate(out.signals["scenarios"] if out.signals else ()):
            jobs.append((lambda i=i, scenario=scenario: _evaluation_figure(out, tmp, i, scenario), True))
        jobs.append((lambda: _drawn("rates", "rates.png", rates_plot(
            tmp / "rates.png", out.assessment, f"{name}: false alarm and detection rates")), True))
        # the sampled-plant table last: the helper process, taking jobs from the back, starts it at once
        jobs += [(lambda: _far_curve(out, tmp), True), (lambda: _statistic_histogram(out, tmp), True),
                 (lambda: _uncertainty_band(out, tmp), True), (lambda: _uncertainty_table(out, tmp), False)]
    jobs.append((lambda: _bank_figures(out, tmp), True))
    return jobs


def _evaluation_figure(out, tmp: Path, i: int, name: str) -> dict:
    """J over time of scenario ``name`` (the ``i``-th) with its threshold and onset."""
    sig = out.signals
    sc = sig["scenarios"][name]
    fname = f"evaluation_{i + 1:02d}_{name}.png"
    over = ((out.assessment.get("uncertainty") or {}).get("verdict") or {}).get(name) or {}
    sampled = (f" on the nominal plant, on {over['plants_detected']}/{over['plants']} sampled plants"
               if "plants_detected" in over else "")
    evaluation_plot(tmp / fname, sig["t"], sc, sig["threshold"], out.threshold["function"],
                    sig["J_fault_free"], f"{out.spec.name} / {name}: fault {sc['fault']}, "
                    f"{out.assessment['runs']} runs: {out.assessment['verdict'][name]['verdict']}{sampled}")
    return {"scenarios": {name: fname}}


def _bank_figures(out, tmp: Path) -> dict:
    """Isolation banks: signature table and the residual-group grid; identification: f̂ vs f."""
    import numpy as np

    from fdi_cli.evaluation.functions import evaluate
    from fdi_cli.isolation.assessment import bank_table
    from fdi_cli.report.isolation_plots import estimate_plot, residual_grid, signature_heatmap
    from fdi_cli.simulate.signals import fault_signal

    figs = {}
    gen = out.primary.result.generator
    table = bank_table(gen)
    if table is not None:
        signature_heatmap(tmp / "signatures.png", table)
        figs["signatures"] = "signatures.png"
    sig = out.signals or {}
    if table is not None and sig.get("isolation_thresholds") is not None and sig.get("scenarios"):
        nw = out.threshold["window_samples"]
        J = {}
        for name, sc in sig["scenarios"].items():
            Jg = [evaluate(sc["r0"][None][:, :, list(g)], out.threshold["function"], nw)[0] for g in gen.groups]
            J[name] = np.column_stack(Jg)
        residual_grid(tmp / "residual_grid.png", sig["t"], J, sig["isolation_thresholds"], list(table.residuals))
        figs["residual_grid"] = "residual_grid.png"
    if gen.estimates and sig.get("scenarios"):
        for name, sc in sig["scenarios"].items():
            if sc["fault"] in gen.estimates:
                spec_sc = next(s for s in out.spec.simulation["scenarios"] if s["name"] == name)
                f = fault_signal(spec_sc, sig["t"])
                fhat = sc["r0"][:, gen.estimates[sc["fault"]]]
                fname = f"estimate_{name}.png"
                estimate_plot(tmp / fname, sig["t"], f[:, None], fhat[:, None], [sc["fault"]])
                figs.setdefault("estimates", {})[name] = fname
    return figs


def _far_curve(out, tmp: Path) -> dict:
    """Run FAR against the threshold, from the assessment's fault-free per-run maxima of J."""
    import numpy as np

    from fdi_cli.report.threshold_plots import far_curve, far_threshold_tables, plot_far_curve

    runmax = np.asarray(out.signals.get("J_fault_free_max"))
    if runmax.size < 10 or not np.all(np.isfinite(runmax)) or runmax.max() <= 0:
        return {}
    chosen, adaptive = out.threshold["value"], out.threshold.get("adaptive")
    lo, hi = float(min(runmax.min(), out.threshold.get("value_min", chosen))), float(max(runmax.max(), chosen))
    grid = np.linspace(lo, hi * 1.05, 200)
    th, far = far_curve(runmax, grid)
    plot_far_curve(tmp / "far_curve.png", th, far, chosen=None if adaptive else chosen,
                   target=out.threshold.get("far_target"), runs=runmax.size, run_max=(float(runmax.min()), float(runmax.max())),
                   adaptive=(out.threshold["value_min"], chosen, out.assessment["far"]) if adaptive else None)
    table = far_threshold_tables(runmax, np.linspace(lo, hi, 6))
    return {"far_curve": "far_curve.png", "far_table": table}


def _sampled_uncertainty(out):
    """The declared uncertainty the figures of Ding 2008, Ch. 8 sample from, or None: only for stable plants
    without a controller (the open-loop composition of a perturbed unstable plant has no meaning)."""
    import numpy as np

    spec = out.spec
    unc = spec.plant.meta.get("uncertainty")
    stable = spec.plant.time_domain.is_stable(np.linalg.eigvals(spec.plant.A))
    if unc is None or not hasattr(unc, "sample") or spec.controller is not None or not stable:
        return None
    return unc


def _uncertainty_band(out, tmp: Path) -> dict:
    """Residual band over 50 plants sampled from the declared uncertainty (first fault scenario, no
    disturbance) with the threshold (plots of fdi_cli.report.uncertainty_plots)."""
    import numpy as np

    from fdi_cli.report.uncertainty_plots import plot_residual_band, uncertain_residual_runs
    from fdi_cli.simulate.signals import fault_signal

    unc = _sampled_uncertainty(out)
    if unc is None:
        return {}
    spec, plant = out.spec, out.spec.plant
    scen = _band_scenario(spec, (out.assessment or {}).get("uncertainty") or {})
    t = out.signals["t"]
    f = np.zeros((t.size, plant.kf))
    if scen is not None:
        f[:, plant.fault(scen["fault"]).column] = fault_signal(scen, t)
    res = uncertain_residual_runs(plant, unc, out.primary.result.generator.system, out.signals["u0"],
                                  np.zeros((t.size, plant.kd)), f, plant.ts, count=50,
                                  seed=spec.simulation.get("seed") or 0)
    if not np.all(np.isfinite(res["runs"])):
        return {}
    from fdi_cli.evaluation.functions import evaluate

    nw = out.threshold["window_samples"]
    J = evaluate(res["runs"], out.threshold["function"], nw)
    Jn = evaluate(res["nominal"][None], out.threshold["function"], nw)[0]
    # plot_residual_band draws ‖·‖ of its inputs: pass J as a one-channel residual
    plot_residual_band(tmp / "uncertainty_band.png", t, J[:, :, None], Jn[:, None], threshold=out.signals["threshold"],
                       onset=scen["start"] if scen else None, r_unit="residual units", quantity=f"J ({out.threshold['function']})",
                       title=f"{spec.name}: J over 50 sampled plants ({unc.kind}), {scen['name'] if scen else 'no fault'}"
                       + (" (lowest worst-plant FDR)" if scen and scen.get("worst") else ""))
    return {"uncertainty_band": "uncertainty_band.png",
            "uncertainty_band_scenario": (scen["name"] + (", the scenario of lowest worst-plant FDR over the "
                                                          "assessment's sampled plants" if scen.get("worst") else ""))
            if scen else "no fault scenario"}


def _band_scenario(spec, under: dict) -> dict | None:
    """The additive fault scenario the uncertainty band shows: the one of lowest worst-plant FDR over the sampled
    plants (``under``: the assessment's ``uncertainty``; ``worst`` set when it is below another scenario's), else
    the first additive one; None without."""
    plant = spec.plant
    additive = [s for s in spec.simulation.get("scenarios") or [] if plant.fault(s["fault"]).additive]
    if not additive:
        return None
    low = under.get("fdr_min") or {}
    worst = min(additive, key=lambda s: 2.0 if low.get(s["name"]) is None else low[s["name"]])
    lowest = {low.get(s["name"]) for s in additive}
    return {**worst, "worst": len(lowest) > 1} if low.get(worst["name"]) is not None else additive[0]


def _uncertainty_table(out, tmp: Path) -> dict:
    """Nominal and sampled worst-case indices of the design (and of the nominal unified FDF as reference
    model) over 50 sampled plants, and the histogram of the sampled d → r gains against a certified bound."""
    import numpy as np

    from fdi_cli.analysis.robust_generators import robustness_table
    from fdi_cli.report.uncertainty_plots import plot_gain_histogram

    unc = _sampled_uncertainty(out)
    if unc is None:
        return {}
    spec, plant, d = out.spec, out.spec.plant, out.primary
    gens = {"design": d.result.generator.system}
    checks = d.result.checks
    if checks.get("L_opt") is not None and checks.get("V_opt") is not None:
        from fdi_cli.design.optimal.unified import fdf_generator

        gens = {"reference model (nominal unified FDF)": fdf_generator(plant, np.asarray(checks["L_opt"]),
                                                                      np.asarray(checks["V_opt"])), **gens}
    table = robustness_table(plant, unc, gens, count=50, seed=1)
    figs = {"uncertainty_table": [{k: v for k, v in row.items() if k != "Rd_gains"} for row in table]}
    if plant.kd:
        plot_gain_histogram(tmp / "uncertainty_gains.png", table[-1]["Rd_gains"],
                            certified=checks.get("certified_gamma_dr"),
                            title=f"{spec.name}: ‖R_d‖∞ over 50 sampled plants")
        figs["uncertainty_gains"] = "uncertainty_gains.png"
        figs["uncertainty_unstable"] = table[-1]["unstable"]
    return figs


def _statistic_histogram(out, tmp: Path) -> dict:
    """χ²-type thresholds on a white residual: the fault-free statistic of the first run (after the
    window has filled) against its theoretical χ²(dof) density (Ding 2008, Secs. 10.2.3, 10.4.1)."""
    import numpy as np

    from fdi_cli.report.threshold_plots import plot_statistic_histogram

    th = out.threshold
    if th["function"] != "chi2" or not th.get("dof") or not th.get("residual_whiteness"):
        return {}
    J = np.asarray(out.signals["J_fault_free"])[th["window_samples"]:]
    if J.size < 50:
        return {}
    plot_statistic_histogram(tmp / "statistic.png", J, {"dof": th["dof"]}, threshold=th["value"],
                             label="fault-free statistic, first run")
    return {"statistic": "statistic.png"}

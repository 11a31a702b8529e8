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


def write_report(out, folder: Path) -> dict:
    """Write plots, report.md, report.html, result.json for the pipeline outcome ``out``.

    Raises :class:`~fdi_cli.errors.UsageError` (exit 2) when ``folder`` holds files fdi did not write.
    """
    from fdi_cli.report.jsonout import finite_json, result_json

    folder = check_out_folder(folder)
    tmp = temporary_folder(folder)
    try:
        figures = _figures(out, tmp)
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


def _figures(out, tmp: Path) -> dict:
    figs = {"scenarios": {}}
    d = out.primary
    if out.check is not None and len(out.check.get("faults", [])) > 1 and "isolability" in out.check:
        isolability_plot(tmp / "isolability.png", out.check, f"{out.spec.name}: pairwise isolability")
        figs["isolability"] = "isolability.png"
    if fault_transfer_plot(tmp / "fault_transfer.png", out.spec.plant,
                           f"{out.spec.name}: fault and disturbance transfer matrices G_yf, G_yd"):
        figs["fault_transfer"] = "fault_transfer.png"
    if frequency_plot(tmp / "frequency.png", d.form, d.plant_used,
                      f"{out.spec.name}: singular values of R_d and R_f ({d.label})"):
        figs["frequency"] = "frequency.png"
    if len(out.designs) > 1 and out.spec.plant.kf:
        comparison_plot(tmp / "comparison.png", out.designs, d.plant_used,
                        f"{out.spec.name}: fault sensitivity relative to robustness, per design")
        figs["comparison"] = "comparison.png"
    if out.assessment is not None:
        sig = out.signals
        for i, (name, sc) in enumerate(sig["scenarios"].items()):
            fname = f"evaluation_{i + 1:02d}_{name}.png"
            evaluation_plot(tmp / fname, sig["t"], sc, sig["threshold"], out.threshold["function"],
                            sig["J_fault_free"], f"{out.spec.name} / {name}: fault {sc['fault']}, "
                            f"{out.assessment['runs']} runs: {out.assessment['verdict'][name]['verdict']}")
            figs["scenarios"][name] = fname
        rates_plot(tmp / "rates.png", out.assessment, f"{out.spec.name}: false alarm and detection rates")
        figs["rates"] = "rates.png"
        figs.update(_far_curve(out, tmp))
        figs.update(_statistic_histogram(out, tmp))
        figs.update(_uncertainty_figures(out, tmp))
    figs.update(_bank_figures(out, tmp))
    return figs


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
    chosen = out.threshold["value"]
    lo, hi = float(runmax.min()), float(max(runmax.max(), chosen))
    grid = np.linspace(lo, hi * 1.05, 200)
    th, far = far_curve(runmax, grid)
    plot_far_curve(tmp / "far_curve.png", th, far, chosen=chosen if not out.threshold.get("adaptive") else None,
                   target=out.threshold.get("far_target"))
    table = far_threshold_tables(runmax, np.linspace(lo, hi, 6))
    return {"far_curve": "far_curve.png", "far_table": table}


def _uncertainty_figures(out, tmp: Path) -> dict:
    """Residual band over 50 plants sampled from the declared uncertainty (first fault scenario, no
    disturbance) with the threshold, and the sampled d → r gains against a certified bound (Ding 2008,
    Ch. 8; plots of fdi_cli.report.uncertainty_plots). Only for stable plants without a controller:
    the open-loop composition of a perturbed unstable plant has no meaning."""
    import numpy as np

    from fdi_cli.analysis.robust_generators import robustness_table
    from fdi_cli.report.uncertainty_plots import (
        plot_gain_histogram,
        plot_residual_band,
        uncertain_residual_runs,
    )
    from fdi_cli.simulate.signals import fault_signal

    spec, d = out.spec, out.primary
    unc = spec.plant.meta.get("uncertainty")
    plant = spec.plant
    stable = plant.time_domain.is_stable(np.linalg.eigvals(plant.A))
    if unc is None or not hasattr(unc, "sample") or spec.controller is not None or not stable:
        return {}
    scen = next((s for s in spec.simulation.get("scenarios") or [] if plant.fault(s["fault"]).additive), None)
    t = out.signals["t"]
    f = np.zeros((t.size, plant.kf))
    if scen is not None:
        f[:, plant.fault(scen["fault"]).column] = fault_signal(scen, t)
    gen = d.result.generator.system
    res = uncertain_residual_runs(plant, unc, gen, out.signals["u0"], np.zeros((t.size, plant.kd)), f, plant.ts,
                                  count=50, seed=spec.simulation.get("seed") or 0)
    figs = {}
    if np.all(np.isfinite(res["runs"])):
        from fdi_cli.evaluation.functions import evaluate

        nw = out.threshold["window_samples"]
        J = evaluate(res["runs"], out.threshold["function"], nw)
        Jn = evaluate(res["nominal"][None], out.threshold["function"], nw)[0]
        # plot_residual_band draws ‖·‖ of its inputs: pass J as a one-channel residual
        plot_residual_band(tmp / "uncertainty_band.png", t, J[:, :, None], Jn[:, None],
                           threshold=float(np.max(out.threshold["value"])),
                           onset=scen["start"] if scen else None, r_unit="residual units", quantity=f"J ({out.threshold['function']})",
                           title=f"{spec.name}: J over 50 sampled plants ({unc.kind}), {scen['name'] if scen else ''}")
        figs["uncertainty_band"] = "uncertainty_band.png"
    gens = {"design": gen}
    checks = d.result.checks
    if checks.get("L_opt") is not None and checks.get("V_opt") is not None:
        from fdi_cli.design.optimal.unified import fdf_generator

        gens = {"reference model (nominal unified FDF)": fdf_generator(plant, np.asarray(checks["L_opt"]),
                                                                      np.asarray(checks["V_opt"])), **gens}
    table = robustness_table(plant, unc, gens, count=50, seed=1)
    figs["uncertainty_table"] = [{k: v for k, v in row.items() if k != "Rd_gains"} for row in table]
    if plant.kd:
        gains = table[-1]["Rd_gains"]
        plot_gain_histogram(tmp / "uncertainty_gains.png", gains, certified=checks.get("certified_gamma_dr"),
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

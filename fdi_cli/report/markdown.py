"""The Markdown report: model summary, structural check, design, threshold, assessment."""

from __future__ import annotations

import re

from fdi_cli.report.checknames import describe_check


def _fmt(x, digits=4) -> str:
    from fdi_cli.numfmt import sig

    return sig(x, digits)


def _part_gain(part):
    """γ of one threshold part: ``gain`` (norm thresholds), ``gamma`` (threshold generator), else its formula."""
    return part["gain"] if "gain" in part else part.get("gamma", part.get("formula"))


def _decoupled(value, relative, floor):
    """A transfer's norm, or "0 (decoupled, …)" when its scale-free size ``relative`` is ≤ ``floor`` (the
    computed norm is then rounding: a tiny number, or ∞ for an H2 norm with a rounding-level feedthrough)."""
    from fdi_cli.report.plots import below_floor

    if below_floor(relative, floor):
        return f"0 (decoupled, relative {relative:.1e} ≤ {floor:g})"
    return value


def _rd(idx: dict, key: str):
    """‖R_d‖∞ / ‖R_d‖₂ / the ratios over ‖R_d‖∞ of a design's indices, decoupling shown as such."""
    from fdi_cli.numerics.defaults import defaults

    rel, floor = idx.get("Rd_relative"), defaults["decoupling_rtol"]
    if key == "hminus_hinf_ratio":
        return "∞ (R_d decoupled)" if _decoupled(None, rel, floor) is not None else idx.get(key)
    return _decoupled(idx.get(key), rel, floor)


def _fault_gain(v: dict, key: str):
    from fdi_cli.numerics.defaults import defaults

    return _decoupled(v[key], v.get("relative_transfer"), defaults["sensitivity_rtol"])


def _entries(v) -> int:
    return sum(_entries(x) for x in v) if isinstance(v, list) else 1


def _matrix_table(name: str, v) -> list[str]:
    """A small matrix (nested lists; a flat list is one row) as a table: row and column numbers, one entry a cell."""
    rows = v if isinstance(v, list) and v and isinstance(v[0], list) else [v if isinstance(v, list) else [v]]
    width = max((len(r) for r in rows), default=0)
    if width == 0:
        return [f"{name}: empty ({len(rows)} × 0)", ""]
    return _table([f"{name} ({len(rows)} × {width})"] + [str(j + 1) for j in range(width)],
                  [[str(i + 1)] + list(r) for i, r in enumerate(rows)])


def _table(header: list[str], rows: list[list]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(_fmt(c) for c in r) + " |" for r in rows]
    return out + [""]


def _verdict_section(result: dict) -> list[str]:
    """The report's opening: the requirement status in words and the detection verdict per fault scenario."""
    from fdi_cli.report.status import assessment_warnings

    L = []  # the requirement status opens the summary box (_summary_box)
    a = result.get("assessment")
    if not a:
        return L + ["No simulation section: no detection verdicts.", ""]
    sizes = result["design"].get("smallest_detectable") or {}
    un = a.get("uncertainty") or {}
    sampled = bool(un.get("verdict"))
    L += _table(["scenario", "fault", "verdict", "FDR", "FAR"] + (["verdict over the sampled plants",
                                                                   "FDR sampled (pooled)", "FDR worst plant",
                                                                   "FAR sampled"] if sampled else [])
                + ["median delay [s]", "runs counted", "in alarm at onset", "guaranteed step size", "guaranteed constant size"],
                [[n, a["scenarios"][n]["fault"], v["verdict"], v["fdr"], v["far"]]
                 + ([_sampled_words(un["verdict"][n]), un["fdr"][n], (un.get("fdr_min") or {}).get(n), un["far"]]
                    if sampled else [])
                 + [v["median_delay"], v["runs_counted"], v["runs_in_alarm_at_onset"],
                    ((sizes.get(a["scenarios"][n]["fault"]) or {}).get("step") or {}).get("magnitude"),
                    _constant_size(sizes.get(a["scenarios"][n]["fault"]))]
                 for n, v in a["verdict"].items()])
    L += [f"Verdict rule ({a['runs']} runs, seed {a['seed']}): {a['verdict_rule']}. FDR and delays count only the "
          "runs whose alarm was off at the onset."
          + (f" Sampled: the same scenarios on {un['runs']} runs over {un['plants']} plants sampled from the declared "
             f"{un['uncertainty']} uncertainty (plants numbered from 0 in sampling order), against their own FAR; "
             + un.get("verdict_rule", "the verdict of the pooled runs") + "." if sampled else "")
          + " Guaranteed sizes: the smallest size of a step fault the threshold guarantees to detect at the step "
          "response's best instant, and of a constant fault in steady state; smaller faults may still be detected, "
          "without the guarantee (–: a multiplicative fault; the formula and its assumptions are in the design "
          "section).", ""]
    warnings = [f"- Warning: {w}" for w in assessment_warnings(result["threshold"], a)]
    return L + (warnings + [""] if warnings else [])


def _sampled_words(v: dict) -> str:
    """A scenario's verdict over the sampled plants in words (the pooled verdict for an older result.json)."""
    return v.get("over_plants") or v["verdict"]


#: cell marks of the signature table (report/html.py colours them as a heat map)
SIGNATURE_MARKS = {"1": "●", "0": "·"}


def _signature_section(chk: dict) -> list[str]:
    """The achievable fault signatures (analysis/signatures.py) as a table: one row per signature, one column per
    fault (● the residual sees the fault, · decoupled from it), and whether it is also strong."""
    from fdi_cli.analysis.check import SIGNATURE_ROWS_SHOWN

    sig = chk.get("signatures") or {}
    weak, strong = sig.get("weak") or [], set(sig.get("strong") or [])
    if not weak:
        return []
    at = "DC" if chk.get("strong_at", "dc") == "dc" else "ω = " + ", ".join(f"{w:g}" for w in chk["strong_at"])
    L = [f"Achievable fault signatures: {len(weak)}, {len(strong)} of them also strong (nonzero at {at}). One row per "
         "residual that can be designed (decoupled from d): ● = it sees the fault, · = decoupled from it.", ""]
    rows = [[f"s{i + 1}"] + [SIGNATURE_MARKS[b] for b in s] + ["strong" if s in strong else "weak only"]
            for i, s in enumerate(weak[:SIGNATURE_ROWS_SHOWN])]
    L += _table(["signature"] + list(chk["faults"]) + [f"at {at}"], rows)
    if len(weak) > SIGNATURE_ROWS_SHOWN:
        L += [f"… {len(weak) - SIGNATURE_ROWS_SHOWN} more signatures (`fdi check --json` lists all).", ""]
    return L


def render(out, result: dict, figures: dict) -> str:
    """The Markdown report of the pipeline outcome ``out``: summary box, verdict, table of contents, then one
    section per stage (model, structural check, design, threshold, assessment, requirements, warnings).

    Parameters
    ----------
    out : Outcome
        The pipeline outcome (:func:`fdi_cli.pipeline.run_design`).
    result : dict
        Its result.json (:func:`fdi_cli.report.jsonout.result_json`).
    figures : dict
        The written figures and tables (:func:`fdi_cli.report.writer._figures`).

    Returns
    -------
    str
        The report in Markdown.
    """
    spec, plant = out.spec, out.spec.plant
    L = [f"# fdi report: {spec.name}", ""]
    L += _summary_box(result)
    contents_at = len(L)
    L += _verdict_section(result)
    if spec.description:
        L += [spec.description.strip(), ""]
    L += [f"Spec file: `{spec.file}`. Generated by fdi {result['versions']['fdi']}.", ""]

    L += _model_section(spec, plant)

    chk = result.get("check")
    if chk:
        L += _check_section(chk, figures)
    if "fault_transfer" in figures:
        L += [f"![fault transfer matrices]({figures['fault_transfer']})", ""]

    L += _design_section(result, figures)

    cmp = result.get("integrated_comparison")
    if cmp:
        L += _comparison_section(cmp)
    th = result.get("threshold")
    if th:
        L += _threshold_section(th)

    a = result.get("assessment")
    if a:
        L += _assessment_section(a, figures)
    for name, fname in (figures.get("estimates") or {}).items():
        L += [f"![fault estimate, scenario {name}]({fname})", ""]

    if result["requirements"]:
        L += ["## Requirements", ""]
        L += _table(["requirement", "required", "achieved", "met"],
                    [[i["what"], i["required"], i.get("achieved_text", i["achieved"]),
                      "not assessable" if i.get("assessable") is False else i["met"]]
                     for i in result["requirements"]])
    if result["warnings"]:
        L += ["## Warnings", ""] + [f"- {w}" for w in result["warnings"]] + [""]
    v = result["versions"]
    L += ["## Reproduce", "", f"`fdi design {spec.file} --seed {a['seed'] if a else 1}` with "
          + ", ".join(f"{k} {val}" for k, val in v.items()) + ".", ""]
    return "\n".join(L[:contents_at] + _contents(L) + L[contents_at:])


def _model_section(spec, plant) -> list[str]:
    L = ["## Model", ""]
    L += _table(["quantity", "value"], [
        ["domain", plant.domain + (f", ts = {plant.ts:g} s" if plant.ts else "")],
        ["states n", plant.n], ["known inputs", ", ".join(plant.inputs) or "–"],
        ["outputs", ", ".join(plant.outputs)],
        ["disturbances", ", ".join(f"{g.name} ({g.bound_kind} ≤ {g.bound:g})" if g.bound else g.name
                                   for g in plant.disturbances) or "–"],
        ["faults", ", ".join(f"{f.name} ({f.kind})" for f in plant.faults)],
        ["noise", ", ".join(f"{n} (covariance {_covariance(cov)})" for n, cov in (("process", plant.Qw),
                                                                              ("measurement", plant.Rv))
                            if cov is not None) or "–"],
        ["controller", "closed loop (Sec. 3.6)" if spec.controller is not None else "open loop"],
    ])
    return L


def _covariance(cov) -> str:
    """A noise covariance in a few characters: ``0.1 I₃``, ``diag(1, 2)`` or ``3 × 3, largest eigenvalue 2``."""
    import numpy as np

    cov = np.atleast_2d(np.asarray(cov, float))
    d = np.diag(cov)
    if not np.any(cov - np.diag(d)):
        if np.all(d == d[0]):
            return _fmt(d[0]) + (f" I{''.join('₀₁₂₃₄₅₆₇₈₉'[int(c)] for c in str(d.size))}" if d.size > 1 else "")
        return f"diag({', '.join(_fmt(x) for x in d)})" if d.size <= 4 else f"diagonal {d.size} × {d.size}"
    return f"{cov.shape[0]} × {cov.shape[1]}, largest eigenvalue {_fmt(np.linalg.eigvalsh(cov).max())}"


def _check_section(chk: dict, figures: dict) -> list[str]:
    L = ["## Structural check", "", "Ding 2008, Ch. 4 (detectability Thm 4.1, isolability Thm 4.2, "
          "identifiability Def. 4.9) and Sec. 6.2 (decoupling); `fdi check` prints the deciding numbers.", ""]
    dd = chk.get("detectable_decoupled") or {}
    rows = [[f, _fmt(chk["detectable"].get(f)), _fmt(dd.get(f)) if f in dd else "–"] for f in chk["faults"]]
    L += _table(["fault", "detectable", "detectable with d decoupled"], rows)
    dec = (chk.get("decoupling") or {}).get("puidp") or {}
    L += [f"Isolable (all faults): {_fmt(chk.get('isolable'))}; identifiable: {_fmt(chk.get('identifiable'))}"
          + (f"; perfect unknown-input decoupling (PUIDP) solvable: {_fmt(dec.get('solvable'))}" if "solvable" in dec else "") + ".", ""]
    L += _signature_section(chk)
    for w in chk.get("warnings") or []:
        L += [f"- {w}"]
    L += [""] if chk.get("warnings") else []
    if "isolability" in figures:
        L += [f"![pairwise isolability]({figures['isolability']})", ""]
    return L


def _design_section(result: dict, figures: dict) -> list[str]:
    L = ["## Design", ""]
    L += _selection_section(result.get("design_selection"))
    if len(result["designs"]) > 1:
        L += ["Designs side by side (indices from each generator composed with the plant; H− by frequency "
              "sweep). The first design is the one assessed below. Each residual carries its own scaling (see each "
              "design): the ratio H−/‖R_d‖∞ is scale-free, the norms are of the scaled residuals.", ""]
        L += _table(["design", "method", "order", "‖R_d‖∞", "‖R_d‖₂", "H−(R_f)", "H−/‖R_d‖∞"],
                    [[d["label"], d["method"], d["order"], _rd(d["indices"], "Rd_hinf"), _rd(d["indices"], "Rd_h2"),
                      (d["indices"].get("Rf_hminus") or {}).get("value"), _rd(d["indices"], "hminus_hinf_ratio")]
                     for d in result["designs"]])
        if "comparison" in figures:
            L += [f"![fault sensitivity per design]({figures['comparison']})", ""]
    for d in result["designs"]:
        L += _design_entry(d)
    if "frequency" in figures:
        L += [f"![singular values over frequency]({figures['frequency']})", ""]
    return L


def _design_entry(d: dict) -> list[str]:
    """One design: notes, properties, gains, detectable sizes, small matrices, checks and LMI margins."""
    idx = d["indices"]
    L = [f"### {d['label']} — method `{d['method']}`", ""]
    for n in d["notes"]:
        L += [f"- {n}"]
    L += [""] if d["notes"] else []
    L += _table(["property", "value"], [
        ["order", d["order"]], ["domain", d["domain"] + (f", ts = {d['ts']:g} s" if d["ts"] else "")],
        ["stable", d["stable"]], ["residuals", ", ".join(d["residuals"])],
        ["‖R_u‖ relative (must be ≈ 0)", idx["known_input_decoupling"]],
        ["‖R_d‖∞", _rd(idx, "Rd_hinf")], ["‖R_d‖₂", _rd(idx, "Rd_h2")],
        ["H−(R_f) of the fault block, frequency sweep", (idx.get("Rf_hminus") or {}).get("value")],
        ["H−(R_f) / ‖R_d‖∞", _rd(idx, "hminus_hinf_ratio")],
    ])
    L += _gains_section(d)
    L += _sizes_section(d.get("smallest_detectable"))
    small = {k: v for k, v in (d.get("matrices") or {}).items() if _entries(v) <= 36}
    if small:
        L += ["Design matrices:", ""]
        for k, v in small.items():
            L += _matrix_table(k, v)
    checks = [[k, v, describe_check(k)] for k, v in d["checks"].items() if not isinstance(v, dict | list)]
    if checks:
        L += ["Verification and existence numbers:", ""] + _table(["check", "value", "what it is"], checks)
    margins = [[k, len(v), min(v.values())] for k, v in d["checks"].items()
               if k.endswith("margins") and isinstance(v, dict) and v
               and all(isinstance(x, float | int) for x in v.values())]
    if margins:
        L += ["LMI eigenvalue margins after solving (λ_min of ±M over its scale, re-evaluated with numpy; "
              "≥ −1e-7 passes):", ""]
        L += _table(["record", "LMIs", "smallest margin"], margins)
    return L


def _threshold_section(th: dict) -> list[str]:
    L = ["## Evaluation and threshold", ""]
    L += [f"Evaluation function `{th['function']}` over a trailing window of {th['window']:g} s "
          f"({th['window_samples']} samples); threshold method `{th['method']}`: J_th = {th['value']:.6g}.", ""]
    L += [f"Basis: {th['basis']}.", ""]
    if th.get("parts"):
        L += _table(["disturbance", "bound", "gain γ", "γ·δ"],
                    [[p["disturbance"], f"{p['bound_kind']} ≤ {p['bound']:g}", _part_gain(p), p["contribution"]]
                     for p in th["parts"]])
    if th.get("far_per_run_target") is not None:
        L += [f"FAR target {th['far_target']:g} per {th['far_per']}: {th['far_per_run_target']:.4g} per run of "
              f"the simulated duration, {th['far_per_sample_target']:.4g} per evaluated sample "
              f"({th['far_relation']}).", ""]
    if th.get("far_interval_99"):
        lo, hi = th["far_interval_99"]
        L += [f"FAR target {th['far_target']:g}: 99 % interval of the FAR at this threshold "
              f"[{lo:.4g}, {hi:.4g}] from {th['runs']} independent runs.", ""]
    if th.get("numerical_floor"):
        L += [f"The computed threshold {th['computed']:.3g} is below the numerical floor "
              f"{th['numerical_floor']:.3g} (10 × the larger of the residual of the known input, zero in exact "
              "arithmetic, and the rounding level below); the floor is used.", ""]
    fl = th.get("floor")
    if fl:
        L += [f"Declared floor (evaluation.threshold.floor) {fl['declared']:.4g}: "
              + ("the floor applies, the computed threshold is below it." if fl["applied"]
                 else "the computed threshold applies, it is above the floor."), ""]
    if "rounding_level" in th and th["rounding_level"] is None:
        L += ["Rounding level of the residual: not available (the simulated signals are not finite).", ""]
    elif "rounding_level" in th:
        L += [f"Rounding level of the residual (what floating-point rounding alone gives J): "
              f"{th['rounding_level']:.3g}; the threshold is "
              + ("AT rounding level." if th["at_rounding_level"] else
                 f"{th['value'] / th['rounding_level']:.3g} times it." if th["rounding_level"] > 0 else
                 "above it."), ""]
    if th.get("warning"):
        L += [f"Warning: {th['warning']}.", ""]
    return L


def _assessment_section(a: dict, figures: dict) -> list[str]:
    L = ["## Assessment (Monte Carlo)", ""]
    L += [f"{a['runs']} runs, seed {a['seed']}. FAR per run (fault-free runs with an alarm) = {a['far']:.4g}; "
          f"FAR per sample (alarm samples / evaluated fault-free samples) = {a['sample_alarm_rate']:.3g}.", ""]
    fu = a.get("far_uncertain")
    if fu:
        L += [f"Under the declared {fu['uncertainty']} uncertainty: FAR = {fu['far']:.4g} over {fu['runs']} "
              f"fault-free runs spread over {fu['plants']} sampled plants (vertices first), nominal design and "
              "threshold" + (f"; {fu['unstable_plants']} of the sampled installations are unstable"
                             if fu.get("unstable_plants") else "")
              + (f"; {fu['diverged_runs']} runs overflow" if fu.get("diverged_runs") else "") + ".", ""]
    if a.get("plant") == "nonlinear":
        lin = a.get("linearisation") or {}
        L += ["Simulated plant: the nonlinear model (plant.nonlinear), with the linear design and its "
              f"threshold; linearisation at the operating point vs the spec's linear model: worst relative "
              f"mismatch {_fmt(lin.get('worst_relative'))}, equilibrium residual "
              f"{_fmt(lin.get('equilibrium_residual_norm'))}.", ""]
    rows = [[n, s["fault"], a["verdict"][n]["verdict"], s["fdr"], a["verdict"][n]["p_value"], s["delay_mean"],
             s["delay_median"], s["delay_p90"], s["alarm_before_onset"]] for n, s in a["scenarios"].items()]
    if rows:
        L += [f"FDR and delays over the runs whose alarm was off at the onset; p-value of the one-sided test "
              f"against the FAR (level {a['verdict_level']:g}); alarm before onset: share of all runs.", ""]
        L += _table(["scenario", "fault", "verdict", "FDR", "p-value", "mean delay [s]", "median [s]", "p90 [s]",
                     "alarm before onset"], rows)
    un = a.get("uncertainty") or {}
    if un.get("scenarios"):
        L += [f"Under the declared {un['uncertainty']} uncertainty, every fault scenario on the same {un['runs']} "
              f"runs and {un['plants']} sampled plants (nominal threshold and evaluation), against the nominal "
              "plant:", ""]
        L += _table(["scenario", "fault", "FDR nominal", "FDR uncertain", "FDR worst plant", "FDR median plant",
                     "verdict uncertain", "mean delay nominal [s]", "mean delay uncertain [s]", "p90 uncertain [s]"],
                    [[n, s["fault"], a["scenarios"].get(n, {}).get("fdr"), s["fdr"], s.get("fdr_min"),
                      s.get("fdr_median"), _sampled_words(un["verdict"][n]), a["scenarios"].get(n, {}).get("delay_mean"),
                      s["delay_mean"], s["delay_p90"]]
                     for n, s in un["scenarios"].items()])
        L += ["FDR uncertain: over all sampled runs; worst / median plant: the FDR of each sampled plant over its "
              "own runs, their minimum and median over the plants"
              + (f"; FAR over the model set weighted by the declared probabilities: {_fmt(un['far_weighted'])}"
                 if "far_weighted" in un else "") + ".", ""]
    if "rates" in figures:
        L += [f"![FAR and FDR]({figures['rates']})", ""]
    if "far_table" in figures:
        L += ["Run false alarm rate of the fault-free assessment runs against the threshold (empirical, from "
              "each run's maximum of J), and the threshold each FAR would need:", "",
              figures["far_table"], ""]
    if "far_curve" in figures:
        L += [f"![FAR against threshold]({figures['far_curve']})", ""]
    if "statistic" in figures:
        L += ["The fault-free statistic against the χ² distribution its threshold rests on:", "",
              f"![statistic histogram]({figures['statistic']})", ""]
    if "uncertainty_band" in figures or "uncertainty_gains" in figures or figures.get("uncertainty_table"):
        L += _uncertainty_section(figures)
    for name, fname in figures["scenarios"].items():
        L += [f"![evaluation, scenario {name}]({fname})", ""]
    iso = a.get("isolation")
    if iso:
        L += _isolation_section(iso, figures)
    return L


def _uncertainty_section(figures: dict) -> list[str]:
    """The design on plants sampled from the declared uncertainty: table of nominal vs worst, band and gains."""
    L = ["### Under the declared model uncertainty", "",
          "The design evaluated on 50 plants sampled from the uncertainty (vertices first for polytopes): "
          f"the evaluation function of a fault scenario without disturbance "
          f"({figures.get('uncertainty_band_scenario', 'the first additive one')}; the threshold as assessed), "
          "and the d → r gain "
          "of the exported generator composed with each sampled plant"
          + (f" ({figures['uncertainty_unstable']} sampled plants give an unstable composition)"
             if figures.get("uncertainty_unstable") else "") + ".", ""]
    rows = figures.get("uncertainty_table") or []
    if rows:
        L += ["Nominal against the worst of the 50 sampled plants (unstable compositions counted apart):", ""]
        L += _table(["generator", "‖R_d‖∞ nominal", "‖R_d‖∞ worst sampled", "H−(R_f) nominal",
                     "H−(R_f) worst sampled", "unstable"],
                    [[r["generator"], r["nominal_Rd"], r["worst_Rd"], r["nominal_Hminus"], r["worst_Hminus"],
                      r["unstable"]] for r in rows])
    for key in ("uncertainty_band", "uncertainty_gains"):
        if key in figures:
            L += [f"![{key}]({figures[key]})", ""]
    return L


def anchor(title: str) -> str:
    """The link target of a heading, as GitHub and report.html make it: lower case, punctuation dropped, spaces → -."""
    return re.sub(r"[^\w\- ]", "", title.strip().lower()).replace(" ", "-")


def _contents(lines: list[str]) -> list[str]:
    """The table of contents: a link to every section (## heading) of the report."""
    titles = [line[3:].strip() for line in lines if line.startswith("## ")]
    return ["**Contents**", ""] + [f"- [{t}](#{anchor(t)})" for t in titles] + [""] if titles else []


def _summary_box(result: dict) -> list[str]:
    """The box that opens the report: requirement status, design, threshold, FAR and the scenarios detected."""
    from fdi_cli.report.status import requirement_status

    d, th, a = result["design"], result.get("threshold"), result.get("assessment")
    box = [f"**Requirements: {requirement_status(result)}.**",
           f"Design `{d['method']}`: order {d['order']}, {d['domain']}, {'stable' if d['stable'] else 'UNSTABLE'}"
           + (f"; threshold ({th['method']}, {th['function']} over {_fmt(th['window'])} s) J_th = {_fmt(th['value'])}"
              if th else "") + "."]
    if a:
        fu = a.get("far_uncertain")
        detected = [n for n, v in a["verdict"].items() if v["verdict"] == "detected"]
        uv = (a.get("uncertainty") or {}).get("verdict") or {}
        on_sampled = [n for n, v in uv.items() if v["verdict"] == "detected"]
        partly = [f"{n} {v['over_plants']}" for n, v in uv.items()
                  if v["verdict"] != "detected" and v.get("plants_detected")]
        box.append(f"Assessment: {a['runs']} runs, FAR {_fmt(a['far'])}"
                   + (f" ({_fmt(fu['far'])} on {fu['plants']} sampled plants)" if fu else "")
                   + f"; {len(detected)} of {len(a['verdict'])} fault scenarios detected on the nominal plant"
                   + (f" ({', '.join(detected)})" if detected else "")
                   + (f", {len(on_sampled)} on every sampled plant" + (f" ({', '.join(on_sampled)})" if on_sampled else "")
                      if uv else "") + (f"; {'; '.join(partly)}" if partly else "") + ".")
    if result["warnings"]:
        box.append(f"{len(result['warnings'])} warning{'s' if len(result['warnings']) > 1 else ''}: "
                   "see [Warnings](#warnings).")
    return [f"> {line}  " for line in box[:-1]] + [f"> {box[-1]}", ""]  # two spaces: a line break in Markdown


def _gains_section(d: dict) -> list[str]:
    """The per-fault gains of a design: in the plant's units (of the residual as exported) and scale-free."""
    from fdi_cli.design.scaling import describe
    from fdi_cli.numerics.defaults import defaults

    idx = d["indices"]
    L = _table(["fault", "‖R_f‖∞", "DC gain", "relative transfer (scale-free)", "sensitive"],
               [[f, _fault_gain(v, "hinf"), _fault_gain(v, "dc_gain"), v.get("relative_transfer"),
                 idx["sensitive_to"][f]]
                for f, v in idx["faults"].items()])
    L += ["Gains in the plant's units: r (as exported) per unit of the fault, ‖R_f‖∞ the peak over frequency "
          "(≥ the DC gain), DC gain at s = 0 (z = 1). Scale-free: the relative transfer ‖R_f(p)‖ / "
          "‖|R_y(p)| |G_yf(p)|‖, the largest over test points p, the fault's transfer to r relative to its "
          "uncancelled terms (the plant's own fault transfer G_yf times the generator's |R_y|): independent of "
          "the units of f and r and of the scaling, ≈ 1 without cancellation, ≤ "
          f"{defaults['sensitivity_rtol']:g} a numerical cancellation (not sensitive). H−(R_f) of the fault "
          "block is inf over ω of the smallest of min(n_r, k_f) singular values of [R_f1 … R_fk]; with more faults "
          "than residuals it is not a bound on a single fault's gain.", ""]
    line = describe(d.get("scaling"))
    return L + ([line, ""] if line else [])


def _selection_section(sel: dict | None) -> list[str]:
    """The objective-driven default design: every candidate's assessment and why the winner won."""
    if not sel:
        return []
    from fdi_cli.report.status import selection_counts

    how = (f"; {sel['screening_rule']}" if sel.get("screening_rule") else
           f" and assessed on the spec's scenarios with {sel['runs']} runs each (same seed and threshold rule); "
           f"ranking: {sel['rule']}")
    L = [f"No method named in the spec: {len(sel['candidates'])} candidate methods (cheap and moderate cost"
         + (", expensive too" if sel["include_expensive"] else "") + f") designed with default options{how}. "
         f"Candidates: {selection_counts(sel)}. The winner, **{sel['winner']}**, {sel['reason']}; it is assessed "
         "below with the full runs.", ""]
    rows = [[r.get("rank", "–"), r["method"], r["cost"], _screening_cell(r.get("screening")), r.get("requirements_met"),
             r.get("failed_requirements"), r.get("detected"), r.get("mean_fdr"), r.get("median_delay"), r.get("far"),
             r.get("far_sampled"), "" if r["status"] == "assessed" else r["status"]] for r in sel["candidates"]]
    return L + _table(["rank", "method", "cost", "screening: faults seen, max_ω ‖R_f‖ / max_ω ‖R_d‖", "requirements met",
                       "failed", "detected", "mean FDR", "median delay [s]", "FAR", "FAR sampled", "not assessed"],
                      rows)


def _screening_cell(ix: dict | None) -> str:
    """A candidate's screening index in the selection table: scenario faults seen, then the ratio or R_d = 0."""
    if not ix:
        return "–"
    from fdi_cli.numfmt import sig

    ratio = "R_d = 0" if ix["decoupled"] else ("–" if ix["ratio"] is None else sig(ix["ratio"]))
    return f"{ix['sensitive']}, {ratio}"


def _constant_size(entry: dict | None):
    """The opening table's entry: the smallest detectable constant size, or why there is none."""
    if entry is None:
        return "–"
    if entry.get("constant") is not None:
        return entry["constant"]
    return "none: R_f(0) = 0" if "R_f(0) = 0" in (entry.get("reason") or "") else "not available"


def _sizes_section(sizes: dict | None) -> list[str]:
    """Smallest detectable fault sizes of one design (fdi_cli.evaluation.detectable)."""
    if not sizes:
        return []
    rows = []
    for f, v in sizes.items():
        sine = v.get("sinusoidal") or {}
        step = v.get("step") or {}
        rows.append([f, v.get("constant"), step.get("magnitude"), step.get("after"), sine.get("magnitude"),
                     sine.get("frequency"), v.get("reason") or ""])
    rule = next(iter(sizes.values()))["rule"]
    return (["Smallest fault sizes the threshold guarantees to detect — " + rule + ".", ""]
            + _table(["fault", "constant (steady state)", "step", "step detected after [s]", "sinusoidal amplitude",
                      "at [Hz]", "no constant size because"], rows))


def _isolation_section(iso: dict, figures: dict) -> list[str]:
    """Fault isolation by a residual bank (Ding 2008, Ch. 13): signature table, logic, confusion."""
    L = ["## Fault isolation", ""]
    if "signatures" in figures:
        L += [f"![fault signature table]({figures['signatures']})", ""]
    L += [f"- {line}" for line in iso.get("logic") or []] + [""]
    L += [f"Per-group thresholds: {', '.join(f'{t:.4g}' for t in iso['thresholds'])}.", ""]
    cm = iso.get("confusion_matrix") or {}
    rows = cm.get("rows") or []
    cols = cm.get("columns") or []
    if rows and cols:
        L += _table(["injected \\ decided"] + list(cols),
                    [[r] + [cm["rates"][i][j] for j in range(len(cols))] for i, r in enumerate(rows)])
    rows = [[n, s["fault"], s["detection"]["verdict"], s["detection"]["fdr"], s["rates"]["correct"], s["rates"]["wrong"],
             s["rates"]["ambiguous"], s["rates"]["missed"], s.get("isolation_delay_mean")]
            for n, s in iso.get("scenarios", {}).items() if "skipped" not in s]
    if rows:
        L += [f"Detection by the bank (any group alarming; false alarms: "
              f"{iso['fault_free']['false_alarm_rate']:.3g} of the fault-free runs), then the isolation decisions:", ""]
        L += _table(["scenario", "fault", "bank verdict", "bank FDR", "correct", "wrong", "ambiguous", "missed",
                     "mean isolation delay [s]"], rows)
    if "residual_grid" in figures:
        L += [f"![residual groups per scenario]({figures['residual_grid']})", ""]
    return L


def _comparison_entry(r: dict | None) -> str:
    """One method's ‖r_f‖₂ / J_th in the comparison table; J_th = 0 (exact decoupling of d) has no ratio: ∞ when the
    fault reaches the residual, – when it does not (or the method has no result)."""
    if r is None:
        return "–"
    star = " *" if r["detected_for_all_d"] else ""
    if r["margin"] is None:
        return f"∞{star}" if r["detected"] else "–"
    return f"{r['margin']:.3g}{star}"


def _comparison_section(cmp: dict) -> list[str]:
    """Ding 2008, Sec. 12.2.4: every applicable method at the same norm-based FAR; per test fault,
    ‖r_f‖₂ / J_th (> 1: detected without disturbance; * detected for every admissible d)."""
    methods = [m for m, v in cmp["methods"].items() if v.get("applies")]
    L = ["## Methods at the same FAR (integrated design, Ch. 12)", "",
         f"Norm-based FAR {cmp['far']:g}, disturbance bound δ_d = {cmp['delta_d']:.4g}; entries are ‖r_f‖₂ / J_th "
         "for a unit-energy test fault (> 1: detected; * also detected for every admissible d; ∞: J_th = 0, the "
         "design decouples d exactly, and the fault reaches the residual).", ""]
    rows = []
    for fault, fr in cmp["faults"].items():
        row = [fault]
        for m in methods:
            row.append(_comparison_entry(fr["results"].get(m)))
        rows.append(row)
    L += _table(["fault"] + methods, rows)
    skipped = [f"{m} ({v['reason']})" for m, v in cmp["methods"].items() if not v.get("applies")]
    if skipped:
        L += ["Not applicable: " + "; ".join(skipped) + ".", ""]
    return L

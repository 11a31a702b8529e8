"""Console text of the commands' results: pure functions from a result dictionary to the lines ``fdi design``,
``fdi monitor`` and ``fdi sweep`` print (the JSON and the report carry the same numbers in full)."""

from __future__ import annotations


def design_summary(result: dict) -> str:
    """The console lines of ``fdi design``: method, selection, requirements, warnings, threshold, FAR and the
    verdict per scenario (on the sampled plants too, under a declared uncertainty)."""
    from fdi_cli.report.status import requirement_status

    lines = []
    d = result["design"]
    lines.append(f"{result['spec']}: method {d['method']} (order {d['order']}, {d['domain']}, "
                 f"{'stable' if d['stable'] else 'UNSTABLE'})")
    sel = result.get("design_selection")
    if sel:
        from fdi_cli.report.status import selection_counts

        lines.append(f"  design selection: '{sel['winner']}' of {len(sel['candidates'])} candidates "
                     f"({selection_counts(sel)}): {sel['reason']}")
    lines.append(f"  requirements: {requirement_status(result)}")
    for w in result["warnings"]:
        lines.append(f"  warning: {w}")
    th = result.get("threshold")
    if th:
        lines.append(f"  threshold ({th['method']}, {th['function']}, window {th['window']:g} s): {th['value']:.6g}")
    a = result.get("assessment")
    if a:
        fu = a.get("far_uncertain")
        lines.append(f"  FAR {a['far']:.4g} over {a['runs']} runs (seed {a['seed']})"
                     + (f", {fu['far']:.4g} on {fu['plants']} sampled plants" if fu else "")
                     + f"; verdicts at level {a['verdict_level']:g}"
                     + (" (nominal plant; over the sampled plants detected only when every sampled plant detects)"
                        if (a.get("uncertainty") or {}).get("verdict") else ""))
        sizes = d.get("smallest_detectable") or {}
        un = a.get("uncertainty") or {}
        for name, v in a["verdict"].items():
            delay = "–" if v["median_delay"] is None else f"{v['median_delay']:.4g} s"
            onset = f", {v['runs_in_alarm_at_onset']} in alarm at onset" if v["runs_in_alarm_at_onset"] else ""
            size = sizes.get(a["scenarios"][name]["fault"]) or {}
            sure = [f"{what} {x:.3g}" for what, x in
                    (("step", (size.get("step") or {}).get("magnitude")), ("constant", size.get("constant")))
                    if x is not None]
            smallest = f"  guaranteed from: {', '.join(sure)}" if sure else ""
            uv = (un.get("verdict") or {}).get(name)
            sampled = f"; {_over_plants(uv)}" if uv else ""
            lines.append(f"  {name:<28} {v['verdict']:<29} FDR {v['fdr']:.4g}  median delay {delay}{onset}{smallest}"
                         + sampled)
    return "\n".join(lines)


def _over_plants(v: dict) -> str:
    """A scenario's verdict over the sampled plants in words, with the pooled FDR (verdict entries of an older
    result.json, without ``over_plants``: the pooled verdict)."""
    words = v.get("over_plants") or f"{v['verdict']} on the sampled plants (pooled)"
    return f"{words}, pooled FDR {v['fdr']:.4g}"


def sweep_text(head: list[str], lines: list[list]) -> str:
    """The sweep table on the console, tab-separated, numbers to 4 significant digits (sweep.csv keeps them all)."""
    from fdi_cli.numfmt import sig

    def cell(x):
        return "" if x is None else sig(x) if isinstance(x, float) else str(x)

    return "\n".join("\t".join(cell(x) for x in row) for row in [head, *lines])


def monitor_text(summary: dict) -> str:
    """The console lines of ``fdi monitor``: what was read and written, the threshold, the alarms."""
    from fdi_cli.numfmt import sig

    th = summary["threshold"]
    how = ", ".join(str(th[k]) for k in ("method", "function") if th.get(k)) + (
        f", window {sig(th['window'])} s" if th.get("window") else "")
    first = summary["first_alarm_time"]
    alarms = (f"alarm in {summary['alarm_samples']} of {summary['samples']} samples, first at t = {sig(first)} s"
              if first is not None else f"no alarm in {summary['samples']} samples")
    return (f"{summary['spec']}: {summary['data']} → {summary['output']}"
            + (" (generator ZOH-discretised at ts)" if summary["generator_discretised"] else "")
            + f"\n  threshold ({how or 'given'}): {sig(th['value'])}\n  {alarms}")

"""Monte Carlo assessment of fault isolation (Ding 2008, Ch. 13 decision logic).

Pure functions on alarm arrays:

* :func:`group_alarms` — per-group evaluation J_g(k) against the group's threshold;
* :func:`confusion` — the isolation confusion matrix of one set of runs with a known injected fault:
  rates of correct, wrong, ambiguous, no-match and missed isolations, and isolation delays;
* :func:`confusion_matrix` — all scenarios together (rows = injected faults, columns = decisions);
* :func:`assess_bank` — the pipeline hook: per-group thresholds, scenario simulation and the
  isolation statistics, for a generator that declares ``groups`` and ``signatures``.

Outcome classes of one run with injected fault f (single-fault scenarios):

* ``correct``   — the decision is unique and names exactly {f};
* ``wrong``     — unique, but another fault set;
* ``ambiguous`` — several hypotheses match (``ambiguous_with_true`` counts those containing {f});
* ``no_match``  — groups fired in a pattern the table does not explain;
* ``missed``    — no group fired after the onset.
"""

from __future__ import annotations

import math

import numpy as np

from fdi_cli.isolation.decision import AMBIGUOUS, NO_FAULT, NONE, UNIQUE, SignatureTable, isolate_runs

OUTCOMES = ("correct", "wrong", "ambiguous", "no_match", "missed")


def group_alarms(r: np.ndarray, groups, thresholds, evaluate_fn) -> np.ndarray:
    """Alarms per residual group, shape (runs, N, G).

    r : (runs, N, n_r) residuals; groups : tuples of residual indices; thresholds : one scalar or (N,)
    series per group; evaluate_fn : J = evaluate_fn(r_group) with shape (runs, N).
    """
    r = np.asarray(r)
    if r.ndim == 2:
        r = r[None]
    out = np.zeros((r.shape[0], r.shape[1], len(groups)), bool)
    for g, (idx, th) in enumerate(zip(groups, thresholds)):
        J = evaluate_fn(r[:, :, list(idx)])
        out[:, :, g] = J > np.asarray(th)
    return out


def confusion(alarms: np.ndarray, table: SignatureTable, injected: str | tuple[str, ...], t: np.ndarray,
              start: float, max_faults: int = 1) -> dict:
    """Isolation statistics of runs with fault(s) ``injected`` from time ``start`` [s].

    alarms : (runs, N, G) group alarms. Alarms before the onset are ignored for the decision and
    reported as ``alarm_before_onset``. Delays [s] are isolation time − onset over correct runs.
    """
    a = np.asarray(alarms, dtype=bool)
    runs = a.shape[0]
    truth = tuple(sorted((injected,) if isinstance(injected, str) else tuple(injected)))
    k0 = int(np.searchsorted(t, start - 1e-12))
    traces = isolate_runs(a, table, max_faults, k0)
    counts = dict.fromkeys(OUTCOMES, 0)
    decided: dict[str, int] = {}
    delays, det_delays = [], []
    amb_true = 0
    for tr in traces:
        st = tr.final.status
        if tr.first_alarm_index is not None:
            det_delays.append(float(t[tr.first_alarm_index] - start))
        if st == NO_FAULT:
            counts["missed"] += 1
            key = "none fired"
        elif st == UNIQUE:
            got = tuple(sorted(tr.final.isolated))
            key = "+".join(tr.final.isolated)
            if got == truth:
                counts["correct"] += 1
                delays.append(float(t[tr.isolation_index] - start))
            else:
                counts["wrong"] += 1
        elif st == AMBIGUOUS:
            counts["ambiguous"] += 1
            key = "ambiguous"
            if any(tuple(sorted(c)) == truth for c in tr.final.candidates):
                amb_true += 1
        else:
            assert st == NONE
            counts["no_match"] += 1
            key = "no match"
        decided[key] = decided.get(key, 0) + 1
    rates = {k: v / runs if runs else math.nan for k, v in counts.items()}
    out = {"injected": "+".join(truth), "runs": runs, "counts": counts, "rates": rates,
           "ambiguous_with_true": amb_true, "decisions": decided,
           "alarm_before_onset": float(a[:, :k0].any(axis=(1, 2)).mean()) if k0 and runs else 0.0}
    out.update(_delay_stats(delays, "isolation_delay"))
    out.update(_delay_stats(det_delays, "detection_delay"))
    return out


def _delay_stats(d, name):
    if not d:
        return {f"{name}_mean": None, f"{name}_median": None, f"{name}_max": None}
    d = np.asarray(d)
    return {f"{name}_mean": float(d.mean()), f"{name}_median": float(np.median(d)), f"{name}_max": float(d.max())}


def false_isolation(alarms: np.ndarray, table: SignatureTable, max_faults: int = 1) -> dict:
    """Fault-free runs: the rate of runs with any alarm and the decisions they would produce."""
    a = np.asarray(alarms, dtype=bool)
    traces = isolate_runs(a, table, max_faults, 0)
    dec: dict[str, int] = {}
    for tr in traces:
        key = {NO_FAULT: "no fault", UNIQUE: "+".join(tr.final.isolated or ()), AMBIGUOUS: "ambiguous",
               NONE: "no match"}[tr.final.status]
        dec[key] = dec.get(key, 0) + 1
    runs = a.shape[0]
    return {"runs": runs, "false_alarm_rate": float(a.any(axis=(1, 2)).mean()) if runs else math.nan,
            "decisions": dec}


def confusion_matrix(results: list[dict], faults) -> dict:
    """Rows = injected faults (merged over their scenarios), columns = decided fault / ambiguous /
    no match / missed; entries are rates (row-normalised)."""
    faults = list(faults)
    cols = faults + ["ambiguous", "no match", "none fired"]
    rows, labels = [], []
    for f in faults:
        mine = [r for r in results if r["injected"] == f]
        if not mine:
            continue
        total = sum(r["runs"] for r in mine)
        row = []
        for c in cols:
            row.append(sum(r["decisions"].get(c, 0) for r in mine) / total if total else math.nan)
        rows.append(row)
        labels.append(f)
    return {"rows": labels, "columns": cols, "rates": rows}


# ---- thresholds per group -----------------------------------------------------------------------

def group_form(form, idx):
    """The internal form restricted to residual rows ``idx`` (for per-group norm thresholds)."""
    from fdi_cli.model.internal import InternalForm

    return InternalForm(form.system.rows(list(idx)), form.slices)


def norm_group_thresholds(form, plant, groups, function: str, window_measure: float) -> list[float]:
    """Norm-based threshold (Ding 2008, Sec. 9.4–9.6) of every group's d → r_g transfer."""
    from fdi_cli.evaluation.norm.nominal import norm_threshold

    return [float(norm_threshold(group_form(form, g), plant, function, window_measure)["value"]) for g in groups]


def quantile_group_thresholds(r_fault_free: np.ndarray, groups, evaluate_fn, far: float,
                              far_per: str = "run") -> list[dict]:
    """Empirical thresholds from fault-free runs, the FAR split over the groups (Bonferroni: α/G each,
    so the bank's FAR is ≤ α); per run (quantile of each run's maximum) or, ``far_per`` sample, per sample
    (quantile of every evaluated sample pooled)."""
    from fdi_cli.evaluation.norm.nominal import quantile_threshold

    G = max(len(groups), 1)
    out = []
    for g in groups:
        J = evaluate_fn(np.asarray(r_fault_free)[:, :, list(g)])
        out.append(quantile_threshold(J.ravel() if far_per == "sample" else J.max(axis=1), far / G))
    return out


# ---- pipeline hook ---------------------------------------------------------------------------------

def bank_table(generator) -> SignatureTable | None:
    """The signature table a bank declares (None if the generator is not a bank)."""
    if not generator.groups or not generator.signatures:
        return None
    names = tuple("r[" + ",".join(str(i + 1) for i in g) + "]" if len(g) > 1 else generator.residuals[g[0]]
                  for g in generator.groups)
    return SignatureTable.from_signatures(generator.signatures, names)


def assess_bank(spec, outcome, setup, base, asm, exo, threshold_for_group, max_faults: int = 1,
                runs_by_scenario: dict | None = None) -> dict | None:
    """Isolation assessment of a residual bank, for :func:`fdi_cli.pipeline.assess`.

    Parameters
    ----------
    spec : Spec
    outcome : DesignOutcome (its generator declares ``groups`` and ``signatures``)
    setup, base, asm, exo : as in ``pipeline.assess`` (``fault_free_runs(setup, stream=1)``)
    threshold_for_group : callable (group index, residual indices) → threshold (scalar or (N,) series)
    max_faults : the number of simultaneous faults the hypotheses allow (scenarios inject one)
    runs_by_scenario : scenario name → Runs already simulated by the caller (not simulated again)

    Returns None when the generator is not a bank; else a dict with the signature table, the logic
    in words, per-group thresholds, the fault-free false-isolation statistics, per-scenario
    isolation statistics with the bank's detection verdict (any group alarming;
    :func:`fdi_cli.simulate.montecarlo.detection_verdict` against the bank's fault-free alarms) and the
    confusion matrix.
    """
    from fdi_cli.evaluation.functions import evaluate
    from fdi_cli.isolation.decision import indistinguishable, isolable_faults, logic_in_words
    from fdi_cli.simulate.montecarlo import (
        detection_statistics,
        detection_verdict,
        far_statistics,
        scenario_runs,
        window_samples,
    )

    gen = outcome.result.generator
    table = bank_table(gen)
    if table is None:
        return None
    ev = spec.evaluation
    nw = window_samples(ev.get("window"), setup.ts)
    ev_opts = ev.get("options") or {}

    def J_of(r):
        return evaluate(r, ev["function"], nw, ev_opts)

    groups = gen.groups
    ths = [threshold_for_group(i, g) for i, g in enumerate(groups)]
    a0 = group_alarms(base.r, groups, ths, J_of)
    res = {"signature_table": table.to_dict(), "max_faults": max_faults,
           "logic": logic_in_words(table, max_faults),
           "isolable": isolable_faults(table),
           "indistinguishable": [[list(h) for h in cls] for cls in indistinguishable(table, max_faults)],
           "thresholds": [float(np.max(th)) for th in ths],
           "fault_free": false_isolation(a0, table, max_faults), "scenarios": {}}
    results = []
    far_bank = far_statistics(a0.any(axis=2))
    sensitive = outcome.result.indices.get("sensitive_to", {})
    for sc in (spec.simulation or {}).get("scenarios") or []:
        if sc["fault"] not in table.faults:
            res["scenarios"][sc["name"]] = {"fault": sc["fault"], "skipped": "fault not in the signature table"}
            continue
        runs_sc = (runs_by_scenario or {}).get(sc["name"]) or scenario_runs(setup, sc, base, asm, exo)
        a = group_alarms(runs_sc.r, groups, ths, J_of)
        st = confusion(a, table, sc["fault"], base.t, sc["start"], max_faults)
        det = detection_statistics(a.any(axis=2), base.t, sc["start"])
        res["scenarios"][sc["name"]] = {"fault": sc["fault"], **st,
                                        "detection": detection_verdict(det, far_bank, sensitive.get(sc["fault"], True))}
        results.append(st)
    res["confusion_matrix"] = confusion_matrix(results, table.faults)
    return res


__all__ = ["OUTCOMES", "assess_bank", "bank_table", "confusion", "confusion_matrix", "false_isolation",
           "group_alarms", "group_form", "norm_group_thresholds", "quantile_group_thresholds"]

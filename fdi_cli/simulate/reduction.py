"""Mergeable summaries of Monte Carlo alarms: FAR and detection statistics from integer counts.

The statistics of :mod:`fdi_cli.simulate.montecarlo` (FAR, FDR, detection delays) are functions of integer
counts: runs with a false alarm, alarmed samples, and the histogram of the first alarm's sample index after a
fault onset (a delay is a whole number of samples). Counts of disjoint sets of runs add, so a Monte Carlo split
into chunks, on any number of workers, gives exactly the statistics of one pass over all runs, and the memory a
pass needs is the histogram (one integer per sample), not the runs. The largest per-run maxima of J are kept as
exact order statistics (:func:`merge_top`), enough for an empirical threshold quantile.

Delay quantiles interpolate linearly between order statistics (numpy's default ``linear`` method); the median
is the 0.5 quantile.
"""

from __future__ import annotations

import numpy as np


def far_counts(alarm: np.ndarray) -> dict:
    """Counts of the fault-free alarm matrix ``alarm`` (runs, N): runs, runs with any alarm, alarmed samples."""
    return {"runs": int(alarm.shape[0]), "false_alarm_runs": int(alarm.any(axis=1).sum()),
            "alarm_samples": int(alarm.sum()), "samples": int(alarm.size)}


def onset_index(t: np.ndarray, start: float) -> int:
    """The first sample at or after the fault onset ``start``."""
    return int(np.searchsorted(t, start - 1e-12))


def detection_counts(alarm: np.ndarray, k0: int) -> dict:
    """Counts of one fault scenario's alarm matrix (runs, N) with the onset at sample ``k0``: the runs whose alarm
    is on at the last sample before the onset are left out of the detection (``in_alarm``); ``first`` is the
    histogram of the first alarm's sample index after the onset (length N − k0) over the other runs."""
    in_alarm = alarm[:, k0 - 1] if k0 else np.zeros(alarm.shape[0], bool)
    after = alarm[~in_alarm, k0:]
    detected = after.any(axis=1)
    first = np.bincount(np.argmax(after, axis=1)[detected], minlength=alarm.shape[1] - k0)
    return {"runs": int(alarm.shape[0]), "counted": int(after.shape[0]), "in_alarm": int(in_alarm.sum()),
            "before_onset": int(alarm[:, :k0].any(axis=1).sum()) if k0 else 0, "first": first.astype(np.int64)}


def merge_counts(a: dict, b: dict) -> dict:
    """The counts of two disjoint sets of runs (integers and histograms add)."""
    return {k: a[k] + b[k] for k in a}


def far_from_counts(c: dict) -> dict:
    """FAR (share of runs with any alarm) and the per-sample alarm rate from :func:`far_counts`."""
    runs = c["runs"]
    return {"far": c["false_alarm_runs"] / runs if runs else 0.0, "false_alarm_runs": c["false_alarm_runs"],
            "runs": runs, "sample_alarm_rate": c["alarm_samples"] / c["samples"] if c["samples"] else 0.0}


def _quantile(values: np.ndarray, counts: np.ndarray, q: float) -> float:
    """The q-quantile (linear interpolation between order statistics) of ``values`` repeated ``counts`` times."""
    n = int(counts.sum())
    pos = q * (n - 1)
    lo = int(np.floor(pos))
    frac = pos - lo
    cum = np.cumsum(counts)
    a = float(values[np.searchsorted(cum, lo + 1)])
    b = float(values[np.searchsorted(cum, min(lo + 2, n))])
    return a + (b - a) * frac


def detection_from_counts(c: dict, t: np.ndarray, k0: int, start: float) -> dict:
    """FDR and delay distribution [s] of one scenario from :func:`detection_counts` (the keys of
    :func:`fdi_cli.simulate.montecarlo.detection_statistics`)."""
    first = c["first"]
    detected = int(first.sum())
    counted = c["counted"]
    stats = {"fdr": detected / counted if counted else 0.0, "detected_runs": detected, "runs": c["runs"],
             "runs_counted": counted, "runs_in_alarm_at_onset": c["in_alarm"],
             "alarm_before_onset": c["before_onset"] / c["runs"] if k0 and c["runs"] else 0.0}
    if detected:
        delays = t[k0:] - start
        hit = first > 0
        stats.update({"delay_mean": float(np.dot(first[hit], delays[hit]) / detected),
                      "delay_median": _quantile(delays, first, 0.5), "delay_p90": _quantile(delays, first, 0.9),
                      "delay_max": float(delays[np.flatnonzero(hit)[-1]])})
    else:
        stats.update({"delay_mean": None, "delay_median": None, "delay_p90": None, "delay_max": None})
    return stats


def merge_top(a: np.ndarray, b: np.ndarray, k: int) -> np.ndarray:
    """The ``k`` largest of two arrays of values, in decreasing order (exact order statistics)."""
    both = np.concatenate([a, b])
    if both.size > k:
        both = np.partition(both, both.size - k)[both.size - k:]
    return np.sort(both)[::-1]


def top_needed(runs: int, far: float) -> int:
    """How many of the largest run maxima :func:`threshold_order_statistic` needs for ``runs`` runs."""
    return max(1, runs - int(np.ceil((1 - far) * (runs + 1))) + 1)


def threshold_order_statistic(top: np.ndarray, runs: int, far: float) -> float:
    """The empirical threshold for a target FAR from the ``top`` largest run maxima (decreasing) of ``runs`` runs:
    the ⌈(1 − far)(runs + 1)⌉-th smallest run maximum, the order statistic of
    :func:`fdi_cli.evaluation.norm.nominal.quantile_threshold` (P(run max > J_th) ≤ far for exchangeable runs).
    Exact when ``top`` holds at least :func:`top_needed` values (:func:`merge_top` with that k).

    Raises
    ------
    ValueError
        ``top`` holds fewer order statistics than needed, or the runs are too few for ``far``
        (a programming error of the caller: it sizes both).
    """
    k = int(np.ceil((1 - far) * (runs + 1)))
    if k > runs or top.size < runs - k + 1:
        # programming error: the caller sizes both (see Raises)
        raise ValueError(f"threshold_order_statistic: {top.size} of {runs} run maxima kept, order statistic {k}")
    return float(top[runs - k])

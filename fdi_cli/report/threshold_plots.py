"""Threshold plots (Ding 2008, Figs 9.2–9.9, 10.2–10.3, 11.2–11.6; Tables 11.1–11.2).

Plot functions only (the lead wires them into the report): Agg backend, labelled axes with units, each
returns the written path. matplotlib and scipy are imported inside the functions.

* :func:`plot_evaluation` — J(t) with the constant and/or adaptive threshold and the fault onset;
* :func:`plot_statistic_histogram` — the fault-free statistic's histogram against its theoretical density
  (χ², noncentral χ², or a weighted sum of χ²(1) given by its λ's);
* :func:`far_threshold_tables` — FAR-vs-threshold and threshold-vs-FAR tables (Markdown), from samples
  of the fault-free run maximum or from a distribution's survival function;
* :func:`plot_far_curve` — FAR(J_th) curve with the chosen threshold;
* :func:`basis_text` — the bound or distribution each threshold rests on, one line for the report.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.report.plots import agg_pyplot, outside_legend, save_figure


def plot_evaluation(path, t, J, threshold=None, adaptive=None, onset=None, unit="s", j_label="J",
                    title=None) -> str:
    plt = agg_pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.2))
    ax.plot(t, J, lw=1, label=f"{j_label}(t)")
    if threshold is not None:
        ax.axhline(float(threshold), color="r", ls="--", lw=1, label="constant threshold")
    if adaptive is not None:
        ax.plot(t, np.broadcast_to(adaptive, np.shape(t)), color="m", lw=1, label="threshold generator J_th(t)")
    if onset is not None:
        ax.axvline(onset, color="k", ls=":", lw=1, label="fault onset")
    ax.set_xlabel(f"time [{unit}]")
    ax.set_ylabel(f"{j_label} [residual units]")
    ax.legend(loc="upper left", fontsize=8)
    if title:
        ax.set_title(title)
    return save_figure(fig, path, dpi=110)


def _density(x, dist: dict):
    from scipy.stats import chi2, ncx2

    if dist.get("lambdas") is not None:  # weighted sum of χ²(1): density by numerical differentiation of Imhof
        from fdi_cli.evaluation.statistical.chi2 import gchi2_sf

        lam = np.asarray(dist["lambdas"], float)
        sf = np.array([gchi2_sf(v, lam) for v in x])
        return -np.gradient(sf, x)
    scale = float(dist.get("scale", 1.0))
    if dist.get("nc"):
        return ncx2.pdf(x / scale, dist["dof"], dist["nc"]) / scale
    return chi2.pdf(x / scale, dist["dof"]) / scale


def plot_statistic_histogram(path, samples, dist: dict, threshold=None, label="fault-free statistic") -> str:
    """``dist``: {"dof", "nc"?, "scale"?} or {"lambdas"}; ``samples``: fault-free statistic values."""
    plt = agg_pyplot()
    x = np.asarray(samples, float).ravel()
    fig, ax = plt.subplots(figsize=(6, 3.2))
    ax.hist(x, bins=60, density=True, alpha=0.5, label=f"{label} ({x.size} samples)")
    grid = np.linspace(max(x.min(), 1e-9), x.max(), 200)
    ax.plot(grid, _density(grid, dist), "k", lw=1.2, label="theoretical density")
    if threshold is not None:
        ax.axvline(threshold, color="r", ls="--", label="threshold")
    ax.set_xlabel("statistic value [-]")
    ax.set_ylabel("probability density [1/unit]")
    ax.legend(fontsize=8)
    return save_figure(fig, path, dpi=110)


def far_curve(samples=None, thresholds=None, sf=None):
    """FAR(J_th): empirical from samples (fraction above) or from a survival function ``sf``."""
    th = np.asarray(thresholds, float)
    if sf is not None:
        return th, np.array([float(sf(v)) for v in th])
    x = np.sort(np.asarray(samples, float))
    return th, 1.0 - np.searchsorted(x, th, side="right") / x.size


def far_threshold_tables(samples=None, thresholds=None, fars=(0.1, 0.05, 0.02, 0.01), sf=None, isf=None) -> str:
    """Markdown: FAR vs threshold (Table 11.1 style) and threshold vs FAR (Table 11.2 style)."""
    th, far = far_curve(samples, thresholds, sf)
    lines = ["| J_th | " + " | ".join(f"{v:.4g}" for v in th) + " |", "|---|" + "---|" * th.size,
             "| FAR (%) | " + " | ".join(f"{100 * v:.2f}" for v in far) + " |", ""]
    if isf is not None:
        vals = [float(isf(a)) for a in fars]
    else:
        x = np.sort(np.asarray(samples, float))
        vals = [float(x[min(int(np.ceil((1 - a) * x.size)) - 1, x.size - 1)]) for a in fars]
    lines += ["| FAR_a (%) | " + " | ".join(f"{100 * a:g}" for a in fars) + " |", "|---|" + "---|" * len(fars),
              "| J_th | " + " | ".join(f"{v:.4g}" for v in vals) + " |"]
    return "\n".join(lines)


def plot_far_curve(path, thresholds, far, chosen=None, target=None, adaptive=None, runs=None, run_max=None) -> str:
    """FAR(J_th) of a constant threshold from the fault-free run maxima, with the chosen threshold: ``chosen`` a
    constant J_th (a vertical line), or ``adaptive`` = (min, max, FAR) of a time-varying J_th(t) (its range marked,
    with the FAR of the runs against it: the curve is that of constant thresholds). ``runs``: the number of runs and
    ``run_max`` = (smallest, largest) of their maxima of J, named on the plot when they lie within 1 % of each other
    (the curve is then one step)."""
    plt = agg_pyplot()
    fig, ax = plt.subplots(figsize=(8, 3.2))
    th, far = np.asarray(thresholds, float), np.asarray(far, float)
    seen = far > 0  # FAR = 0 has no place on a log axis: shaded, not drawn as a floor
    ax.semilogy(th[seen], far[seen], lw=1.2, marker="o" if seen.sum() < 3 else None, ms=4, label="FAR(J_th)")
    if not seen.all():
        ax.axvspan(th[~seen].min(), th.max(), color="0.88", label="FAR = 0 (no fault-free run above J_th)")
    if not seen.any():
        ax.set_ylim(1e-3, 1.0)
        ax.text(0.02, 0.5, f"no fault-free run{f' of {runs}' if runs else ''} above J_th = {th.min():.4g} "
                "(every run's maximum J is at or below it)", transform=ax.transAxes, fontsize=8)
    if run_max is not None and run_max[1] - run_max[0] <= 0.01 * abs(run_max[1]):
        ax.text(0.02, 0.08, f"the {runs} fault-free run maxima of J lie in {run_max[0]:.4g} … {run_max[1]:.4g}: "
                "FAR(J_th) is one step", transform=ax.transAxes, fontsize=8)
    if chosen is not None:
        ax.axvline(chosen, color="r", ls="--", label=f"chosen threshold J_th = {chosen:.4g}")
    if adaptive is not None:
        lo, hi, achieved = adaptive
        ax.axvspan(lo, hi, facecolor="none", edgecolor="r", hatch="//", lw=0.8,
                   label=f"adaptive threshold J_th(t): {lo:.4g} … {hi:.4g}\n(FAR of the runs against it: {achieved:.3g})")
    if target is not None:
        ax.axhline(target, color="g", ls=":", label="target FAR")
    ax.set_xlabel("threshold J_th [residual units]")
    ax.set_ylabel("false alarm rate [-]")
    outside_legend(ax)
    return save_figure(fig, path, dpi=110)


def basis_text(threshold: dict) -> str:
    """One line: method, value and the bound or distribution it rests on."""
    parts = [f"{threshold.get('method', '?')}: J_th = {threshold.get('value', float('nan')):.5g}"]
    for key in ("formula", "distribution", "bound", "claim"):
        if threshold.get(key):
            parts.append(str(threshold[key]))
    return "; ".join(parts)

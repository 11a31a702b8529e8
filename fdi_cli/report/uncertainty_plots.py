"""Plots for residual generators under model uncertainty (Ding 2008, Ch. 8, Figs 8.2–8.3).

Plot functions only (the lead wires them into the report): Agg backend, labelled axes with units, each
returns the written path. matplotlib/scipy are imported inside the functions.

* :func:`uncertain_residual_runs` — the residual of one generator composed with ``count`` plants sampled
  from the declared uncertainty (all polytope vertices first), for common inputs u, d, f (ZOH-discretised
  continuous plants, step ``ts``);
* :func:`plot_residual_band` — ‖r(t)‖ over those plants: min–max band, the nominal plant's residual and
  the threshold, with the fault onset marked;
* :func:`plot_gain_histogram` — the sampled d → r gains against the certified γ.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.numerics.defaults import defaults
from fdi_cli.report.plots import agg_pyplot, outside_legend, save_figure


def uncertain_residual_runs(plant, unc, gen_system, u, d, f, ts: float, count: int = 50, seed: int = 0) -> dict:
    """Residuals (count, N, k_r) of ``gen_system`` composed with sampled plants; ``nominal`` (N, k_r).

    u (N×k_u), d (N×k_d), f (N×k_f) are sampled inputs held over each step ``ts`` (continuous
    compositions are ZOH-discretised)."""
    from fdi_cli.model.internal import internal_form
    from fdi_cli.model.plant import zoh
    from fdi_cli.numerics.statespace import SS
    from fdi_cli.simulate.uncertain import simulate_systems

    rng = np.random.default_rng(seed)
    W = np.hstack([u, d, f])

    def installation(pv):
        form = internal_form(pv, gen_system)
        idx = list(range(form.slices["u"].start, form.slices["f"].stop))
        s = form.system.columns(idx)
        if not s.discrete:
            Ad, Bd = zoh(s.A, s.B, ts)
            s = SS(Ad, Bd, s.C, s.D, ts)
        return s

    # every sampled plant and the nominal one in one batched recursion
    out = simulate_systems([installation(pv) for pv in unc.sample(plant, count, rng)] + [installation(plant)], W)
    runs = out[:-1]
    return {"runs": runs, "nominal": out[-1], "t": np.arange(W.shape[0]) * ts}


def plot_residual_band(path, t, runs, nominal=None, threshold=None, onset=None, unit="s", r_unit="residual units",
                       title=None, count_label=None, quantity="‖r(t)‖") -> str:
    """``quantity`` (‖r(t)‖ of ``runs``, or an evaluation J passed as one channel) over the sampled plants:
    min–max band (grey), nominal (blue), threshold (red: a constant, or a series over ``t`` drawn as such),
    onset (dotted)."""
    plt = agg_pyplot()
    norms = np.linalg.norm(np.asarray(runs), axis=2)
    fig, ax = plt.subplots(figsize=(9, 3.2))
    ax.fill_between(t, norms.min(axis=0), norms.max(axis=0), color="0.75",
                    label=f"{quantity} over {count_label or norms.shape[0]} sampled plants (min–max)")
    if nominal is not None:
        ax.plot(t, np.linalg.norm(nominal, axis=1), lw=1, color="C0", label="nominal plant")
    th = None if threshold is None else np.asarray(threshold, float)
    if th is not None and th.ndim == 0:
        ax.axhline(float(th), color="r", ls="--", lw=1, label=f"threshold J_th = {float(th):.4g}")
    elif th is not None:
        ax.plot(t, np.broadcast_to(th, np.shape(t)), color="r", ls="--", lw=1,
                label=f"adaptive threshold J_th(t), {th.min():.4g} … {th.max():.4g}")
    if onset is not None:
        ax.axvline(onset, color="k", ls=":", lw=1, label="fault onset")
    ax.set_xlabel(f"time [{unit}]")
    ax.set_ylabel(f"{quantity} [{r_unit}]")
    outside_legend(ax)
    if title:
        ax.set_title(title, fontsize=10)
    return save_figure(fig, path, dpi=110)


def plot_gain_histogram(path, gains, certified=None, title=None) -> str:
    """Histogram of sampled ‖d → r‖∞ with the certified robust bound γ."""
    plt = agg_pyplot()
    g = np.asarray(gains, float)
    g = g[np.isfinite(g)]
    fig, ax = plt.subplots(figsize=(8.5, 3.0))  # wide enough for the legend beside the axes
    # gains equal to rounding (d does not pass through the uncertain part): one bin, as numpy cannot split the range
    same = g.size and np.ptp(g) <= defaults["fault_gain_rtol"] * max(float(np.max(np.abs(g))), 1e-300)
    # equal gains: one bar ±1 % wide on an axis ±5 % wide (numpy's own bin is their rounding spread, drawn
    # invisibly thin, or ±0.5 around exactly equal values, a bar filling the axes whatever the gain)
    centre = float(np.mean(g)) if g.size else 0.0
    half = 0.01 * abs(centre) or 0.5
    ax.hist(g, bins=1 if same else min(30, max(5, g.size // 5)), color="C0", alpha=0.7,
            range=(centre - half, centre + half) if same else None,
            label=f"{g.size} sampled plants" + (f" (all equal to rounding: {centre:.4g})" if same else ""))
    if certified is not None:
        ax.axvline(float(certified), color="r", ls="--", lw=1, label=f"certified γ = {float(certified):.4g}")
    if same:
        lo, hi = centre - 5 * half, centre + 5 * half
        if certified is not None:
            lo, hi = min(lo, float(certified) - half), max(hi, float(certified) + half)
        ax.set_xlim(lo, hi)
    ax.set_xlabel("‖d → r‖∞ [residual units per disturbance unit]")
    ax.set_ylabel("number of plants [-]")
    outside_legend(ax)
    if title:
        ax.set_title(title)
    return save_figure(fig, path, dpi=110)


__all__ = ["plot_gain_histogram", "plot_residual_band", "uncertain_residual_runs"]

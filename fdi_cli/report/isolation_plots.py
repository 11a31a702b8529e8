"""Plots of fault isolation and identification (Ding 2008, Ch. 13–14).

All functions write one PNG with the Agg backend (matplotlib imported lazily) and return its path:

* :func:`residual_grid` — residual group i (rows) × scenario "fault j injected" (columns), J vs t with
  the group's threshold;
* :func:`signature_heatmap` — the fault signature table (rows faults, columns residual groups);
* :func:`estimate_plot` — f̂ vs f over time;
* :func:`weighting_plot` — |w_i(jω)| and |q_i g_i(jω)| (and the error |w_i − q_i g_i|).
"""

from __future__ import annotations

import numpy as np

from fdi_cli.report.plots import agg_pyplot, save_figure


def residual_grid(path, t, J_by_scenario: dict, thresholds, group_names, time_unit: str = "s",
                  j_unit: str = "residual units"):
    """J_by_scenario: scenario label → array (N, G) of group evaluations (one run)."""
    plt = agg_pyplot()
    labels = list(J_by_scenario)
    G = len(group_names)
    fig, axes = plt.subplots(G, max(len(labels), 1), figsize=(3.2 * max(len(labels), 1), 2.2 * G),
                             squeeze=False, sharex=True)
    for c, lab in enumerate(labels):
        J = np.asarray(J_by_scenario[lab])
        for g in range(G):
            ax = axes[g, c]
            ax.plot(t, J[:, g], lw=1, label="J")
            th = np.broadcast_to(np.asarray(thresholds[g], float), np.shape(t))
            ax.plot(t, th, "r--", lw=1, label="threshold")
            if g == 0:
                ax.set_title(f"{lab}", fontsize=9)
            if c == 0:
                ax.set_ylabel(f"{group_names[g]} [{j_unit}]", fontsize=8)
            if g == G - 1:
                ax.set_xlabel(f"t [{time_unit}]")
    axes[0, 0].legend(fontsize=7)
    return save_figure(fig, path, dpi=110)


def signature_heatmap(path, table):
    """Heat map of a :class:`~fdi_cli.isolation.decision.SignatureTable` (1 = the group fires)."""
    plt = agg_pyplot()
    M = np.asarray(table.matrix)
    fig, ax = plt.subplots(figsize=(0.6 * M.shape[1] + 2, 0.5 * M.shape[0] + 1.5))
    ax.imshow(M, cmap="Greys", vmin=0, vmax=1.6, aspect="auto")
    for i in range(M.shape[0]):
        for j in range(M.shape[1]):
            ax.text(j, i, str(M[i, j]), ha="center", va="center", color="w" if M[i, j] else "k", fontsize=9)
    ax.set_xticks(range(M.shape[1]), table.residuals, rotation=45, ha="right", fontsize=8)
    ax.set_yticks(range(M.shape[0]), table.faults, fontsize=8)
    ax.set_xlabel("residual group (1 = fires)")
    ax.set_ylabel("fault")
    ax.set_title("fault signature table")
    return save_figure(fig, path, dpi=110)


def estimate_plot(path, t, f, fhat, names, time_unit: str = "s", units=None):
    """f̂ vs f; f, fhat: (N, k)."""
    plt = agg_pyplot()
    f, fhat = np.atleast_2d(np.asarray(f).T).T, np.atleast_2d(np.asarray(fhat).T).T
    k = f.shape[1]
    fig, axes = plt.subplots(k, 1, figsize=(7, 2.2 * k), squeeze=False, sharex=True)
    for i in range(k):
        ax = axes[i, 0]
        ax.plot(t, f[:, i], "k", lw=1.5, label=f"{names[i]}")
        ax.plot(t, fhat[:, i], "C1--", lw=1, label=f"estimate of {names[i]}")
        ax.set_ylabel(f"{names[i]} [{(units or {}).get(names[i], 'fault units')}]")
        ax.legend(fontsize=7)
    axes[-1, 0].set_xlabel(f"t [{time_unit}]")
    return save_figure(fig, path, dpi=110)


def weighting_plot(path, omega, w, qg, label: str = "i"):
    """|w_i(jω)|, |q_i g_i(jω)| and |w_i − q_i g_i| vs ω [rad/s] (Ding 2008, Sec. 14.4–14.5)."""
    plt = agg_pyplot()
    w, qg = np.asarray(w), np.asarray(qg)
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.loglog(omega, np.abs(w), label=f"|w_{label}(jω)|")
    ax.loglog(omega, np.abs(qg), "--", label=f"|q_{label} g_{label}(jω)|")
    ax.loglog(omega, np.maximum(np.abs(w - qg), 1e-300), ":", label="error |w − q g|")
    ax.set_xlabel("ω [rad/s]")
    ax.set_ylabel("magnitude [-]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(fig, path, dpi=110)


__all__ = ["estimate_plot", "residual_grid", "signature_heatmap", "weighting_plot"]

"""Report figures (matplotlib, Agg backend): evaluation vs time with threshold and fault onset,
singular values of R_d and R_f over frequency, FAR/FDR chart."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def agg_pyplot():
    """matplotlib.pyplot on the non-interactive Agg backend (imported lazily: ``fdi --help`` stays fast)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def evaluation_plot(path: Path, t, scen: dict, threshold: float, function: str, fault_free_J, title: str):
    plt = agg_pyplot()
    fig, ax = plt.subplots(figsize=(8, 3.6), dpi=100)
    lo, mid, hi = scen["J_band"]
    ax.fill_between(t, lo, hi, color="tab:blue", alpha=0.25, label="faulty runs, 5–95 %")
    ax.plot(t, mid, color="tab:blue", lw=1.2, label="faulty runs, median")
    ax.plot(t, fault_free_J, color="tab:gray", lw=0.9, label="a fault-free run")
    th = np.asarray(threshold, dtype=float)
    if th.ndim == 0:
        ax.axhline(float(th), color="tab:red", lw=1.4, ls="--", label=f"threshold J_th = {float(th):.4g}")
    else:
        ax.plot(t, th, color="tab:red", lw=1.4, ls="--", label=f"adaptive threshold J_th(t), max {th.max():.4g}")
    threshold = float(th.min()) if th.ndim else float(th)
    ax.axvline(scen["start"], color="k", lw=1.0, ls=":", label=f"fault onset t = {scen['start']:g} s")
    top = float(np.max(hi)) if np.size(hi) else 0.0
    if threshold > 0 and top > 100 * threshold:  # wide dynamic range: the threshold must stay visible
        ax.set_yscale("log")
        ax.set_ylim(threshold / 100, top * 2)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(f"J ({function}) [residual units]")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def frequency_plot(path: Path, form, plant, title: str):
    from fdi_cli.numerics.norms import frequency_grid, sigma_over_frequency

    plt = agg_pyplot()
    systems = []
    if plant.kd:
        systems.append(("R_d", form.block("d")))
    for f in plant.additive_faults:
        systems.append((f"R_f {f.name}", form.fault(plant, f.name)))
    if not systems:
        return False
    omega = frequency_grid([s for _, s in systems])
    fig, ax = plt.subplots(figsize=(8, 3.8), dpi=100)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (name, sys) in enumerate(systems):
        sv = sigma_over_frequency(sys, omega)
        c = colors[i % len(colors)]
        smax = np.maximum(sv[:, 0], 1e-300)
        ax.loglog(omega, smax, color=c, lw=1.5 if name == "R_d" else 1.1,
                  ls="-" if name != "R_d" else "-.", label=f"σ_max {name}")
        if sv.shape[1] > 1:
            ax.loglog(omega, np.maximum(sv[:, -1], 1e-300), color=c, lw=0.8, ls=":", label=f"σ_min {name}")
    ax.set_xlabel("frequency ω [rad/s]")
    ax.set_ylabel("singular value [residual units / input unit]")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=2)
    ymax = ax.get_ylim()[1]
    ax.set_ylim(max(ymax * 1e-12, ax.get_ylim()[0]), ymax)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return True


def rates_plot(path: Path, assessment: dict, title: str):
    plt = agg_pyplot()
    names = ["fault-free (FAR)"] + list(assessment["scenarios"])
    vals = [assessment["far"]] + [s["fdr"] for s in assessment["scenarios"].values()]
    colors = ["tab:red"] + ["tab:green"] * (len(names) - 1)
    fig, ax = plt.subplots(figsize=(8, 0.5 * len(names) + 1.4), dpi=100)
    y = np.arange(len(names))
    ax.barh(y, vals, color=colors)
    for yi, v in zip(y, vals):
        ax.text(min(v + 0.01, 0.92), yi, f"{v:.3f}", va="center", fontsize=8)
    ax.set_yticks(y, names, fontsize=8)
    ax.set_xlim(0, 1)
    ax.invert_yaxis()
    ax.set_xlabel("rate of runs with an alarm [-] (FAR for fault-free runs, FDR for fault scenarios)")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def comparison_plot(path: Path, designs: list, plant, title: str):
    """σ_max and σ_min of R_f(jω) / ‖R_d‖∞ for each design (robustness-normalised sensitivity)."""
    from fdi_cli.numerics.norms import frequency_grid, sigma_over_frequency

    plt = agg_pyplot()
    fig, ax = plt.subplots(figsize=(8, 3.8), dpi=100)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    omega = frequency_grid([d.form.block("f") for d in designs])
    for i, d in enumerate(designs):
        rd = d.result.indices.get("Rd_hinf")
        scale = rd if rd and rd > 0 else 1.0
        sv = sigma_over_frequency(d.form.block("f"), omega) / scale
        c = colors[i % len(colors)]
        ax.loglog(omega, np.maximum(sv[:, 0], 1e-300), color=c, lw=1.3, label=f"σ_max, {d.label}")
        if sv.shape[1] > 1:
            ax.loglog(omega, np.maximum(sv[:, -1], 1e-300), color=c, lw=0.9, ls=":", label=f"σ_min, {d.label}")
    ax.set_xlabel("frequency ω [rad/s]")
    ax.set_ylabel("σ(R_f(jω)) / ‖R_d‖∞ [-]")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def isolability_plot(path: Path, check: dict, title: str):
    """Pairwise isolability (Ding 2008, Thm 4.2 applied to each pair) as a heat map."""
    plt = agg_pyplot()
    names = check["faults"]
    M = np.array(check["isolability"]["pairwise"], dtype=float)
    k = len(names)
    fig, ax = plt.subplots(figsize=(max(4.0, 1.4 + 0.42 * k), max(3.6, 1.2 + 0.42 * k)), dpi=100)
    from matplotlib.colors import ListedColormap

    ax.imshow(M, cmap=ListedColormap(["#d62728", "#2ca02c"]), vmin=0, vmax=1)
    ax.set_xticks(range(k), names, rotation=90, fontsize=7)
    ax.set_yticks(range(k), names, fontsize=7)
    for i in range(k):
        for j in range(k):
            ax.text(j, i, "✓" if M[i, j] else "✗", ha="center", va="center", fontsize=7, color="white")
    ax.set_xlabel("fault j")
    ax.set_ylabel("fault i")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def fault_transfer_plot(path: Path, plant, title: str):
    """σ_max and σ_min of each additive fault's transfer G_yf(jω) = C (jωI − A)⁻¹ E_f + F_f."""
    from fdi_cli.numerics.norms import frequency_grid, sigma_over_frequency
    from fdi_cli.numerics.statespace import SS

    plt = agg_pyplot()
    ts = plant.ts if plant.discrete else None
    systems = [(f.name, SS(plant.A, plant.Ef[:, [f.column]], plant.C, plant.Ff[:, [f.column]], ts))
               for f in plant.additive_faults]
    if plant.kd:
        systems.append(("G_yd", SS(plant.A, plant.Ed, plant.C, plant.Fd, ts)))
    if not systems:
        return False
    omega = frequency_grid([s for _, s in systems])
    fig, ax = plt.subplots(figsize=(8, 3.8), dpi=100)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (name, sys) in enumerate(systems):
        with np.errstate(all="ignore"):
            sv = sigma_over_frequency(sys, omega)
        ax.loglog(omega, np.maximum(sv[:, 0], 1e-300), color=colors[i % len(colors)],
                  ls="-." if name == "G_yd" else "-", lw=1.2, label=f"σ_max {name}")
        if sv.shape[1] > 1:
            ax.loglog(omega, np.maximum(sv[:, -1], 1e-300), color=colors[i % len(colors)], ls=":", lw=0.8,
                      label=f"σ_min {name}")
    ax.set_xlabel("frequency ω [rad/s]")
    ax.set_ylabel("singular value [output unit / input unit]")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return True

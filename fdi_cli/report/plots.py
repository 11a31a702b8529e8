"""Report figures (matplotlib, Agg backend): evaluation vs time with threshold and fault onset,
singular values of R_d and R_f over frequency, FAR/FDR chart."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def agg_pyplot():
    """matplotlib.pyplot on the non-interactive Agg backend (imported lazily: ``fdi --help`` stays fast)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path, dpi: int | None = None) -> str:
    """Lay out, write, close: the tail of every report figure. One plain axes gets :func:`fit_axes` (its margins
    from the measured labels and legend), anything else matplotlib's ``tight_layout``. PNG at zlib level 3: 40 %
    less encoding time than the default 6 for 1 % larger files (measured on the evaluation plots)."""
    import matplotlib.pyplot as plt

    if not fit_axes(fig):
        fig.tight_layout()
    fixed_titles(fig)
    fig.savefig(path, pil_kwargs={"compress_level": 3}, **({"dpi": dpi} if dpi else {}))
    plt.close(fig)
    return str(path)


def fixed_titles(fig) -> None:
    """Each axes title at the top of its axes, where matplotlib puts it unless tick labels on top or the y axis'
    offset text ("1e−5") would cover it: for the axes without those, the title's place is fixed, so that the
    drawing does not lay out every y tick label once more to check (8 % of the drawing time of a report figure,
    the same pixels)."""
    for ax in fig.axes:
        if not ax.get_title() or ax.xaxis.get_ticks_position() in ("top", "unknown") \
                or ax.xaxis.get_label_position() == "top":
            continue
        formatter = ax.yaxis.get_major_formatter()
        formatter.set_locs(ax.yaxis.get_majorticklocs())  # as the drawing does, before it asks for the offset
        if not formatter.get_offset():
            ax.set_title(ax.get_title(), fontsize=ax.title.get_fontsize(), y=1.0)


#: space [in] kept around the labels by :func:`fit_axes`
FIT_PAD_INCHES = 0.15


def fit_axes(fig) -> bool:
    """Margins of a figure with one axes from the sizes of its texts: the widest y tick label and the x tick label
    height (formatted from the tick locations, not laid out as tick artists), the axis labels, the title, the
    offset texts and a legend placed outside to the right. Returns False, touching nothing, for what it does not
    cover (several axes, rotated tick labels, a log axis under two decades with labelled minor ticks, an axis label
    or title wider than the axes): those keep ``tight_layout``, which lays every tick out once more before the
    drawing does (0.05 s a figure measured).
    """
    import matplotlib

    if len(fig.axes) != 1:
        return False
    ax = fig.axes[0]
    rc, renderer, dpi = matplotlib.rcParams, fig.canvas.get_renderer(), fig.dpi
    labels = {}
    for name, axis, (lo, hi) in (("x", ax.xaxis, sorted(ax.get_xlim())), ("y", ax.yaxis, sorted(ax.get_ylim()))):
        if axis.get_scale() == "log" and not (0 < lo and hi >= 100 * lo):
            return False
        if axis.majorTicks and axis.majorTicks[0].label1.get_rotation() != 0:
            return False
        locs = [v for v in axis.get_majorticklocs() if lo <= v <= hi]
        formatter = axis.get_major_formatter()
        labels[name] = (formatter.format_ticks(locs) if locs else [], formatter.get_offset())

    def size(text, fontprops) -> tuple[float, float]:
        """(width, height) [in] of one line of text ('' → 0)."""
        if not text:
            return 0.0, 0.0
        w, h, _ = renderer.get_text_width_height_descent(text, fontprops, ismath="$" in text)
        return w / dpi, h / dpi

    from matplotlib.font_manager import FontProperties

    tick = {k: FontProperties(size=rc[f"{k}tick.labelsize"]) for k in "xy"}
    tick_y = max((size(t, tick["y"])[0] for t in labels["y"][0]), default=0.0)
    tick_x = max((size(t, tick["x"])[1] for t in labels["x"][0]), default=0.0)
    overhang = max((size(t, tick["x"])[0] for t in labels["x"][0]), default=0.0) / 2  # a label at the right end
    gap = {k: (rc[f"{k}tick.major.size"] + rc[f"{k}tick.major.pad"]) / 72 for k in "xy"}
    ylabel = size(ax.yaxis.label.get_text(), ax.yaxis.label.get_fontproperties())[1]
    xlabel_w, xlabel = size(ax.xaxis.label.get_text(), ax.xaxis.label.get_fontproperties())
    title_w, title = size(ax.title.get_text(), ax.title.get_fontproperties())
    offset_y = size(labels["y"][1], tick["y"])[1]  # "1e−5" above the y axis
    offset_x = size(labels["x"][1], tick["x"])[1]  # and below the right end of the x axis
    pad = FIT_PAD_INCHES
    left = pad + tick_y + gap["y"] + (ylabel + rc["axes.labelpad"] / 72 if ylabel else 0.0)
    bottom = pad + tick_x + gap["x"] + (xlabel + rc["axes.labelpad"] / 72 if xlabel else 0.0) + offset_x
    top = pad + max(title + rc["axes.titlepad"] / 72 if title else 0.0, offset_y)
    right = pad + overhang
    legend = ax.get_legend()
    if legend is not None:
        box, frame = legend.get_window_extent(renderer), ax.get_window_extent(renderer)
        if box.x1 > frame.x1:  # outside to the right (outside_legend): its width and its gap to the axes
            right += box.width / dpi + max(box.x0 - frame.x1, 0.0) / dpi
    width, height = fig.get_size_inches()
    if max(xlabel_w, title_w) > width - left - right:  # centred on the axes, wider than them: tight_layout
        return False
    fig.subplots_adjust(left=left / width, right=1 - right / width, bottom=bottom / height, top=1 - top / height)
    return True


def sigma_lines(ax, omega, sv, color, label: str, lw: float = 1.2, ls: str = "-"):
    """σ_max (solid or ``ls``) and, for matrices, σ_min (dotted) of one transfer over frequency; returns the
    σ_max line."""
    (line,) = ax.loglog(omega, np.maximum(sv[:, 0], 1e-300), color=color, lw=lw, ls=ls, label=f"σ_max {label}")
    if sv.shape[1] > 1:
        ax.loglog(omega, np.maximum(sv[:, -1], 1e-300), color=color, lw=0.8, ls=":", label=f"σ_min {label}")
    return line


#: a σ plot spans at most this many decades below its largest curve; curves entirely below it are named in a note
SIGMA_DECADES = 12


def sigma_limits(ax, curves: dict) -> None:
    """Data-driven y-limits of a log σ plot (``curves``: label → values): from the largest finite positive value
    down SIGMA_DECADES decades (or to the smallest value). Curves entirely below that range (a decoupled
    transfer at rounding level, or exactly 0) are named in a note on the plot instead of leaving it blank; when
    every curve is below 1e-12 the plot says so ("decoupled")."""
    vals = {k: np.asarray(v, float)[np.isfinite(v)] for k, v in curves.items()}
    pos = np.concatenate([v[v > 0] for v in vals.values()] or [np.zeros(0)])
    top = float(pos.max()) if pos.size else 0.0
    if top <= 1e-12:
        ax.set_ylim(1e-16, 1e-11)
        ax.text(0.5, 0.5, f"all curves below 1e-12 (max {top:.2g}): decoupled", transform=ax.transAxes,
                ha="center", va="center", fontsize=10, color="tab:red")
        return
    bottom = max(top * 10.0 ** -SIGMA_DECADES, float(pos.min()))
    ax.set_ylim(bottom / 2, top * 2)
    below = [k for k, v in vals.items() if not v.size or v.max() < bottom]
    if below:
        ax.text(0.01, 0.02, f"below the axis (< {bottom:.2g}, decoupled): " + ", ".join(below),
                transform=ax.transAxes, fontsize=7, color="tab:red")


def coincident_groups(curves: dict, tol_decades: float) -> list[list[str]]:
    """Groups (two or more, in order) of the positive ``curves`` (label → values on one grid) that agree within
    ``tol_decades`` in log10 at every point: each curve with the later ones close to it."""
    logs = {k: np.log10(np.maximum(np.asarray(v, float), 1e-300)) for k, v in curves.items()}
    groups, taken = [], set()
    for k, a in logs.items():
        if k in taken:
            continue
        group = [k] + [j for j, b in logs.items() if j not in taken and j != k and b.shape == a.shape
                       and np.all(np.abs(a - b) <= tol_decades)]
        if len(group) > 1:
            groups.append(group)
            taken.update(group)
    return groups


def interleave_coincident(ax, lines: dict, curves: dict) -> None:
    """Curves of a log plot that lie within a pixel of each other everywhere (one would hide the others): drawn as
    interleaved dashes, one colour after the other along the line, and named in the legend ("f2 ≈ f3: within a
    pixel, at most 2.6 % apart", or "the same values"). ``lines``: label → its Line2D; ``curves``: label → the
    values drawn. Call after the y limits are set (the pixel is that of the axes)."""
    lo, hi = ax.get_ylim()
    pixel = math.log10(hi / lo) / max(ax.bbox.height, 1.0)  # decades per pixel of the axes
    for group in coincident_groups(curves, pixel):
        dash = 5.0
        for i, name in enumerate(group):
            lines[name].set_linestyle((i * dash, (dash, (len(group) - 1) * dash)))
        ref = np.maximum(np.asarray(curves[group[0]], float), 1e-300)
        apart = max(float(np.max(np.abs(np.asarray(curves[k], float) / ref - 1.0))) for k in group[1:])
        ax.plot([], [], " ", label=" = ".join(group) + ": the same values" if apart == 0 else
                " ≈ ".join(group) + f":\nwithin a pixel, at most {100 * apart:.2g} % apart")


def _frequency_axes(ax, ylabel: str, title: str) -> None:
    ax.set_xlabel("frequency ω [rad/s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    outside_legend(ax)


def minor_log_grid(ax, alpha: float = 0.3) -> None:
    """Minor grid lines at 2…9 × 10ᵏ of both log axes as one line collection, in place of matplotlib's minor ticks.

    Call it once the limits are final. The picture is the one of ``ax.grid(which="both")`` without the minor tick
    marks (an axis spanning under two decades keeps its labelled minor ticks), at half the drawing cost of a
    frequency plot: every minor tick is an artist of its own (two marks, a grid line and two labels) that
    ``tight_layout`` and ``savefig`` lay out and draw again.
    """
    import matplotlib
    from matplotlib.collections import LineCollection
    from matplotlib.ticker import NullLocator

    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    segments = []
    for axis, lo, hi in ((ax.xaxis, x0, x1), (ax.yaxis, y0, y1)):
        if axis.get_scale() != "log" or not 0 < lo < hi:
            continue
        if hi < 100 * lo:  # under two decades the minor ticks carry the labels: keep them
            axis.grid(True, which="minor", alpha=alpha)
            continue
        for e in range(math.floor(math.log10(lo)), math.ceil(math.log10(hi)) + 1):
            for v in (m * 10.0 ** e for m in range(2, 10)):
                if lo < v < hi:
                    segments.append([(v, y0), (v, y1)] if axis is ax.xaxis else [(x0, v), (x1, v)])
        axis.set_minor_locator(NullLocator())
    rc = matplotlib.rcParams
    ax.add_collection(LineCollection(segments, colors=rc["grid.color"], linewidths=rc["grid.linewidth"],
                                     linestyles=rc["grid.linestyle"], alpha=alpha, zorder=0.5), autolim=False)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)


def outside_legend(ax) -> None:
    """The legend to the right of the axes, where it cannot cover the data (more columns for many entries)."""
    entries = len(ax.get_legend_handles_labels()[0])
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, ncol=1 + entries // 16)


def evaluation_plot(path: Path, t, scen: dict, threshold: float, function: str, fault_free_J, title: str):
    plt = agg_pyplot()
    fig, ax = plt.subplots(figsize=(9.5, 3.6), dpi=100)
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
    outside_legend(ax)
    ax.grid(alpha=0.3)
    save_figure(fig, path)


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
    fig, ax = plt.subplots(figsize=(9.5, 3.8), dpi=100)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    curves, lines = {}, {}
    for i, (name, sys) in enumerate(systems):
        curves[name] = sigma_over_frequency(sys, omega)
        lines[name] = sigma_lines(ax, omega, curves[name], colors[i % len(colors)], name,
                                  lw=1.5 if name == "R_d" else 1.1, ls="-." if name == "R_d" else "-")
    sigma_limits(ax, curves)
    interleave_coincident(ax, lines, {k: v[:, 0] for k, v in curves.items()})
    _frequency_axes(ax, "singular value [residual units / input unit]", title)
    minor_log_grid(ax)
    save_figure(fig, path)
    return True


#: bar colour of each detection verdict in the rates plot
VERDICT_COLORS = {"detected": "tab:green", "not detected": "tab:gray", "not detectable by this design": "black"}


def rates_plot(path: Path, assessment: dict, title: str):
    """FAR and, per scenario, the FDR coloured by its verdict, with the FAR as a reference line; under a declared
    uncertainty also the FAR and FDR over the sampled plants (pooled) and the worst plant's FDR, the label naming
    how many sampled plants detect."""
    plt = agg_pyplot()
    verdicts = assessment["verdict"]
    under = (assessment.get("uncertainty") or {}).get("verdict") or {}

    def sampled(n):
        v = under.get(n)
        return f"; {v['plants_detected']}/{v['plants']} sampled plants" if v and "plants_detected" in v else ""

    names = ["fault-free (FAR)"] + [f"{n} ({v['verdict']}{sampled(n)})" for n, v in verdicts.items()]
    vals = [assessment["far"]] + [v["fdr"] for v in verdicts.values()]
    colors = ["tab:red"] + [VERDICT_COLORS[v["verdict"]] for v in verdicts.values()]
    fig, ax = plt.subplots(figsize=(8 + 2.5 * bool(under), 0.5 * len(names) + 1.4), dpi=100)
    y = np.arange(len(names))
    ax.barh(y, vals, color=colors)
    ax.axvline(assessment["far"], color="tab:red", lw=0.8, ls="--")
    for yi, v in zip(y, vals):
        ax.text(min(v + 0.01, 0.92), yi, f"{v:.3f}", va="center", fontsize=8)
    if under:
        un = assessment["uncertainty"]
        pooled = [un["far"]] + [under[n]["fdr"] if n in under else np.nan for n in verdicts]
        worst = [(un.get("far_max_plant"))] + [under.get(n, {}).get("fdr_worst") for n in verdicts]
        ax.scatter(pooled, y, marker="o", facecolors="white", edgecolors="black", zorder=3,
                   label="sampled plants, pooled")
        ax.scatter([np.nan if w is None else w for w in worst], y, marker="D", color="black", s=18, zorder=3,
                   label="worst sampled plant (FAR: highest, FDR: lowest)")
        outside_legend(ax)
    ax.set_yticks(y, names, fontsize=8)
    ax.set_xlim(0, 1)
    ax.invert_yaxis()
    ax.set_xlabel("rate of runs with an alarm [-] (FDR over the runs whose alarm was off at the onset)")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3, axis="x")
    save_figure(fig, path)


def comparison_plot(path: Path, designs: list, plant, title: str):
    """σ_max and σ_min of R_f(jω) / ‖R_d‖∞ for each design (robustness-normalised sensitivity)."""
    from fdi_cli.numerics.norms import frequency_grid, sigma_over_frequency

    plt = agg_pyplot()
    fig, ax = plt.subplots(figsize=(9.5, 3.8), dpi=100)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    omega = frequency_grid([d.form.block("f") for d in designs])
    curves, decoupled = {}, []
    for i, d in enumerate(designs):
        rd = d.result.indices.get("Rd_hinf")
        if _rd_decoupled(d.result.indices):  # ‖R_d‖ at the generator's rounding level: no ratio to draw
            decoupled.append(f"{d.label}: R_d decoupled (‖R_d‖∞ relative {d.result.indices['Rd_relative']:.1e}"
                             "), ratio unbounded, not drawn")
            continue
        scale = rd if rd and rd > 0 else 1.0
        sv = sigma_over_frequency(d.form.block("f"), omega) / scale
        curves[d.label] = sv
        sigma_lines(ax, omega, sv, colors[i % len(colors)], d.label, lw=1.3)
    for note in decoupled:
        ax.plot([], [], " ", label=note)
    _frequency_axes(ax, "σ(R_f(jω)) / ‖R_d‖∞ [-]", title)
    sigma_limits(ax, curves)
    minor_log_grid(ax)
    save_figure(fig, path)


def below_floor(relative, floor: float) -> bool:
    """Whether a transfer's scale-free size ``relative`` (a number; None or a flag: unknown) is ≤ ``floor``: the
    computed norm is then rounding (decoupled), and a ratio over it is no robustness figure."""
    return isinstance(relative, float | int) and not isinstance(relative, bool) and relative <= floor


def _rd_decoupled(indices: dict) -> bool:
    """Whether a design's ‖R_d‖ is at the generator's rounding level (``Rd_relative`` ≤ ``decoupling_rtol``)."""
    from fdi_cli.numerics.defaults import defaults

    return below_floor(indices.get("Rd_relative"), defaults["decoupling_rtol"])


def isolability_plot(path: Path, check: dict, title: str):
    """Pairwise isolability (Ding 2008, Thm 4.2 applied to each pair) as a heat map, with a legend: off the
    diagonal whether the pair is isolable, on it (outlined) whether the fault is detectable (Thm 4.1)."""
    plt = agg_pyplot()
    names = check["faults"]
    M = np.array(check["isolability"]["pairwise"], dtype=float)
    k = len(names)
    fig, ax = plt.subplots(figsize=(max(4.0, 1.4 + 0.42 * k) + 2.6, max(3.6, 1.2 + 0.42 * k)), dpi=100)
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch, Rectangle

    colors = ["#d62728", "#2ca02c"]
    ax.imshow(M, cmap=ListedColormap(colors), vmin=0, vmax=1)
    for i in range(k):
        ax.add_patch(Rectangle((i - 0.5, i - 0.5), 1, 1, fill=False, edgecolor="black", lw=1.2))
    ax.legend(handles=[Patch(color=colors[1], label="✓ isolable pair\n(diagonal: detectable)"),
                       Patch(color=colors[0], label="✗ not isolable\n(diagonal: not detectable)")],
              fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    ax.set_xticks(range(k), names, rotation=90, fontsize=7)
    ax.set_yticks(range(k), names, fontsize=7)
    # one marker collection per symbol, not one text artist per cell (k² texts dominate the drawing time)
    for mark, size, cells in (("$✓$", 24, M != 0), ("$✗$", 36, M == 0)):  # sizes: as the 7 pt glyphs
        i, j = np.nonzero(cells)
        ax.scatter(j, i, marker=mark, s=size, c="white", linewidths=0)
    ax.set_xlabel("fault j")
    ax.set_ylabel("fault i")
    ax.set_title(title, fontsize=9)
    save_figure(fig, path)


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
    fig, ax = plt.subplots(figsize=(9.5, 3.8), dpi=100)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    curves, lines = {}, {}
    for i, (name, sys) in enumerate(systems):
        with np.errstate(all="ignore"):
            sv = sigma_over_frequency(sys, omega)
        curves[name] = sv[:, 0]
        lines[name] = sigma_lines(ax, omega, sv, colors[i % len(colors)], name, ls="-." if name == "G_yd" else "-")
    finite = {k: v for k, v in curves.items() if np.all(np.isfinite(v))}
    ax.autoscale_view()
    interleave_coincident(ax, lines, finite)  # equal transfers (sensors of unit gain) would hide each other
    _frequency_axes(ax, "singular value [output unit / input unit]", title)
    minor_log_grid(ax)
    save_figure(fig, path)
    return True

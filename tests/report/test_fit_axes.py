"""report.plots.fit_axes: the margins it sets from measured labels keep every text of the figure inside it and
a legend outside the axes clear of the data; what it does not cover is left to tight_layout."""

from __future__ import annotations

import numpy as np
import pytest

from fdi_cli.report.plots import agg_pyplot, fit_axes, minor_log_grid, outside_legend


def _outside(fig) -> list[float]:
    """How far [in] the drawn figure's content (matplotlib's tight bounding box: every visible text, tick label,
    legend) reaches beyond the figure on the left, bottom, right, top; 0 where it stays inside."""
    fig.canvas.draw()
    tight, (w, h) = fig.get_tightbbox(fig.canvas.get_renderer()), fig.get_size_inches()
    return [max(-tight.x0, 0.0), max(-tight.y0, 0.0), max(tight.x1 - w, 0.0), max(tight.y1 - h, 0.0)]


@pytest.mark.parametrize("kind", ["linear", "log", "offset"])
def test_labels_and_outside_legend_stay_in_the_figure(kind):
    plt = agg_pyplot()
    fig, ax = plt.subplots(figsize=(9.5, 3.6), dpi=100)
    t = np.linspace(0, 600, 500)
    y = {"linear": 1000 + 300 * np.sin(t / 30), "log": np.logspace(-9, 3, 500),
         "offset": 1.0e5 + 1e-3 * np.sin(t)}[kind]  # "offset": ticks labelled with an offset text
    ax.plot(t, y, label="faulty runs, median")
    ax.axhline(float(np.median(y)), ls="--", label=f"adaptive threshold J_th(t), max {y.max():.4g}")
    if kind == "log":
        ax.set_yscale("log")
        minor_log_grid(ax)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("J (rms) [residual units]")
    ax.set_title("three_tank / pump1_loss: fault f4, 200 runs: not detected", fontsize=10)
    outside_legend(ax)
    assert fit_axes(fig)
    assert max(_outside(fig)) <= 0.01  # inches
    r = fig.canvas.get_renderer()
    assert ax.get_legend().get_window_extent(r).x0 >= ax.get_window_extent(r).x1  # beside the data, not on it
    plt.close(fig)


def test_a_label_wider_than_the_axes_is_left_to_tight_layout():
    plt = agg_pyplot()
    fig, ax = plt.subplots(figsize=(8, 3), dpi=100)
    ax.barh([0, 1], [0.2, 1.0])
    ax.set_yticks([0, 1], ["steering_offset_15deg_wheel (not detected)", "fault-free (FAR)"], fontsize=8)
    ax.set_xlabel("rate of runs with an alarm [-] (FDR over the runs whose alarm was off at the onset), " * 2)
    before = ax.get_position().bounds
    assert not fit_axes(fig)
    assert ax.get_position().bounds == before  # untouched
    plt.close(fig)


def test_several_axes_are_left_to_tight_layout():
    plt = agg_pyplot()
    fig, _ = plt.subplots(2, 1)
    assert not fit_axes(fig)
    plt.close(fig)

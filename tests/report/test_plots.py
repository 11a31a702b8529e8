"""σ plots are never blank (issue #19, item 7): data-driven limits, decoupled curves named, all-zero plots noted."""

import numpy as np
import pytest

from fdi_cli.report.plots import (
    SIGMA_DECADES,
    agg_pyplot,
    coincident_groups,
    interleave_coincident,
    sigma_limits,
)


def _axes():
    plt = agg_pyplot()
    fig, ax = plt.subplots()
    ax.set_yscale("log")
    return plt, fig, ax


def test_limits_follow_the_data_and_name_curves_below_the_range():
    plt, fig, ax = _axes()
    sigma_limits(ax, {"R_d": np.array([0.0, 1e-30]), "R_f f1": np.array([1e-13, 2e-13]),
                      "R_f f3": np.array([1e-9, 3e-6])})
    lo, hi = ax.get_ylim()
    assert 3e-6 < hi <= 6e-6 and lo >= 3e-6 * 10.0 ** -SIGMA_DECADES / 2 and lo < 1e-13
    notes = [t.get_text() for t in ax.texts]
    assert len(notes) == 1 and "R_d" in notes[0] and "f1" not in notes[0]
    plt.close(fig)


def test_all_curves_below_1e_12_say_decoupled():
    plt, fig, ax = _axes()
    sigma_limits(ax, {"R_d": np.zeros(4), "R_f": np.full(4, 1e-17)})
    assert any("all curves below 1e-12" in t.get_text() and "decoupled" in t.get_text() for t in ax.texts)
    plt.close(fig)


@pytest.mark.parametrize("gains", [np.full(50, 0.06608), 1024.0 * (1 + 1e-13 * np.arange(50))],
                         ids=["exactly equal", "equal to rounding"])
def test_equal_sampled_gains_draw_one_visible_bar_beside_its_legend(tmp_path, monkeypatch, gains):
    """numpy bins equal values ±0.5 (a bar filling the axes at any gain) and values equal to rounding over their
    spread (a bar too thin to see): the histogram draws one bar ±1 % of the gain on an axis ±5 %."""
    import fdi_cli.report.uncertainty_plots as up

    seen = {}
    monkeypatch.setattr(up, "save_figure", lambda fig, path, dpi=None: seen.setdefault("fig", fig))
    up.plot_gain_histogram(tmp_path / "gains.png", gains)
    fig = seen["fig"]
    ax = fig.axes[0]
    (bar,) = ax.patches
    centre = float(np.mean(gains))
    assert bar.get_height() == 50
    assert bar.get_width() == pytest.approx(0.02 * centre, rel=1e-9)
    lo, hi = ax.get_xlim()
    assert hi - lo == pytest.approx(0.1 * centre, rel=1e-9) and lo < bar.get_x() < bar.get_x() + bar.get_width() < hi
    renderer = fig.canvas.get_renderer()
    assert ax.get_legend().get_window_extent(renderer).x0 > ax.get_window_extent(renderer).x1  # beside, not over
    agg_pyplot().close(fig)


def test_coincident_groups_are_curves_within_the_tolerance_everywhere():
    w = np.logspace(-2, 2, 50)
    base = 1.0 / (1.0 + w)
    curves = {"R_d": base * 3, "R_f f1": base, "R_f f2": base * 1.01, "R_f f3": base * np.where(w > 1, 1.0, 1.5),
              "R_f f4": base * 3 * (1 - 1e-9)}
    # log10(1.01) = 0.0043: f1 and f2 within 0.005 decades; f3 only above ω = 1; R_d and f4 equal to rounding
    assert coincident_groups(curves, 0.005) == [["R_d", "R_f f4"], ["R_f f1", "R_f f2"]]
    assert coincident_groups(curves, 0.004) == [["R_d", "R_f f4"]]


def test_curves_within_a_pixel_are_interleaved_and_named_in_the_legend():
    """three_tank's σ plot drew R_f f4 exactly over R_f f5 and R_f f2 within a pixel over R_f f3: one colour hid
    the other. They are drawn as interleaved dashes now, each colour visible, and the legend says they coincide."""
    plt, fig, ax = _axes()
    w = np.logspace(-2, 2, 50)
    curves = {"a": 1.0 / (1.0 + w), "b": 1.0 / (1.0 + w), "c": 1.002 / (1.0 + w), "d": 10.0 / (1.0 + w ** 2)}
    lines = {k: ax.loglog(w, v, label=k)[0] for k, v in curves.items()}
    sigma_limits(ax, curves)
    pixel = np.log10(np.divide(*ax.get_ylim()[::-1])) / ax.bbox.height
    assert np.log10(1.002) < pixel  # c lies within a pixel of a and b: the plot cannot tell them apart
    interleave_coincident(ax, lines, curves)
    assert lines["d"].get_linestyle() == "-"  # d untouched
    dashes = [lines[k]._unscaled_dash_pattern for k in "abc"]
    assert [off for off, _ in dashes] == [0.0, 5.0, 10.0] and all(list(seq) == [5.0, 10.0] for _, seq in dashes)
    notes = [t.get_label() for t in ax.lines[4:]]
    assert notes == ["a ≈ b ≈ c:\nwithin a pixel, at most 0.2 % apart"]
    plt.close(fig)

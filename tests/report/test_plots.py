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


# ---- what the report's figures draw (issue #20, item 5): matplotlib artists, not pixels ----------------------------

def _capture(monkeypatch, module):
    """Keep the figure a plot function of ``module`` would save: {"fig": Figure}."""
    seen = {}
    monkeypatch.setattr(module, "save_figure", lambda fig, path, dpi=None: seen.setdefault("fig", fig))
    return seen


def _labels(ax) -> list[str]:
    return [t.get_text() for t in ax.get_legend().get_texts()]


def test_far_curve_marks_the_chosen_and_the_adaptive_threshold(tmp_path, monkeypatch):
    """dc_motor's FAR curve had no mark of its threshold (a threshold generator J_th(t)): the range of J_th(t) is
    hatched and named with the FAR of the runs against it; a constant threshold is a vertical line at its value."""
    import fdi_cli.report.threshold_plots as tp

    th = np.linspace(0.0, 1.0, 50)
    far = np.clip(1.0 - 2 * th, 0.0, 1.0)
    seen = _capture(monkeypatch, tp)
    tp.plot_far_curve(tmp_path / "a.png", th, far, adaptive=(0.6, 0.8, 0.0))
    ax = seen.pop("fig").axes[0]
    span = next(p for p in ax.patches if p.get_label().startswith("adaptive threshold J_th(t): 0.6 … 0.8"))
    x0, x1 = span.get_path().get_extents(span.get_patch_transform()).intervalx
    assert (x0, x1) == pytest.approx((0.6, 0.8)) and "FAR of the runs against it: 0" in span.get_label()
    tp.plot_far_curve(tmp_path / "c.png", th, far, chosen=0.55)
    ax = seen.pop("fig").axes[0]
    line = next(li for li in ax.lines if li.get_label().startswith("chosen threshold"))
    assert list(line.get_xdata()) == [0.55, 0.55] and "chosen threshold J_th = 0.55" in _labels(ax)


def test_uncertainty_band_draws_a_time_varying_threshold_as_such(tmp_path, monkeypatch):
    """dc_motor's band drew the threshold generator's maximum as a constant line: the series is drawn over t."""
    import fdi_cli.report.uncertainty_plots as up

    t = np.linspace(0.0, 10.0, 101)
    series = 0.02 + 0.002 * t
    seen = _capture(monkeypatch, up)
    up.plot_residual_band(tmp_path / "b.png", t, np.ones((3, 101, 1)), np.ones((101, 1)), threshold=series)
    ax = seen.pop("fig").axes[0]
    line = next(li for li in ax.lines if li.get_label().startswith("adaptive threshold"))
    assert np.array_equal(line.get_ydata(), series) and np.array_equal(line.get_xdata(), t)
    up.plot_residual_band(tmp_path / "c.png", t, np.ones((3, 101, 1)), threshold=0.5)
    ax = seen.pop("fig").axes[0]
    assert "threshold J_th = 0.5" in _labels(ax)


def test_isolability_plot_has_a_legend(tmp_path, monkeypatch):
    import fdi_cli.report.plots as plots

    seen = _capture(monkeypatch, plots)
    check = {"faults": ["f1", "f2", "f3"],
             "isolability": {"pairwise": [[True, False, True], [False, True, True], [True, True, False]]}}
    plots.isolability_plot(tmp_path / "i.png", check, "isolability")
    ax = seen["fig"].axes[0]
    assert _labels(ax) == ["✓ isolable pair\n(diagonal: detectable)", "✗ not isolable\n(diagonal: not detectable)"]
    assert sum(not p.get_fill() for p in ax.patches) == 3  # the diagonal outlined
    agg_pyplot().close(seen["fig"])


def test_design_comparison_names_a_decoupled_design_instead_of_a_ratio(tmp_path, monkeypatch):
    """ehsa's comparison drew uido's σ(R_f) over ‖R_d‖∞ = 0 (a scale of 1: a ratio of 1e10 at the generator's
    rounding level): a design with R_d at rounding level is named as decoupled, with no curve."""
    from types import SimpleNamespace

    import fdi_cli.report.plots as plots
    from fdi_cli.numerics.statespace import SS

    rf = SS(np.array([[-1.0]]), np.array([[1.0]]), np.array([[1.0]]), np.array([[0.0]]))

    def design(label, rd, rel):
        return SimpleNamespace(label=label, form=SimpleNamespace(block=lambda key: rf),
                               result=SimpleNamespace(indices={"Rd_hinf": rd, "Rd_relative": rel}))

    seen = _capture(monkeypatch, plots)
    plots.comparison_plot(tmp_path / "c.png", [design("uido", 0.0, 1e-15), design("fdf", 2.0, 0.3)], None, "cmp")
    ax = seen["fig"].axes[0]
    drawn = [li for li in ax.lines if li.get_label().startswith("σ")]
    assert [li.get_label() for li in drawn] == ["σ_max fdf"]
    assert np.max(drawn[0].get_ydata()) == pytest.approx(0.5, rel=1e-3)  # ‖R_f‖∞ = 1 over ‖R_d‖∞ = 2
    assert any(s.startswith("uido: R_d decoupled (‖R_d‖∞ relative 1.0e-15), ratio unbounded") for s in _labels(ax))
    agg_pyplot().close(seen["fig"])


def test_fault_transfers_of_equal_gain_are_named_in_the_legend(tmp_path, monkeypatch):
    """vehicle_lateral's two unit-gain sensor faults drew one line over the other."""
    import fdi_cli.report.plots as plots
    from fdi_cli.spec import load_spec

    seen = _capture(monkeypatch, plots)
    plots.fault_transfer_plot(tmp_path / "f.png", load_spec("vehicle_lateral").plant, "G_yf")
    assert "f1 = f2: the same values" in _labels(seen["fig"].axes[0])
    agg_pyplot().close(seen["fig"])


def test_rates_plot_marks_the_worst_sampled_plant(tmp_path, monkeypatch):
    import fdi_cli.report.plots as plots

    a = {"far": 0.0, "verdict": {"s": {"verdict": "detected", "fdr": 1.0}},
         "uncertainty": {"far": 0.01, "far_max_plant": 0.25,
                         "verdict": {"s": {"verdict": "not detected", "fdr": 0.9, "fdr_worst": 0.0,
                                           "plants_detected": 46, "plants": 50}}}}
    seen = _capture(monkeypatch, plots)
    plots.rates_plot(tmp_path / "r.png", a, "rates")
    ax = seen["fig"].axes[0]
    worst = next(c for c in ax.collections if c.get_label().startswith("worst sampled plant"))
    assert worst.get_offsets()[:, 0].tolist() == [0.25, 0.0]
    assert [t.get_text() for t in ax.get_yticklabels()] == ["fault-free (FAR)", "s (detected; 46/50 sampled plants)"]
    agg_pyplot().close(seen["fig"])

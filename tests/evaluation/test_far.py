"""One FAR convention (issue #19, item 5): ``evaluation.threshold.far`` is per run of the simulated duration by
default, ``far_per: sample`` asks for the per-sample level; checked against independent fault-free Monte Carlo
runs (not the assessment's), with binomial 99.9 % intervals."""

from __future__ import annotations

import pytest
from scipy.stats import binom
from test_evaluation_glr import _ex101_spec

from fdi_cli import pipeline
from fdi_cli.errors import SpecError
from fdi_cli.evaluation.far import far_convention, per_run_rate, per_sample_level
from fdi_cli.evaluation.functions import evaluate, prepare_options
from fdi_cli.simulate.montecarlo import SimulationSetup, fault_free_runs
from fdi_cli.spec import BENCHMARK_DIR, load_spec


def test_the_two_conventions_are_inverse():
    a = per_sample_level(0.05, "run", 201)
    assert a == pytest.approx(1 - 0.95 ** (1 / 201), rel=1e-12)
    assert per_run_rate(a, 201) == pytest.approx(0.05, rel=1e-12)
    assert per_sample_level(0.05, "run", 200, "union") == pytest.approx(0.05 / 200)
    assert per_sample_level(0.05, "sample", 200) == 0.05
    c = far_convention(0.01, "sample", 100)
    assert c["far_per_sample_target"] == 0.01 and c["far_per_run_target"] == pytest.approx(1 - 0.99 ** 100)


def _alarms(spec, d, th, runs, stream):
    base = fault_free_runs(SimulationSetup(spec.plant, None, d.result.generator.system, spec.simulation, runs, 5,
                                           spec.plant.ts), stream)[0]
    opts = prepare_options(spec.evaluation["function"], spec.evaluation.get("options") or {}, d.form, spec.plant)
    return evaluate(base.r, spec.evaluation["function"], th["window_samples"], opts) > th["value"]


def _interval(n: int, p: float) -> tuple[float, float]:
    lo, hi = binom.ppf([0.0005, 0.9995], n, p)
    return lo / n, hi / n


@pytest.mark.parametrize("far_per", ["run", "sample"])
def test_chi2_far_means_what_far_per_says(tmp_path, far_per):
    """Kalman innovation (white) with a one-sample χ² window: the samples are independent, so the per-run
    relation 1 − (1 − α)^N is exact and the measured per-run FAR matches 0.05; with far_per: sample the
    measured per-sample rate matches 0.05 (and almost every run alarms)."""
    spec, d = _ex101_spec(tmp_path, 3, thr="chi2", window=1, far=0.05, far_per=far_per)
    spec.simulation["duration"] = 200.0
    th, asm, _ = pipeline.assess(spec, d, runs=4)
    assert th["far_per"] == far_per and th["far_samples"] == 201 and th["residual_whiteness"] < 1e-6
    runs = 4000
    alarm = _alarms(spec, d, th, runs, stream=9)
    if far_per == "run":
        assert th["far_per_run_target"] == 0.05
        assert th["far_per_sample_target"] == pytest.approx(1 - 0.95 ** (1 / 201), rel=1e-12)
        lo, hi = _interval(runs, 0.05)
        assert lo <= float(alarm.any(axis=1).mean()) <= hi
    else:
        assert th["far_per_sample_target"] == 0.05 and th["far_per_run_target"] > 0.99
        lo, hi = _interval(alarm[:, 20:].size, 0.05)  # after the filter's start-up transient
        assert lo <= float(alarm[:, 20:].mean()) <= hi
        assert float(alarm.any(axis=1).mean()) > 0.99


def test_chi2_per_run_is_conservative_for_a_correlated_window(tmp_path):
    """A 16-sample window correlates neighbouring samples: the measured per-run FAR stays below the target
    (Gaussian correlation inequality), the per-sample rate near α."""
    spec, d = _ex101_spec(tmp_path, 1, thr="chi2", window=16, far=0.05, far_per="run")
    th, _, _ = pipeline.assess(spec, d, runs=4)
    runs = 2000
    alarm = _alarms(spec, d, th, runs, stream=9)
    assert float(alarm.any(axis=1).mean()) <= _interval(runs, 0.05)[1]


def test_simulation_threshold_per_sample(tmp_path):
    """The empirical threshold with far_per: sample is the quantile of the pooled samples of J."""
    spec, d = _ex101_spec(tmp_path, 1, thr="simulation", window=4, far=0.05, far_per="sample")
    th, _, _ = pipeline.assess(spec, d, runs=100)
    assert th["far_per"] == "sample" and "pooled" in th["basis"] and "far_interval_99" not in th
    # the conversion to the other convention is for comparison; the χ² family's conservativeness is not claimed
    assert "for comparison only" in th["far_relation"] and "χ²" not in th["far_relation"]
    alarm = _alarms(spec, d, th, 1000, stream=9)
    assert abs(float(alarm.mean()) - 0.05) < 0.01  # pooled over correlated samples: a loose band


def test_per_sample_far_rejected_where_not_defined(tmp_path):
    """The randomized threshold's claim is over whole runs (every t, per uncertainty sample): far_per: sample is
    bad input at its key."""
    src = (BENCHMARK_DIR / "vehicle_lateral.yaml").read_text()
    old = "threshold: {method: simulation, far: 0.01, options: {plants: sampled}}"
    assert old in src
    p = tmp_path / "s.yaml"
    p.write_text(src.replace(old, "threshold: {method: randomized, far: 0.01, far_per: sample}"))
    with pytest.raises(SpecError, match="far_per"):
        load_spec(str(p))

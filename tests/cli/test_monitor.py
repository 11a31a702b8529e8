"""On-line detection (fdi_cli.monitor): step-by-step = batch, sample for sample; malformed CSVs.

The detection system is Ding (2008), Sec. 9.1 / Ch. 12: residual generator, evaluation function over a
window, threshold decision.
"""

from __future__ import annotations

import csv

import numpy as np
import pytest
from conftest import plant_spec_dict, random_plant

from fdi_cli.errors import SpecError
from fdi_cli.evaluation.functions import evaluate
from fdi_cli.monitor import OnlineDetector, read_measurements, run_monitor
from fdi_cli.numerics.statespace import SS
from fdi_cli.spec import load_spec


def _write_csv(path, t, names, cols):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time", *names])
        for k in range(t.size):
            w.writerow([repr(float(t[k]))] + [repr(float(c[k])) for c in cols])
    return str(path)


def _read_out(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    head = rows[0]
    data = np.array([[float(v) for v in r] for r in rows[1:]])
    return head, data


@pytest.mark.parametrize("function,options", [("rms", {}), ("peak", {}), ("average", {}), ("chi2", {}),
                                              ("rms", {"forgetting": 0.9}), ("trend", {})])
def test_detector_steps_equal_batch(function, options):
    rng = np.random.default_rng(3)
    A = np.diag([0.5, -0.3, 0.8])
    g = SS(A, rng.standard_normal((3, 3)), rng.standard_normal((2, 3)), rng.standard_normal((2, 3)), 0.1)
    runs, N = 5, 120
    z = rng.standard_normal((runs, N, 3))
    from fdi_cli.simulate.lti import simulate

    r = simulate(g, z)
    J = evaluate(r, function, 10, options)
    th = np.quantile(J, 0.7)
    det = OnlineDetector(g, 0.1, function, 10, options, th, ku=1, runs=runs)
    for k in range(N):
        s = det.step(z[:, k, :1], z[:, k, 1:])
        assert np.allclose(s.r, r[:, k], rtol=1e-12, atol=1e-12)
        assert np.allclose(s.J, J[:, k], rtol=1e-9, atol=1e-12)
        assert np.array_equal(s.alarm, J[:, k] > th)
    first = np.where((J > th).any(axis=1), np.argmax(J > th, axis=1), -1)
    assert np.array_equal(det.first_alarm, first)


def _discrete_spec(write_spec):
    rng = np.random.default_rng(11)
    plant = random_plant(rng, n=3, m=2, ku=1, kd=1, kf=2, domain="discrete", ts=0.05, bound_kind="peak", bound=0.2)
    d = plant_spec_dict(plant, name="disc", noise={"measurement": {"covariance": (0.01 * np.eye(2)).tolist()}},
                        evaluation={"function": "rms", "window": 0.5,
                                    "threshold": {"method": "simulation", "far": 0.05}},
                        simulation={"duration": 10.0, "runs": 40, "seed": 5,
                                    "input": {"kind": "prbs", "amplitude": [1.0], "period": 0.5},
                                    "scenarios": [{"name": "s", "fault": "f1", "start": 4.0, "shape": "ramp",
                                                   "slope": 0.5}]})
    return load_spec(write_spec(d))


def test_run_monitor_reproduces_linear_batch_alarms(write_spec, tmp_path):
    """CSV from the batch simulation's own y, u (one faulty run) → the same r, J and alarms."""
    from fdi_cli.pipeline import assess, design_one
    from fdi_cli.simulate.montecarlo import SimulationSetup, fault_free_runs, scenario_runs, window_samples

    spec = _discrete_spec(write_spec)
    outcome = design_one(spec, spec.designs[0])
    gen = outcome.result.generator.system
    assert gen.discrete
    threshold, _, signals = assess(spec, outcome)
    series = signals["threshold"]
    sim = spec.simulation
    nw = window_samples(spec.evaluation["window"], spec.plant.ts)
    for seed in range(sim["seed"], sim["seed"] + 50):  # the first seed whose faulty run is a discriminating case
        setup = SimulationSetup(spec.plant, spec.controller, gen, sim, sim["runs"], seed, spec.plant.ts)
        base, asm, exo = fault_free_runs(setup, 1)
        sc = scenario_runs(setup, sim["scenarios"][0], base, asm, exo)
        J = evaluate(sc.r[:1], "rms", nw)[0]
        ref_alarm = J > series
        if 0 < ref_alarm.sum() < ref_alarm.size:
            break
    assert 0 < ref_alarm.sum() < ref_alarm.size  # a discriminating case: some samples alarm, some do not
    p = spec.plant
    data = _write_csv(tmp_path / "in.csv", base.t, list(p.inputs) + list(p.outputs),
                      [sc.u0[:, j] for j in range(p.ku)] + [sc.y0[:, i] for i in range(p.m)])
    summary = run_monitor(spec, data, tmp_path / "out.csv")
    head, out = _read_out(tmp_path / "out.csv")
    assert head[0] == "time" and head[-3:] == ["J", "threshold", "alarm"]
    nr = sc.r.shape[2]
    assert np.allclose(out[:, 1:1 + nr], sc.r[0], rtol=1e-9, atol=1e-12)
    assert np.allclose(out[:, -3], J, rtol=1e-9, atol=1e-12)
    assert np.allclose(out[:, -2], series)
    assert np.array_equal(out[:, -1].astype(bool), ref_alarm)
    assert summary["alarm_samples"] == int(ref_alarm.sum()) and not summary["generator_discretised"]
    assert summary["first_alarm_time"] == pytest.approx(base.t[np.argmax(ref_alarm)])


def test_run_monitor_reproduces_nonlinear_sampled_batch(tmp_path):
    """Three-tank: the nonlinear simulation with the sampled generator, written in absolute units, is
    monitored with the operating-point offsets removed: same r, J and alarms."""
    from fdi_cli.monitor import design_for
    from fdi_cli.simulate.montecarlo import SimulationSetup, window_samples
    from fdi_cli.simulate.nonlinear import nonlinear_fault_free_runs, nonlinear_scenario_runs

    spec = load_spec("three_tank")
    sim = dict(spec.simulation, duration=60.0)
    spec.simulation = sim
    outcome = design_for(spec)
    gen = outcome.result.generator.system
    setup = SimulationSetup(spec.plant, spec.controller, gen, sim, 2, 1, spec.plant.ts)
    base, nasm, exo = nonlinear_fault_free_runs(setup, 1, spec.nonlinear, generator_mode="sampled")
    sc = {"name": "s", "fault": "f1", "shape": "step", "start": 30.0, "magnitude": 5.0}
    runs = nonlinear_scenario_runs(setup, sc, base, nasm, exo)
    model = nasm.model
    p = spec.plant
    u_abs, y_abs = runs.u0 + model.u0, runs.y0 + model.y0
    data = _write_csv(tmp_path / "tank.csv", base.t, list(p.inputs) + list(p.outputs),
                      [u_abs[:, j] for j in range(p.ku)] + [y_abs[:, i] for i in range(p.m)])
    nw = window_samples(spec.evaluation["window"], p.ts)
    J = evaluate(runs.r[:1], spec.evaluation["function"], nw)[0]
    th = 1.05 * J[base.t < 30.0].max()
    summary = run_monitor(spec, data, tmp_path / "out.csv", threshold=th)
    _, out = _read_out(tmp_path / "out.csv")
    assert summary["generator_discretised"]
    assert np.allclose(out[:, 1:1 + runs.r.shape[2]], runs.r[0], rtol=1e-7, atol=1e-9)
    assert np.allclose(out[:, -3], J, rtol=1e-7, atol=1e-9)
    assert np.array_equal(out[:, -1].astype(bool), J > th)
    assert 0 < (J > th).sum() and not (J[base.t < 30.0] > th).any()


# ---- malformed CSVs ------------------------------------------------------------------------------------

GOOD = "time,Q1,Q2,h1_meas,h2_meas,h3_meas\n0.0,1,2,45,15,30\n0.2,1,2,45,15,30\n0.4,1,2,45,15,30\n"


@pytest.mark.parametrize("text,where", [
    ("time,Q1,h1_meas,h2_meas,h3_meas\n0.0,1,45,15,30\n", "column Q2"),
    ("t,Q1,Q2,h1_meas,h2_meas,h3_meas\n0.0,1,2,45,15,30\n", "column 1"),
    (GOOD.replace("0.2,1,2,45", "0.2,1,x,45"), "row 3, column Q2"),
    (GOOD.replace("0.2,1,2,45,15,30", "0.2,1,2,45,,30"), "row 3, column h2_meas"),
    (GOOD.replace("0.4,1,2,45,15,30", "0.4,1,2,nan,15,30"), "row 4, column h1_meas"),
    (GOOD.replace("0.4,", "0.41,"), "row 4, column time"),
    (GOOD.replace("0.2,1,2,45,15,30", "0.2,1,2,45,15"), "row 3"),
    ("", "header"),
    ("time,Q1,Q2,h1_meas,h2_meas,h3_meas\n", "row 2"),
    ("time,Q1,Q1,Q2,h1_meas,h2_meas,h3_meas\n0,1,1,2,45,15,30\n", "column Q1"),
])
def test_malformed_csv(tmp_path, text, where):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(SpecError) as exc:
        read_measurements(path, ("Q1", "Q2"), ("h1_meas", "h2_meas", "h3_meas"), 0.2)
    msg = str(exc.value)
    assert str(path) in msg and where in msg, msg
    assert exc.value.exit_code == 2


def test_good_csv_and_sampling_tolerance(tmp_path):
    path = tmp_path / "ok.csv"
    path.write_text(GOOD.replace("0.4,", "0.4000001,").replace("time,Q1,Q2", "time,Q2,Q1"))  # 2.5e-7 relative
    t, U, Y = read_measurements(path, ("Q1", "Q2"), ("h1_meas", "h2_meas", "h3_meas"), 0.2)
    assert t.size == 3 and np.allclose(U[0], [2, 1]) and np.allclose(Y[0], [45, 15, 30])


def test_run_monitor_missing_file_is_spec_error(tmp_path):
    with pytest.raises(SpecError) as exc:
        run_monitor("three_tank", tmp_path / "nope.csv", tmp_path / "o.csv")
    assert "nope.csv" in str(exc.value)

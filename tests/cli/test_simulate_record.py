"""`fdi simulate` records the design's first Monte Carlo run as a CSV that `fdi monitor` reads; the
coordinates convention is checked on the data (fdi_cli.simulate.record, fdi_cli.monitor)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from click.testing import CliRunner

from fdi_cli.cli import main


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def read(path):
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], float)


def test_the_recording_is_the_first_monte_carlo_run(tmp_path):
    from fdi_cli.pipeline import run_design
    from fdi_cli.spec import load_spec

    res = invoke("simulate", "three_tank", "--offsets", "none", "--out", tmp_path / "run.csv", "--json")
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["coordinates"] == "deviation"
    head, data = read(tmp_path / "run.csv")
    assert head == ["time", "Q1", "Q2", "h1_meas", "h2_meas", "h3_meas"]
    out = run_design(load_spec("three_tank"))
    assert np.allclose(data[:, 0], out.signals["t"], rtol=0, atol=1e-12)
    assert np.allclose(data[:, 3:], out.signals["y0"], rtol=1e-12, atol=1e-12)
    assert np.allclose(data[:, 1:3], out.signals["u0"], rtol=1e-12, atol=1e-12)


def test_simulate_then_monitor_alarms_after_the_onset(tmp_path):
    run = tmp_path / "run.csv"
    res = invoke("simulate", "three_tank", "--scenario", "sensor1_offset_5cm", "--out", run)
    assert res.exit_code == 0, res.output
    assert "absolute coordinates" in res.output  # the spec has an operating point
    res = invoke("monitor", "three_tank", "--data", run, "--out", tmp_path / "mon.csv", "--runs", 20, "--json")
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    assert summary["alarm_samples"] > 0 and summary["first_alarm_time"] >= 12.0  # the offset starts at 12 s
    # the console says the same in words: the threshold it used (to 4 digits), the alarms, each file once
    res = invoke("monitor", "three_tank", "--data", run, "--out", tmp_path / "mon.csv", "--runs", 20)
    assert res.exit_code == 0, res.output
    th = summary["threshold"]
    assert f"threshold ({th['method']}, {th['function']}, window {th['window']:g} s): {th['value']:.4g}" in res.output
    assert (f"alarm in {summary['alarm_samples']} of {summary['samples']} samples, "
            f"first at t = {summary['first_alarm_time']:.4g} s") in res.output
    assert res.output.count("mon.csv") == 1 and "csv_out" not in res.output
    res = invoke("monitor", "three_tank", "--data", run, "--out", tmp_path / "mon.csv", "--threshold", 1e12)
    assert res.exit_code == 0 and "threshold (given): 1e+12" in res.output and "no alarm in" in res.output


@pytest.mark.parametrize("written,read_as", [("none", "auto"), ("operating-point", "none")])
def test_data_in_the_other_coordinates_are_refused(tmp_path, written, read_as):
    run = tmp_path / "run.csv"
    assert invoke("simulate", "three_tank", "--offsets", written, "--out", run).exit_code == 0
    res = invoke("monitor", "three_tank", "--data", run, "--offsets", read_as, "--out", tmp_path / "m.csv")
    assert res.exit_code == 2, res.output
    assert "--offsets" in res.output and "operating point" in res.output and "Traceback" not in res.output


def test_unknown_scenario_and_foreign_output_are_refused(tmp_path):
    res = invoke("simulate", "three_tank", "--scenario", "nope", "--out", tmp_path / "r.csv")
    assert res.exit_code == 2 and "sensor1_offset_5cm" in res.output
    mine = tmp_path / "mine.csv"
    mine.write_text("a,b\n1,2\n")
    res = invoke("simulate", "three_tank", "--out", mine)
    assert res.exit_code == 2 and "does not overwrite" in res.output
    assert mine.read_text() == "a,b\n1,2\n"
    assert invoke("simulate", "three_tank", "--out", tmp_path / "r.csv").exit_code == 0
    assert invoke("simulate", "three_tank", "--out", tmp_path / "r.csv").exit_code == 0  # its own recording


def test_duration_is_in_seconds_for_a_discrete_plant_as_documented(tmp_path):
    """simulation.duration is seconds whatever the domain: 20 s at ts = 0.1 are 201 samples, at t = 0, 0.1, …, 20;
    the spec reference (generated from the schema) says so."""
    from fdi_cli.spec.format import json_schema

    spec = {"fdi": 1, "name": "disc", "plant": {"domain": "discrete", "ts": 0.1, "A": [[0.5]], "B": [[1.0]],
                                                 "C": [[1.0]]},
            "faults": [{"name": "s", "kind": "sensor", "output": "y1"}], "design": {"method": "fdf"},
            "simulation": {"duration": 20.0, "scenarios": [{"name": "o", "fault": "s", "shape": "step",
                                                            "start": 10.0, "magnitude": 1.0}]}}
    (tmp_path / "disc.yaml").write_text(json.dumps(spec))
    res = invoke("simulate", tmp_path / "disc.yaml", "--out", tmp_path / "run.csv", "--json")
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["samples"] == 201
    t = read(tmp_path / "run.csv")[1][:, 0]
    assert t[0] == 0.0 and t[-1] == pytest.approx(20.0, rel=1e-12)
    doc = json_schema()["properties"]["simulation"]["properties"]["duration"]["description"]
    assert "[s]" in doc and "samples for discrete" not in doc and "201" not in doc and "duration / ts + 1" in doc

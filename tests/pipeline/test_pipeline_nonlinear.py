"""The nonlinear plant in the assessment (issue 9) and `fdi monitor` through the command line."""

import json

import numpy as np
import yaml
from click.testing import CliRunner

from fdi_cli.cli import main
from fdi_cli.spec import BENCHMARK_DIR


def _spec_with(tmp_path, name, scenarios=None, **sim):
    """The benchmark ``name`` without its requirements, ``sim`` updating its simulation section and, with
    ``scenarios``, only the scenarios of these names."""
    data = yaml.safe_load((BENCHMARK_DIR / f"{name}.yaml").read_text())
    data["simulation"].update(sim)
    if scenarios is not None:
        data["simulation"]["scenarios"] = [s for s in data["simulation"]["scenarios"] if s["name"] in scenarios]
    data.pop("requirements", None)
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def test_three_tank_assessed_on_the_nonlinear_plant(tmp_path):
    from fdi_cli.pipeline import run_design
    from fdi_cli.report.jsonout import finite_json, result_json
    from fdi_cli.report.markdown import render
    from fdi_cli.spec import load_spec

    # only the scenario checked here: each scenario is one more nonlinear simulation (~5 s); the figures of a
    # report are not read, so the pipeline runs in process and the report text is rendered without them
    # (`fdi design` on a nonlinear plant through the command line: tests/report/test_status.py)
    p = _spec_with(tmp_path, "three_tank", ["sensor1_offset_5cm"], plant="nonlinear", runs=20, duration=200.0)
    out = run_design(load_spec(str(p)))
    result = json.loads(json.dumps(finite_json(result_json(out)), allow_nan=False))
    assert result["requirements_met"] and not result["requirements_declared"]
    a = result["assessment"]
    assert a["plant"] == "nonlinear"
    # the Torricelli model linearises to (3.66) within the printed rounding (1 % at the exact equilibrium)
    assert a["linearisation"]["worst_relative"] < 0.02
    # the 5 cm offset of sensor 1 (Examples 10.1/11.1) is seen on the true plant as on the linear one
    assert a["scenarios"]["sensor1_offset_5cm"]["fdr"] == 1.0
    assert "Simulated plant: the nonlinear model" in render(out, result, {"scenarios": {}})


def test_nonlinear_simulation_needs_a_nonlinear_model(tmp_path):
    p = _spec_with(tmp_path, "vehicle_lateral", plant="nonlinear")
    res = CliRunner().invoke(main, ["validate", str(p)])
    assert res.exit_code == 2 and "simulation.plant" in res.output


def test_monitor_command(tmp_path):
    ts, n = 0.2, 200
    t = np.arange(n) * ts
    cols = ["time", "Q1", "Q2", "h1_meas", "h2_meas", "h3_meas"]
    data = np.zeros((n, 6))
    data[:, 0] = t
    data[100:, 3] = 5.0  # a 5 cm offset of sensor 1 at t = 20 s, in deviation coordinates
    csv_in = tmp_path / "run.csv"
    csv_in.write_text(",".join(cols) + "\n" + "\n".join(",".join(f"{v:.10g}" for v in row) for row in data) + "\n")
    out = tmp_path / "mon.csv"
    res = CliRunner().invoke(main, ["monitor", "three_tank", "--data", str(csv_in), "--out", str(out),
                                    "--offsets", "none", "--threshold", "1.0", "--json"])
    assert res.exit_code == 0, res.output
    rows = out.read_text().splitlines()
    header = rows[0].split(",")
    assert header[0] == "time" and header[-3:] == ["J", "threshold", "alarm"]
    alarm = np.array([float(r.split(",")[-1]) for r in rows[1:]])
    assert not alarm[:100].any() and alarm[100:].any()  # silent before the offset, alarm after it
    bad = tmp_path / "bad.csv"
    bad.write_text("time,Q1,Q2,h1_meas,h2_meas\n0,0,0,0,0\n")  # h3_meas missing
    res = CliRunner().invoke(main, ["monitor", "three_tank", "--data", str(bad)])
    assert res.exit_code == 2 and "h3_meas" in res.output

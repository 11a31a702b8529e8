"""fdi sweep (fdi_cli/sweep.py): the table's shape, the files written, and a bad --param (exit 2 naming it)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

TANK = """fdi: 1
name: tank
plant: {domain: continuous, ts: 0.1, A: [[-1.0]], B: [[1.0]], C: [[1.0]]}
disturbances:
  - {name: d, B: [0.1], D: [0.0], bound: {l2: 1.0}}
faults:
  - {name: sensor, kind: sensor, output: y1}
design: {method: fdf, options: {poles: [-5.0]}}
evaluation: {function: rms, window: 2.0, threshold: {method: norm}}
simulation:
  duration: 20.0
  input: {kind: step, value: [1.0]}
  runs: 64
  scenarios:
    - {name: small, fault: sensor, shape: step, start: 10.0, magnitude: 0.05}
    - {name: large, fault: sensor, shape: step, start: 10.0, magnitude: 0.5}
"""


def _fdi(*args):
    return subprocess.run([sys.executable, "-m", "fdi_cli", *args], capture_output=True, text=True, timeout=120)


def test_sweep_writes_one_row_per_point_and_scenario(tmp_path):
    spec = tmp_path / "tank.yaml"
    spec.write_text(TANK)
    out = tmp_path / "sw"
    res = _fdi("sweep", str(spec), "--param", "design.options.poles=[-2.0],[-5.0],[-8.0]",
               "--param", "simulation.scenarios.small.magnitude=0.02,0.1", "--out", str(out), "--json")
    assert res.returncode == 0, res.stderr
    rows = json.loads(res.stdout)
    assert len(rows) == 3 * 2
    assert [r["params"] for r in rows[:2]] == [{"design.options.poles": [-2.0], "simulation.scenarios.small.magnitude": m}
                                               for m in (0.02, 0.1)]
    with open(out / "sweep.csv", newline="") as fh:
        table = list(csv.reader(fh))
    assert table[0][:2] == ["design.options.poles", "simulation.scenarios.small.magnitude"]
    assert len(table) == 1 + 6 * 2  # header + (points × scenarios)
    assert {r[table[0].index("scenario")] for r in table[1:]} == {"small", "large"}
    assert sorted(p.name for p in out.iterdir()) == [".fdi-report", "delay_far.png", "detectable_far.png", "roc.png",
                                                       "sweep.csv", "sweep.json"]
    # the smallest detectable step of the scenario's fault: fixed by the design, not by the fault size swept
    sizes = {(r["params"]["design.options.poles"][0], r["params"]["simulation.scenarios.small.magnitude"]):
             r["scenarios"]["small"]["smallest_detectable_step"] for r in rows}
    assert all(isinstance(v, float) and v > 0 for v in sizes.values())
    assert sizes[(-5.0, 0.02)] == sizes[(-5.0, 0.1)]
    assert "smallest_detectable_step" in table[0]
    # a larger fault is detected at least as often at the same design (the sweep really changed the spec)
    for r in rows:
        assert r["scenarios"]["large"]["fdr"] >= r["scenarios"]["small"]["fdr"]
    fdr = {(r["params"]["design.options.poles"][0], r["params"]["simulation.scenarios.small.magnitude"]):
           r["scenarios"]["small"]["fdr"] for r in rows}
    assert fdr[(-5.0, 0.1)] >= fdr[(-5.0, 0.02)]


def test_a_bad_param_is_exit_2_naming_the_key_and_writes_nothing(tmp_path):
    spec = tmp_path / "tank.yaml"
    spec.write_text(TANK)
    out = tmp_path / "sw"
    for param, named in (("design.optons.poles=[-1.0]", "design.optons.poles"),
                         ("simulation.scenarios.nope.magnitude=1", "simulation.scenarios.nope.magnitude"),
                         ("evaluation.threshold.method=nonsense", "evaluation.threshold.method"),
                         ("design.method", "design.method")):
        res = _fdi("sweep", str(spec), "--param", param, "--out", str(out))
        assert res.returncode == 2, (param, res.stderr)
        assert named in res.stderr
        assert not Path(out).exists()


def test_a_foreign_file_in_the_out_folder_is_refused_and_kept(tmp_path):
    spec = tmp_path / "tank.yaml"
    spec.write_text(TANK)
    out = tmp_path / "sw"
    out.mkdir()
    (out / "mine.txt").write_text("keep")
    res = _fdi("sweep", str(spec), "--param", "evaluation.threshold.margin=1.0,2.0", "--out", str(out))
    assert res.returncode == 2 and "mine.txt" in res.stderr
    assert (out / "mine.txt").read_text() == "keep"


def test_the_console_sweep_table_gives_4_significant_digits():
    from fdi_cli.report.console import sweep_text

    text = sweep_text(["design.options.poles", "threshold", "fdr", "error"],
                       [[[-2.0], 0.07071067811865475, 1.0, None], [[-5.0], 0.05656854249492377, 0.035, "x"]])
    assert text.splitlines() == ["design.options.poles\tthreshold\tfdr\terror", "[-2.0]\t0.07071\t1\t",
                                 "[-5.0]\t0.05657\t0.035\tx"]

"""The Python API (fdi_cli.api, exported lazily by ``import fdi_cli``): the same results as the command
line, python-control plants in and generators out, ``fdi export --format mat``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from benchmark_runs import RUNS, cli_design, shared
from click.testing import CliRunner

import fdi_cli as fdi
from fdi_cli.cli import main
from fdi_cli.errors import SpecError

ROOT = Path(__file__).resolve().parents[2]
control = pytest.importorskip("control")


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def _differences(a, b, path="") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{path}.{k}: only in one" for k in sorted(set(a) ^ set(b))]
        for k in sorted(set(a) & set(b)):
            out += _differences(a[k], b[k], f"{path}.{k}")
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: lengths {len(a)} != {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True)) for d in _differences(x, y, f"{path}[{i}]")]
    return [] if a == b else [f"{path}: {a!r} != {b!r}"]


@shared("dc_motor")
def test_design_reproduces_fdi_design_json_field_by_field():
    res = cli_design("dc_motor")[0]  # fdi design dc_motor --json --runs RUNS, shared (tests/benchmark_runs.py)
    assert res.exit_code in (0, 1), res.output
    cli = json.loads(res.stdout)
    api = fdi.design("dc_motor", runs=RUNS)
    for doc in (cli, api.json):
        doc.pop("report"), doc.pop("versions")
    assert json.loads(json.dumps(api.json)) == cli, _differences(json.loads(json.dumps(api.json)), cli)[:10]
    assert api.method == cli["design"]["method"] and api.far == cli["assessment"]["far"]
    text, page = repr(api), api._repr_html_()
    for what in (api.method, f"order {api.generator.order}", f"{api.threshold:.6g}", "FAR",
                 *api.verdicts, *(v["verdict"] for v in api.verdicts.values())):
        assert what in text and what in page, what
    assert page.startswith("<div>") and "<table>" in page


def test_to_control_has_the_frequency_response_of_the_exported_matrices():
    exported = fdi.export("dc_motor")
    g = fdi.to_control(exported)
    assert list(g.input_labels) == exported["inputs"] and list(g.output_labels) == exported["outputs"]
    A, B, C, D = (np.asarray(exported[k], float) for k in "ABCD")
    for w in np.logspace(-2, 3, 12):
        ref = C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B) + D
        assert np.allclose(g(1j * w), ref, rtol=1e-10, atol=1e-12)
    design = fdi.design("dc_motor", simulate=False)
    assert np.allclose(design.generator.to_control()(0.3j), g(0.3j), rtol=1e-12)


def _sections():
    return {"design": {"method": "fdf"}, "evaluation": {"function": "rms", "window": 1.0},
            "simulation": {"duration": 10.0, "runs": 20, "seed": 1,
                           "scenarios": [{"name": "offset", "fault": "f_y0", "shape": "step", "start": 5.0,
                                          "magnitude": 1.0}]}}


@pytest.mark.parametrize("kind", ["ss", "tf"])
def test_a_python_control_plant_designs(kind):
    if kind == "tf":
        sys_ = control.tf([[[1.0], [0.5]]], [[[1.0, 2.0, 1.0], [1.0, 3.0]]])  # 1 output, u and a disturbance
    else:
        sys_ = control.ss([[-1.0, 0.2], [0.0, -2.0]], [[1.0, 0.1], [0.5, 0.0]], [[1.0, 0.0]], [[0.0, 0.0]])
    spec = fdi.plant_from_control(sys_, faults=["y0"], disturbances=[{"input": 1, "bound": {"l2": 1.0}}], ts=0.05,
                                  name="from_control", **_sections())
    assert spec["plant"]["inputs"] == ["u0"] and spec["disturbances"][0]["name"] == "d1"
    res = fdi.design(spec)
    assert res.generator.order >= 1 and res.verdicts["offset"]["verdict"] == "detected"
    g = res.generator.to_control()
    assert g.ninputs == 2 and g.isctime()


def test_plant_from_control_refuses_by_name():
    sys_ = control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]])
    with pytest.raises(SpecError, match=r"faults\[0\]: 'nope' is neither a known input"):
        fdi.plant_from_control(sys_, faults=["nope"])
    with pytest.raises(SpecError, match=r"disturbances\[0\]: input column 3"):
        fdi.plant_from_control(sys_, disturbances=[3])
    with pytest.raises(SpecError, match=r"plant\.A"):
        fdi.load_spec({**fdi.plant_from_control(sys_, faults=["y0"], ts=0.1),
                       "plant": {"domain": "continuous", "ts": 0.1, "A": [[1.0, 2.0]], "C": [[1.0]]}})


def test_check_is_fdi_check_json():
    res = invoke("check", "dc_motor", "--json")
    assert json.loads(res.stdout) == json.loads(json.dumps(fdi.check("dc_motor")))


def test_export_mat_round_trips(tmp_path):
    from scipy.io import loadmat

    res = invoke("export", "dc_motor", "--format", "mat", "--out", tmp_path / "g.mat")
    assert res.exit_code == 0, res.output
    m = loadmat(tmp_path / "g.mat")
    exported = fdi.export("dc_motor")
    for k in "ABCD":
        assert np.array_equal(m[k], np.asarray(exported[k]))
    assert m["ts"].item() == 0.0  # continuous, as MATLAB's ss
    assert [str(x[0][0]) for x in m["inputs"]] == exported["inputs"]
    assert invoke("export", "dc_motor", "--format", "mat").exit_code == 2
    assert invoke("export", "dc_motor", "--format", "mat", "--out", tmp_path / "g.txt").exit_code == 2
    assert invoke("export", "dc_motor", "--format", "json").exit_code == 0


def test_import_is_lazy_and_the_design_package_still_resolves():
    code = ("import sys, fdi_cli; assert 'numpy' not in sys.modules; assert callable(fdi_cli.load_spec)\n"
            "import fdi_cli.design.registry as r; assert fdi_cli.design.registry is r; assert callable(fdi_cli.design)")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr

"""Command-line contracts (DESIGN §5 exit codes, §6 JSON)."""

from __future__ import annotations

import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from benchmark_runs import RUNS, cli_design, pipeline_design, shared
from click.testing import CliRunner
from conftest import small_spec

from fdi_cli.cli import main

BENCHMARKS = ["dc_motor", "inverted_pendulum", "three_tank", "vehicle_lateral", "ehsa"]


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def test_help_does_not_import_heavy_libraries():
    code = ("import sys\nfrom fdi_cli.cli import main\n"
            "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
            "print('HEAVY=' + ','.join(m for m in ('scipy', 'cvxpy', 'matplotlib', 'control') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("HEAVY=")][0]
    assert line == "HEAVY=", f"fdi --help imported {line[6:]}"


def test_validate_every_benchmark():
    for b in BENCHMARKS:
        res = invoke("validate", b)
        assert res.exit_code == 0, (b, res.output)
    res = invoke("validate", *BENCHMARKS, "--json")
    assert res.exit_code == 0
    assert [r["spec"] for r in json.loads(res.stdout)] == BENCHMARKS


RESULT_KEYS = {"spec", "design", "threshold", "assessment", "requirements_met", "report"}
DESIGN_KEYS = {"method", "options", "order", "poles", "stable", "indices"}
THRESHOLD_KEYS = {"function", "window", "value", "method"}
ASSESS_KEYS = {"runs", "seed", "far", "fdr", "delay"}


def _numbers(x, path=""):
    """Every number in a JSON tree, by path (for reproducibility checks)."""
    if isinstance(x, dict):
        for k, v in x.items():
            yield from _numbers(v, f"{path}.{k}")
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from _numbers(v, f"{path}[{i}]")
    elif isinstance(x, int | float) and not isinstance(x, bool):
        yield path, x


@pytest.mark.parametrize("bench", [pytest.param(b, marks=shared(b)) for b in ("dc_motor", "ehsa")])
def test_design_json_contract_and_report(bench):
    # the design and its report are shared with the tests that read them (tests/benchmark_runs.py)
    res, out = cli_design(bench)
    assert res.exit_code in (0, 1), res.output  # 1 only if a requirement is not met at RUNS runs
    data = json.loads(res.stdout)
    assert RESULT_KEYS <= set(data)
    assert DESIGN_KEYS <= set(data["design"])
    assert THRESHOLD_KEYS <= set(data["threshold"])
    assert ASSESS_KEYS <= set(data["assessment"])
    assert {"html", "md"} <= set(data["report"])
    assert data["spec"] == bench and data["assessment"]["runs"] == RUNS
    assert res.exit_code == (0 if data["requirements_met"] else 1)
    assert isinstance(data["assessment"]["fdr"], dict) and set(data["assessment"]["fdr"]) == set(data["assessment"]["delay"])
    html = (out / "report.html").read_text()
    assert "data:image/png;base64" in html
    assert "<img" in html and "src='frequency.png'" not in html  # self-contained
    assert (out / "report.md").exists() and (out / "result.json").exists()
    assert list(out.glob("*.png"))
    assert Path(data["report"]["html"]) == out / "report.html"
    # same seed ⇒ identical numbers: a second, independent run of the pipeline (in process, with its own report)
    a = json.loads((out / "result.json").read_text())
    b = pipeline_design(bench)[2]
    na = dict(_numbers({k: v for k, v in a.items() if k not in ("report",)}))
    nb = dict(_numbers({k: v for k, v in b.items() if k not in ("report",)}))
    assert b["requirements_met"] == a["requirements_met"]
    assert na == nb


def test_requirement_not_met_exits_1(write_spec, tmp_path):
    spec = small_spec("tiny_fault", requirements={"fdr": 1.0})
    spec["simulation"]["scenarios"][0]["magnitude"] = 1e-9  # far below the norm threshold
    res = invoke("design", write_spec(spec), "--out", tmp_path / "r", "--json")
    assert res.exit_code == 1, res.output
    data = json.loads(res.stdout)
    assert data["requirements_met"] is False
    assert data["assessment"]["fdr"]["s1"] < 1.0


def test_good_spec_exits_0(write_spec, tmp_path):
    spec = small_spec("big_fault", requirements={"fdr": 0.9, "far": 0.0})
    res = invoke("design", write_spec(spec), "--out", tmp_path / "r", "--json")
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["requirements_met"] is True


def test_method_not_applicable_exits_3_without_report(write_spec, tmp_path):
    # A = diag(1, -1), C = [0 1]: the unstable mode λ = 1 is unobservable ⇒ (C, A) not detectable (Sec. 5.4)
    spec = {"fdi": 1, "name": "undetectable",
            "plant": {"domain": "continuous", "ts": 0.1, "A": [[1.0, 0.0], [0.0, -1.0]], "B": [[1.0], [1.0]],
                      "C": [[0.0, 1.0]]},
            "faults": [{"name": "f", "kind": "sensor", "output": "y1"}],
            "design": {"method": "fdf"},
            "simulation": {"duration": 5.0, "runs": 10}}
    out = tmp_path / "never"
    res = invoke("design", write_spec(spec), "--out", out)
    assert res.exit_code == 3, res.output
    assert "detectable" in res.output and "fdf" in res.output
    assert "Traceback" not in res.output
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".never")]  # no temp folder left


def test_invalid_spec_exits_2(write_spec):
    spec = small_spec("bad")
    spec["plant"]["Aa"] = spec["plant"].pop("A")
    res = invoke("design", write_spec(spec))
    assert res.exit_code == 2
    assert "plant.Aa" in res.output and "Traceback" not in res.output


def test_batch_junit_and_max_exit_code(tmp_path):
    from conftest import dump_spec

    d = tmp_path / "specs"
    d.mkdir()
    dump_spec(small_spec("good1"), d / "good1.yaml")
    dump_spec(small_spec("good2", requirements={"fdr": 0.9}), d / "good2.yaml")
    bad = small_spec("bad")
    bad["faults"][0]["kind"] = "sensr"
    dump_spec(bad, d / "bad.yaml")
    junit = tmp_path / "junit.xml"
    res = invoke("batch", d, "--junit", junit, "--out", tmp_path / "reports")
    assert res.exit_code == 2, res.output  # max of (0, 0, 2)
    root = ET.parse(junit).getroot()
    suite = root if root.tag == "testsuite" else root.find("testsuite")
    cases = suite.findall("testcase")
    assert len(cases) == 3
    assert int(suite.get("tests")) == 3
    names = {c.get("name") for c in cases}
    assert {"good1", "good2"} <= names
    errs = [c for c in cases if c.find("error") is not None or c.find("failure") is not None]
    assert len(errs) == 1
    assert (tmp_path / "reports" / "good1" / "result.json").exists()


def test_methods_json():
    res = invoke("methods", "--json")
    assert res.exit_code == 0
    rows = {r["name"]: r for r in json.loads(res.stdout)}
    for name in ("fdf", "parity"):
        assert name in rows
        assert "Sec." in rows[name]["section"]
        assert isinstance(rows[name]["options"], dict) and rows[name]["options"]
    assert {"poles", "L", "V"} <= set(rows["fdf"]["options"])
    assert {"order", "poles"} <= set(rows["parity"]["options"])


def test_schema_is_json():
    res = invoke("schema")
    assert res.exit_code == 0
    sch = json.loads(res.stdout)
    assert sch["type"] == "object" and "plant" in sch["properties"]

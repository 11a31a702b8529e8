"""Report sections that depend on the threshold method: the χ² statistic against its distribution."""

import yaml
from benchmark_runs import RUNS, cli_design, pipeline_design, shared
from click.testing import CliRunner

from fdi_cli.cli import main
from fdi_cli.spec import BENCHMARK_DIR


def test_chi2_threshold_report_has_the_statistic_histogram(tmp_path):
    data = yaml.safe_load((BENCHMARK_DIR / "three_tank.yaml").read_text())
    data["evaluation"] = {"function": "chi2", "window": 3.2, "threshold": {"method": "chi2", "far": 0.01}}
    data["simulation"].update(runs=20, duration=300.0)
    data.pop("requirements")
    p = tmp_path / "tt.yaml"
    p.write_text(yaml.safe_dump(data))
    res = CliRunner().invoke(main, ["design", str(p), "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "r" / "statistic.png").exists()
    assert "χ² distribution its threshold rests on" in (tmp_path / "r" / "report.md").read_text()


@shared("dc_motor")
def test_far_under_the_declared_uncertainty():
    """DC motor (Example 9.1: |Δ| <= 100 on the input gain) with its norm threshold: runs over sampled
    plants report their FAR, and the rigorous threshold holds there too (FAR 0); the report says so."""
    import json

    res, out = cli_design("dc_motor")  # fdi design dc_motor --runs RUNS, shared (tests/benchmark_runs.py)
    assert res.exit_code == 0, res.output
    fu = json.loads((out / "result.json").read_text())["assessment"]["far_uncertain"]
    # the runs spread over min(runs, 50) sampled plants (fdi_cli.assessment._under_uncertainty)
    assert fu["uncertainty"] == "norm_bounded" and fu["plants"] == min(RUNS, 50) and fu["runs"] == RUNS
    assert fu["far"] == 0.0 and fu["diverged_runs"] == 0
    assert "Under the declared norm_bounded uncertainty" in (out / "report.md").read_text()


@shared("three_tank")
def test_design_matrices_and_uncertainty_table_in_report():
    """The three-tank design (fdf, polytopic Δ): L in result.json gives the exported generator's A − LC, inline
    in the report; the nominal/worst-sampled table is there with the design's nominal ‖R_d‖∞."""
    import json

    import numpy as np

    # run_design + write_report at RUNS runs, shared (tests/benchmark_runs.py); not this test's subject: the
    # spec's FAR requirement is also checked on the sampled plants (not met: exit 1)
    _, _, result, folder = pipeline_design("three_tank")
    d = result["designs"][0]
    exp = CliRunner().invoke(main, ["export", "three_tank", "--json"])
    A_gen = np.array(json.loads(exp.output)["A"])
    from fdi_cli.spec import load_spec

    p = load_spec("three_tank").plant
    L = np.array(d["matrices"]["L"])
    assert np.allclose(p.A - L @ p.C, A_gen, rtol=1e-9, atol=1e-9 * np.abs(A_gen).max())
    md = (folder / "report.md").read_text()
    assert "Design matrices:" in md and "| L (3 × 3) | 1 | 2 | 3 |" in md  # a table, one entry a cell
    row = next(r for r in md.splitlines() if r.startswith("| design |"))
    assert float(row.split("|")[2]) == float(f"{d['indices']['Rd_hinf']:.4g}")


def test_threshold_generator_parts_table(tmp_path):
    """A `generator` threshold reports its parts with γ (no "gain" key): the report's parts table shows them
    (before: KeyError 'gain', exit 1 as an internal error)."""
    import json

    from fdi_cli.pipeline import run_design
    from fdi_cli.report.jsonout import finite_json, result_json
    from fdi_cli.report.markdown import render
    from fdi_cli.spec import load_spec

    data = yaml.safe_load((BENCHMARK_DIR / "dc_motor.yaml").read_text())
    data["evaluation"]["threshold"] = {"method": "generator"}
    data["simulation"].update(runs=20)
    p = tmp_path / "dc.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    # the report's figures are not read: the pipeline in process, the report text rendered without them
    out = run_design(load_spec(str(p)))
    result = json.loads(json.dumps(finite_json(result_json(out))))
    assert result["requirements_met"]  # fdi design would exit 0
    parts = result["threshold"]["parts"]
    md = render(out, result, {"scenarios": {}})
    assert parts and all("gamma" in q and "gain" not in q for q in parts)
    assert all(f"| {q['disturbance']} |" in md for q in parts)

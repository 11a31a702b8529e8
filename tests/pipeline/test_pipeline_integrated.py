"""The integrated design (Ding 2008, Ch. 12) through the pipeline: the same-FAR comparison of
Sec. 12.2.4 lands in result.json and the report."""

import json

from click.testing import CliRunner

from fdi_cli.cli import main


def test_integrated_comparison_in_result_and_report(tmp_path):
    out = tmp_path / "r"
    res = CliRunner().invoke(main, ["design", "vehicle_lateral", "--method", "integrated", "--runs", "20",
                                    "--out", str(out)])
    assert res.exit_code in (0, 1), res.output
    result = json.loads((out / "result.json").read_text())
    cmp = result["integrated_comparison"]
    assert cmp["methods"]["integrated"]["applies"]
    # vehicle: F_d is rank deficient, so the general (regularised, Alg. 12.1) form is used, for which
    # Thm 12.6's optimality is only approximate (tested on Examples 12.2/12.3 in test_integrated.py);
    # here every declared fault of unit energy is detected at FAR 0 for every admissible d
    for fault, fr in cmp["faults"].items():
        r = fr["results"]["integrated"]
        assert r["margin"] > 1 and r["detected_for_all_d"], (fault, r)
    assert "## Methods at the same FAR" in (out / "report.md").read_text()

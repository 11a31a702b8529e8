"""A residual bank through the whole pipeline: per-group thresholds, decisions, confusion matrix, and
the report's isolation section (Ding 2008, Ch. 13: DOS on the vehicle benchmark, Sec. 13.5.1)."""

import json

from click.testing import CliRunner

from fdi_cli.cli import main


def test_dos_bank_end_to_end(tmp_path):
    out = tmp_path / "dos"
    res = CliRunner().invoke(main, ["design", "vehicle_lateral", "--method", "dos", "--runs", "40",
                                    "--out", str(out), "--json"])
    assert res.exit_code in (0, 1), res.output  # requirements of the fdf design may not hold for the bank
    result = json.loads((out / "result.json").read_text())
    design = result["design"]
    assert design["groups"] and design["signatures"]
    iso = result["assessment"]["isolation"]
    cm = iso["confusion_matrix"]
    # each row of the confusion matrix is a distribution over the decisions
    for row in cm["rates"]:
        assert abs(sum(row) - 1.0) < 1e-12
    # the lateral-acceleration sensor fault (its own residual, 2 m/s^2 offset, FDR 1 in the bench) is
    # isolated unless a noise alarm of the other group (FAR 0.01 split over 2 groups) makes it ambiguous
    assert iso["scenarios"]["lat_acc_offset_2"]["rates"]["correct"] >= 0.9
    # a decision never names a fault outside the table
    assert set(cm["rows"]) <= set(iso["signature_table"]["faults"])
    md = (out / "report.md").read_text()
    assert "## Fault isolation" in md and (out / "signatures.png").exists() and (out / "residual_grid.png").exists()

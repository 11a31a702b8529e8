"""Decision margins of the achievable signatures (analysis/signatures.py): without any residual space nothing is
"kept" by a rank test, so no small-margin warning (it used to report a kept singular value of 0)."""

from report.test_report_layout import readme_minimal_spec

from fdi_cli.analysis import check_plant
from fdi_cli.spec import load_spec


def test_no_residual_space_gives_no_margin_warning(tmp_path):
    import yaml

    path = tmp_path / "tank.yaml"
    path.write_text(yaml.safe_dump(readme_minimal_spec()))
    res = check_plant(load_spec(str(path)).plant)
    assert res["signature_details"]["margins"]["subset_rank"]["kept_min"] is None
    assert not any("small decision margin" in w for w in res["warnings"])

"""Reports at size: fault signatures as a table (heat map in HTML), decoupled transfers printed as
"0 (decoupled, …)", a bank's group layout in `fdi export --json` (checked by composing each group's rows
with the plant from the raw arrays)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import dump_spec, plant_spec_dict, random_plant

from fdi_cli.cli import main
from fdi_cli.numerics.defaults import defaults
from fdi_cli.report.html import render_html
from fdi_cli.report.markdown import SIGNATURE_MARKS, _fault_gain, _rd, _signature_section


def test_signatures_are_a_table_one_row_per_signature(tmp_path):
    chk = {"faults": ["fa", "fb", "fc"], "strong_at": "dc",
           "signatures": {"weak": ["001", "110", "111"], "strong": ["001", "111"]}}
    md = _signature_section(chk)
    rows = [r for r in md if r.startswith("| s") and not r.startswith("| signature")]
    on, off = SIGNATURE_MARKS["1"], SIGNATURE_MARKS["0"]
    assert rows == [f"| s1 | {off} | {off} | {on} | strong |", f"| s2 | {on} | {on} | {off} | weak only |",
                    f"| s3 | {on} | {on} | {on} | strong |"]
    assert "3, 2 of them also strong (nonzero at DC)" in md[0]
    html = render_html("\n".join(md), tmp_path, "t")
    assert html.count("class='sig1'") == 6 and html.count("class='sig0'") == 3


def test_many_signatures_are_cut_with_a_pointer_to_the_json():
    weak = [format(i, "06b") for i in range(1, 64)]
    md = _signature_section({"faults": list("abcdef"), "signatures": {"weak": weak, "strong": []}})
    assert sum(r.startswith("| s") and not r.startswith("| signature") for r in md) == 40
    assert any("23 more signatures (`fdi check --json` lists all)" in r for r in md)


def test_decoupled_transfers_print_as_zero_not_as_rounding_or_infinity():
    floor = defaults["decoupling_rtol"]
    dec = {"Rd_relative": 3e-14, "Rd_hinf": 2.1e-13, "Rd_h2": "inf", "hminus_hinf_ratio": 4e12}
    assert _rd(dec, "Rd_hinf") == _rd(dec, "Rd_h2") == f"0 (decoupled, relative 3.0e-14 ≤ {floor:g})"
    assert _rd(dec, "hminus_hinf_ratio") == "∞ (R_d decoupled)"
    seen = {"Rd_relative": 0.3, "Rd_hinf": 1.5, "Rd_h2": 0.7, "hminus_hinf_ratio": 0.2}
    assert [_rd(seen, k) for k in ("Rd_hinf", "Rd_h2", "hminus_hinf_ratio")] == [1.5, 0.7, 0.2]
    assert _rd({"Rd_hinf": 1.5}, "Rd_hinf") == 1.5  # no relative size recorded: the number as it is
    assert _fault_gain({"hinf": 1e-15, "relative_transfer": 1e-16}, "hinf").startswith("0 (decoupled")
    assert _fault_gain({"hinf": 2.0, "relative_transfer": 0.5}, "hinf") == 2.0


def _transfer(A, B, C, D, s):
    return C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B) + D if A.size else D


@pytest.mark.parametrize("method", ["dos", "gos"])
def test_export_names_each_groups_rows_and_faults(method, tmp_path):
    plant = random_plant(np.random.default_rng(3), n=4, m=3, ku=2, kd=1, kf=3, fault_kinds=["sensor"])
    path = dump_spec(plant_spec_dict(plant, "bank", None), tmp_path / "p.yaml")
    res = CliRunner().invoke(main, ["export", path, "--method", method, "--json"])
    assert res.exit_code == 0, res.output
    ex = json.loads(res.stdout)
    groups = ex["groups"]
    assert sorted(r for g in groups for r in g["rows"]) == list(range(len(ex["outputs"])))
    A, B, C, D = (np.asarray(ex[k], float) for k in "ABCD")
    A = A.reshape(len(ex["A"]), -1)
    ku = plant.ku
    for g in groups:
        assert g["residuals"] == [ex["outputs"][i] for i in g["rows"]]
        assert sorted(g["sensitive"] + g["insensitive"]) == sorted(plant.fault_names)
        for f in plant.faults:  # r_group = R_y G_yf f, composed here from the raw arrays
            gains = []
            for s in (0.7j, 2.0 + 1j, 5j):
                Ry = _transfer(A, B[:, ku:], C[g["rows"]], D[g["rows"]][:, ku:], s)
                Gf = _transfer(plant.A, plant.Ef[:, [f.column]], plant.C, plant.Ff[:, [f.column]], s)
                gains.append(np.linalg.norm(Ry @ Gf) / max(np.linalg.norm(Ry) * np.linalg.norm(Gf), 1e-300))
            if f.name in g["insensitive"]:
                assert max(gains) <= 1e-9, (g, f.name)
            else:
                assert max(gains) >= 1e-6, (g, f.name)
    single = CliRunner().invoke(main, ["export", path, "--method", "fdf", "--json"])
    assert single.exit_code == 0 and json.loads(single.stdout)["groups"] is None

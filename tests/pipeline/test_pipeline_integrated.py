"""The integrated design (Ding 2008, Ch. 12) through the pipeline: the same-FAR comparison of
Sec. 12.2.4 lands in result.json and the report."""

import json

import numpy as np
from click.testing import CliRunner
from conftest import plant_spec_dict, random_plant

from fdi_cli.cli import main


def _integrated_spec() -> dict:
    """A seeded 2-state plant (1 output, 1 l2-bounded disturbance, 1 sensor fault; integrated, h2h2 and
    hinf-to-hminus apply) whose comparison simulates ~1.2·10⁵ samples per generator (~3 s): this test checks that
    the comparison reaches result.json and the report, which does not depend on the plant's size (the benchmarks'
    fast modes make the grid 4·10⁵ samples, ~25 s on the vehicle; the comparison's optimality is tested on
    Examples 12.1–12.3 in tests/design/integrated/test_integrated.py, the vehicle's integrated design in
    tests/design/test_scaling.py)."""
    plant = random_plant(np.random.default_rng(4), 2, 1, 1, kd=1, kf=1, domain="continuous", ts=0.05,
                         bound_kind="l2", bound=1.0)
    sim = {"duration": 10.0, "runs": 10, "seed": 3,
           "scenarios": [{"name": "s1", "fault": "f1", "shape": "step", "start": 5.0, "magnitude": 100.0}]}
    return plant_spec_dict(plant, "integrated", "integrated", evaluation={"function": "rms", "window": 0.5},
                           simulation=sim)


def test_integrated_comparison_in_result_and_report(write_spec, tmp_path):
    out = tmp_path / "r"
    res = CliRunner().invoke(main, ["design", write_spec(_integrated_spec()), "--out", str(out)])
    assert res.exit_code in (0, 1), res.output
    result = json.loads((out / "result.json").read_text())
    cmp = result["integrated_comparison"]
    assert all(cmp["methods"][m]["applies"] for m in ("integrated", "h2h2", "hinf-to-hminus"))
    # the declared fault of unit energy is detected at FAR 0 for every admissible d
    assert set(cmp["faults"]) == {"f1"}
    for fault, fr in cmp["faults"].items():
        r = fr["results"]["integrated"]
        assert r["margin"] > 1 and r["detected_for_all_d"], (fault, r)
    assert "## Methods at the same FAR" in (out / "report.md").read_text()


def test_a_method_that_decouples_d_exactly_has_no_ratio_and_the_report_says_infinity(write_spec, tmp_path):
    """Two outputs, one disturbance: a method of the comparison decouples d exactly, its J_th is 0 and its margin
    null in result.json; the report writes ∞ (the fault reaches the residual) instead of failing on the null."""
    plant = random_plant(np.random.default_rng(4), 2, 2, 1, kd=1, kf=1, domain="continuous", ts=0.05,
                         bound_kind="l2", bound=1.0)
    sim = {"duration": 10.0, "runs": 10, "seed": 3,
           "scenarios": [{"name": "s1", "fault": "f1", "shape": "step", "start": 5.0, "magnitude": 100.0}]}
    spec = plant_spec_dict(plant, "integrated", "integrated", evaluation={"function": "rms", "window": 0.5},
                           simulation=sim)
    out = tmp_path / "r"
    res = CliRunner().invoke(main, ["design", write_spec(spec), "--out", str(out)])
    assert res.exit_code in (0, 1), res.output
    cmp = json.loads((out / "result.json").read_text())["integrated_comparison"]
    decoupled = [(m, r) for fr in cmp["faults"].values() for m, r in fr["results"].items() if r["margin"] is None]
    assert decoupled, cmp["faults"]
    text = (out / "report.md").read_text()
    assert "## Methods at the same FAR" in text
    if any(r["detected"] for _, r in decoupled):
        assert "∞" in text.split("## Methods at the same FAR")[1]

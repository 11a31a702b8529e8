"""The integrated design (Ding 2008, Ch. 12) through the pipeline: the same-FAR comparison of
Sec. 12.2.4 lands in result.json and the report."""

import json

import numpy as np
from click.testing import CliRunner
from conftest import plant_spec_dict, random_plant

from fdi_cli.cli import main


def _integrated_spec() -> dict:
    """A seeded 2-state plant (2 outputs, 1 l2-bounded disturbance, 2 faults) whose comparison simulates
    ~5·10⁴ samples per generator: this test checks that the comparison reaches result.json and the report,
    which does not depend on the plant's size (a benchmark's fast modes make the comparison grid 4·10⁵
    samples, ~25 s; its optimality is tested on Examples 12.1–12.3 in tests/design/integrated/test_integrated.py
    and the vehicle's integrated design in tests/design/test_scaling.py)."""
    plant = random_plant(np.random.default_rng(1), 2, 2, 1, kd=1, kf=2, domain="continuous", ts=0.05,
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
    assert cmp["methods"]["integrated"]["applies"]
    # every declared fault of unit energy is detected at FAR 0 for every admissible d (margins ~92 and ~11)
    assert set(cmp["faults"]) == {"f1", "f2"}
    for fault, fr in cmp["faults"].items():
        r = fr["results"]["integrated"]
        assert r["margin"] > 1 and r["detected_for_all_d"], (fault, r)
    assert "## Methods at the same FAR" in (out / "report.md").read_text()

"""Status warnings (issue #19, item 7): a nonlinear plant whose linearisation is off the spec's linear model beyond
``linearisation_rtol`` is a warning on the console and in result.json."""

import json

import pytest
import yaml
from click.testing import CliRunner

from fdi_cli.cli import main
from fdi_cli.numerics.defaults import defaults
from fdi_cli.report.status import assessment_warnings
from fdi_cli.spec import BENCHMARK_DIR


def _warnings(worst: float) -> list[str]:
    return assessment_warnings({}, {"far": 0.0, "linearisation": {"worst_relative": worst}})


def test_mismatch_beyond_the_tolerance_is_warned():
    tol = defaults["linearisation_rtol"]
    assert not _warnings(0.5 * tol)
    w = _warnings(2 * tol)
    assert len(w) == 1 and "linearisation" in w[0] and "linearisation_rtol" in w[0]


@pytest.mark.slow
def test_a_linear_model_half_off_warns_on_the_console_and_in_result_json(tmp_path):
    data = yaml.safe_load((BENCHMARK_DIR / "three_tank.yaml").read_text())
    data["plant"]["A"][0][0] *= 1.5  # the spec's linear model 50 % off in one entry
    # the linearisation is compared at the operating point, independently of the runs: one scenario of a 40 s run
    # (each scenario of a 150 s run is one more nonlinear simulation, ~4 s)
    data["simulation"].update(plant="nonlinear", runs=10, duration=40.0,
                              scenarios=[s for s in data["simulation"]["scenarios"] if s["name"] == "sensor1_offset_5cm"])
    data.pop("requirements")
    p = tmp_path / "tt.yaml"
    p.write_text(yaml.safe_dump(data))
    res = CliRunner().invoke(main, ["design", str(p), "--out", str(tmp_path / "r")])
    result = json.loads((tmp_path / "r" / "result.json").read_text())
    assert result["assessment"]["linearisation"]["worst_relative"] > defaults["linearisation_rtol"]
    assert any("linearisation differs" in w for w in result["warnings"])
    assert "linearisation differs" in res.output

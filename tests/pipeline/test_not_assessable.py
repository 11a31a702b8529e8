"""Requirements that a diverging simulation makes meaningless are "not assessable", never "met" (pipeline
``check_requirements``): a model set with one unstable model (its installation grows by e^{0.3 t}: a simulation
threshold over the models then rises to 1e6 over 60 s, 1e26 over 200 s, so every FAR is 0) and an open-loop unstable plant simulated
open loop. The console's first lines, the report and result.json say the same, and the run exits 1."""

from __future__ import annotations

import copy
import json

import pytest
import yaml
from click.testing import CliRunner

from fdi_cli.cli import main

A0 = [[-0.5, 1.0], [0.0, -1.0]]


def model_set_spec(unstable: bool = True) -> dict:
    models = [{"A": A0, "C": [[1.0, 0.0], [0.0, 1.0]]}, {"A": [[-0.4, 1.0], [0.0, -1.0]], "C": [[1.0, 0.0], [0.0, 1.0]]},
              {"A": [[0.3 if unstable else -0.3, 1.0], [0.0, -1.0]], "C": [[1.0, 0.0], [0.0, 1.0]]}]
    return {"fdi": 1, "name": "unstable_model",
            "plant": {"domain": "continuous", "ts": 0.05, "A": A0, "B": [[0.0], [1.0]], "C": [[1.0, 0.0], [0.0, 1.0]]},
            "disturbances": [{"name": "d", "B": [[0.1], [0.0]], "bound": {"l2": 1.0}}],
            "noise": {"measurement": {"covariance": [[1e-4, 0.0], [0.0, 1e-4]]}},
            "faults": [{"name": "fs", "kind": "sensor", "output": "y1"}],
            "uncertainty": {"multimodel": {"models": models, "nominal": 0}},
            "design": {"method": "fdf"},
            "evaluation": {"function": "rms", "window": 2.0,
                           "threshold": {"method": "simulation", "far": 0.05, "runs": 20,
                                         "options": {"plants": "sampled"}}},
            "requirements": {"far": 0.05},
            "simulation": {"duration": 60.0, "input": {"kind": "step", "value": [1.0]}, "runs": 10,
                           "scenarios": [{"name": "s1", "fault": "fs", "start": 30.0, "magnitude": 1.0}]}}


def run(tmp_path, d, name):
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(d))
    out = tmp_path / name
    human = CliRunner().invoke(main, ["design", str(path), "--out", str(out)])
    return human, json.loads((out / "result.json").read_text()), (out / "report.md").read_text()


def test_an_unstable_model_under_the_threshold_makes_every_requirement_unassessable(tmp_path):
    res, data, md = run(tmp_path, model_set_spec(), "set")
    assert res.exit_code == 1, res.output
    items = {i["what"]: i for i in data["requirements"]}
    assert set(items) == {"far", "far[sampled plants]", "installation[sampled plants]"}
    assert all(i["met"] is False and i["assessable"] is False for i in items.values())
    assert "1 of the 3 plants" in items["installation[sampled plants]"]["achieved_text"]
    assert data["requirements_met"] is False and data["requirements_assessable"] is False
    assert data["threshold"]["value"] > 1e5 and "the threshold is set over them" in data["threshold"]["not_assessable"]
    status = res.output.splitlines()[1]  # the console's second line, after the design line
    assert status.startswith("  requirements: not assessable: far <= 0.05, far[sampled plants] <= 0.05 — 1 of the 3")
    assert status.strip().removeprefix("requirements: ") in md and "| not assessable |" in md


def test_a_nominal_threshold_keeps_the_nominal_far_assessable(tmp_path):
    """The threshold on the nominal plant (no plants: sampled): the nominal FAR is assessed (and met); the FAR
    over the models is not assessable; with far_on: nominal nothing depends on the unstable model and the run
    passes, the warning naming it."""
    d = model_set_spec()
    d["evaluation"]["threshold"]["options"] = {"plants": "nominal"}
    d["requirements"]["far"] = 0.5  # the nominal FAR of 20 threshold runs at target 0.05 is itself noisy
    res, data, _ = run(tmp_path, d, "nominal")
    items = {i["what"]: i for i in data["requirements"]}
    assert items["far"]["met"] is True and "assessable" not in items["far"]
    assert items["far[sampled plants]"]["assessable"] is False and items["installation[sampled plants]"]["met"] is False
    assert res.exit_code == 1 and "not assessable: far[sampled plants] <= 0.5 — 1 of the 3" in res.output
    d["requirements"]["far_on"] = "nominal"
    res, data, _ = run(tmp_path, d, "far_on_nominal")
    assert res.exit_code == 0 and data["requirements_assessable"] is True and "requirements: met" in res.output
    assert any("1 of the 3 plants sampled" in w for w in data["warnings"])


def test_a_stable_model_set_is_assessed(tmp_path):
    d = model_set_spec(unstable=False)
    d["requirements"]["far"] = 0.5
    res, data, _ = run(tmp_path, d, "stable")
    assert data["requirements_assessable"] is True and "not_assessable" not in data["threshold"]
    assert all("assessable" not in i for i in data["requirements"])
    assert data["threshold"]["value"] < 10.0 and res.exit_code == 0, res.output


@pytest.mark.parametrize("controller", [False, True])
def test_a_diverging_nominal_simulation_is_not_assessable(tmp_path, controller):
    """An open-loop unstable plant simulated open loop, or a declared controller that destabilises it: every
    requirement is not assessable (before: "not met" beside a FAR 0 under a threshold of 1e30)."""
    d = copy.deepcopy(model_set_spec())
    del d["uncertainty"]
    d["evaluation"]["threshold"] = {"method": "norm"}
    d["plant"]["A"] = [[0.8, 1.0], [0.0, -1.0]] if not controller else A0
    if controller:
        d["controller"] = {"feedback": "positive", "D": [[3.0, 3.0]]}
    res, data, md = run(tmp_path, d, f"diverging_{controller}")
    assert res.exit_code == 1, res.output
    assert all(i["assessable"] is False and not i["met"] for i in data["requirements"])
    assert {i["what"] for i in data["requirements"]} == {"far", "simulation"}
    assert "requirements: not assessable: far <= 0.05 — " in res.output
    assert data["requirements_assessable"] is False

"""Objective-driven default design (issue #19, item 4): a spec without a method gets every cheap and moderate
candidate designed and assessed; the winner ranks first by pipeline.SELECTION_RULE and is re-assessed with the
full runs; --method and a method in the spec keep their behaviour."""

from __future__ import annotations

import json

from click.testing import CliRunner
from conftest import small_spec

from fdi_cli.cli import main
from fdi_cli.design.registry import all_methods, candidate_methods
from fdi_cli.pipeline import SELECTION_RUNS, _selection_key, run_design
from fdi_cli.spec import load_spec


def test_every_method_has_a_cost_and_expensive_ones_are_not_default_candidates():
    costs = {m.name: m.cost for m in all_methods()}
    assert set(costs.values()) <= {"cheap", "moderate", "expensive"}
    assert costs["fdf"] == "cheap" and costs["refmodel-normbounded"] == "expensive"
    assert costs["hinf-to-hminus-lmi"] == "expensive" and costs["unified"] == "moderate"
    import numpy as np
    from conftest import random_plant

    p = random_plant(np.random.default_rng(3), 3, 2, 1, kd=1, kf=2)
    names = [m.name for m in candidate_methods(p)]
    assert "fdf" in names and all(costs[n] != "expensive" for n in names)
    assert set(names) <= {m.name for m in candidate_methods(p, include_expensive=True)}


def test_selection_ranks_and_reassesses_the_winner(write_spec, tmp_path):
    data = small_spec("auto", requirements={"fdr": 0.9})
    data["design"] = {}
    spec = load_spec(write_spec(data))
    out = run_design(spec)
    sel = out.selection
    assessed = [r for r in sel["candidates"] if r["status"] == "assessed"]
    assert len(assessed) >= 2 and sel["runs"] == min(SELECTION_RUNS, 30)
    best = min(assessed, key=_selection_key)
    assert sel["winner"] == best["method"] == out.primary.result.generator.method
    assert out.assessment["runs"] == 30  # the winner with the full runs
    assert sel["reason"] and "design selection" in out.primary.result.notes[0]
    res = CliRunner().invoke(main, ["design", write_spec(data, "auto2"), "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    assert f"design selection: '{sel['winner']}'" in res.output
    result = json.loads((tmp_path / "r" / "result.json").read_text())
    assert result["design_selection"]["winner"] == sel["winner"]
    assert "candidate methods" in (tmp_path / "r" / "report.md").read_text()


def test_a_named_method_is_not_selected(write_spec):
    spec = load_spec(write_spec(small_spec("named")))
    assert run_design(spec).selection is None
    data = small_spec("override")
    data["design"] = {}
    assert run_design(load_spec(write_spec(data)), method="parity").selection is None

"""Objective-driven default design (issue #19, item 4): a spec without a method gets every cheap and moderate
candidate designed and assessed; the winner ranks first by pipeline.SELECTION_RULE and is re-assessed with the
full runs; --method and a method in the spec keep their behaviour."""

from __future__ import annotations

import json

import numpy as np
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


def _auto_spec(write_spec, name, **sections):
    data = small_spec(name, **sections)
    data["design"] = {}
    return load_spec(write_spec(data, name))


def test_above_the_screening_size_the_best_screening_index_wins_without_a_selection_assessment(write_spec,
                                                                                              monkeypatch):
    import fdi_cli.pipeline as pipeline

    monkeypatch.setattr(pipeline, "SCREENING_STATES", 1)  # the 2-state spec counts as large
    spec = _auto_spec(write_spec, "screened")
    out = run_design(spec)
    sel = out.selection
    designed = [r for r in sel["candidates"] if r.get("screening") is not None]
    assert len(designed) >= 2 and sel["assessed"] == 0 and sel["screening_rule"]
    assert sel["screened_out"] == sum(r["status"] == "screened out" for r in sel["candidates"]) >= 1
    win = next(r for r in sel["candidates"] if r["status"] == "chosen by screening")
    assert win["method"] == sel["winner"] == out.primary.result.generator.method
    assert win == min((r for r in designed if not r["status"].startswith("failed")), key=pipeline._screening_key)
    assert out.assessment["runs"] == 30  # the winner, assessed once with the full runs
    assert sel["reason"].startswith("the best screening index at n = 2")


def test_the_screening_index_against_an_independent_product_of_responses(write_spec):
    """max_ω ‖R_f‖ / max_ω ‖R_d‖ recomputed as R_y(jω) G_y·(jω) from the plant's and the generator's own
    responses (not the composition the index reads), relative tolerance 1e-8."""
    from fdi_cli.numerics.norms import frequency_grid
    from fdi_cli.numerics.statespace import SS
    from fdi_cli.pipeline import SCREENING_POINTS, design_one, screening_index

    spec = _auto_spec(write_spec, "index")
    p = spec.plant
    gen = design_one(spec, spec.designs[0], "fdf").result.generator
    ix = screening_index(spec, gen)
    g = gen.system
    omega = frequency_grid([SS(p.A, p.B, p.C, p.D, g.ts), g], SCREENING_POINTS)
    Ry = g.columns(slice(p.ku, p.ku + p.m)).at_frequencies(omega)
    Gd = SS(p.A, p.Ed, p.C, p.Fd).at_frequencies(omega)
    Gf = SS(p.A, p.Ef, p.C, p.Ff).at_frequencies(omega)
    peak_d = max(np.linalg.norm(Ry[i] @ Gd[i], 2) for i in range(len(omega)))
    peak_f = max(np.linalg.norm(Ry[i] @ Gf[i][:, 0]) for i in range(len(omega)))
    assert ix["sensitive"] == 1 and not ix["decoupled"] and ix["order"] == g.n
    assert abs(ix["ratio"] - peak_f / peak_d) <= 1e-8 * peak_f / peak_d


def test_the_size_rule_skips_a_candidate_and_says_why(write_spec, monkeypatch):
    import fdi_cli.design.registry as registry

    monkeypatch.setitem(registry.SIZE_LIMITS, "fdf", (1, "a stated test cost"))
    sel = run_design(_auto_spec(write_spec, "sized")).selection
    row = next(r for r in sel["candidates"] if r["method"] == "fdf")
    assert row["status"] == "skipped: size rule: n = 2 > 1 (a stated test cost)" and sel["skipped"] == 1
    assert sel["winner"] != "fdf" and sel["states"] == 2

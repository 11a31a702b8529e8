"""FDR and detection delay under the declared model uncertainty in the assessment (fdi_cli.pipeline.assess,
fdi_cli.simulate.uncertain.sampled_plant_runs): the fault scenarios run on the same sampled plants and runs as
the FAR under uncertainty, with the nominal threshold and evaluation.

* a tiny polytope gives the nominal FDR (exactly for FDR ∈ {0, 1}, within binomial noise otherwise);
* a big fault is detected in every run of every sampled plant;
* the batched simulation over plants equals a direct per-plant simulation with the Monte Carlo machinery
  (:func:`fdi_cli.simulate.montecarlo.scenario_runs`), additive and multiplicative faults, and the FDR of one
  plant's runs recomputed from it matches.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from click.testing import CliRunner

from fdi_cli.model.uncertainty import Polytopic
from fdi_cli.pipeline import assess, design_one
from fdi_cli.spec import load_spec


@pytest.fixture(scope="module")
def vehicle():
    spec = load_spec("vehicle_lateral")
    return spec, design_one(spec, spec.designs[0])


def _with_uncertainty(spec, unc):
    return replace(spec, plant=replace(spec.plant, meta={**spec.plant.meta, "uncertainty": unc}))


def _tiny(spec, scale):
    """The spec's polytope shrunk about the nominal plant by ``scale``."""
    p = spec.plant
    U = p.meta["uncertainty"]
    keys = ("A", "B", "C", "D", "Ed", "Fd")
    verts = tuple({k: getattr(p, k) + scale * (v[k] - getattr(p, k)) for k in keys} for v in U.vertices)
    return _with_uncertainty(spec, Polytopic(verts))


def test_tiny_uncertainty_gives_the_nominal_fdr(vehicle):
    spec, d = vehicle
    runs = 200
    _, a, _ = assess(_tiny(spec, 1e-9), d, runs=runs)
    un = a["uncertainty"]
    assert un["plants"] == 50 and un["runs"] == runs and un["uncertainty"] == "polytopic"
    assert set(un["fdr"]) == set(a["fdr"]) == {sc["name"] for sc in spec.simulation["scenarios"]}
    for name, fdr in a["fdr"].items():
        fu = un["fdr"][name]
        if fdr in (0.0, 1.0):
            assert fu == fdr, name
        else:  # different random signals (stream 9): binomial noise, 4σ of the difference
            sd = np.sqrt(2 * fdr * (1 - fdr) / runs)
            assert abs(fu - fdr) <= 4 * sd + 1e-12, (name, fu, fdr)
        dn, du = a["delay"][name], un["delay"][name]
        assert (dn is None) == (du is None)
        if dn is not None and fdr == 1.0:
            assert du == pytest.approx(dn, rel=0.3, abs=2 * spec.plant.ts), name
    assert un["scenarios"]["lat_acc_offset_2"]["diverged_runs"] == 0
    assert a["far_uncertain"]["far"] == un["far"]


def test_big_fault_is_detected_under_the_declared_uncertainty(vehicle):
    spec, d = vehicle
    sim = dict(spec.simulation)
    sim["scenarios"] = [{"name": "huge", "fault": "f1", "shape": "step", "start": 8.0, "magnitude": 200.0},
                        {"name": "none", "fault": "f1", "shape": "step", "start": 8.0, "magnitude": 0.0}]
    _, a, _ = assess(replace(spec, simulation=sim), d, runs=100)
    un = a["uncertainty"]
    huge = un["scenarios"]["huge"]
    # every run whose alarm was off at the onset detects; runs already in alarm are counted apart
    assert un["fdr"]["huge"] == 1.0 and huge["detected_runs"] == huge["runs_counted"]
    assert huge["runs_counted"] + huge["runs_in_alarm_at_onset"] == 100 and huge["runs_counted"] >= 90
    assert un["delay"]["huge"] <= 2 * spec.plant.ts
    # a zero fault "alarms" exactly by the false alarms after the onset: never more often than the FAR
    assert un["fdr"]["none"] <= un["far"]
    assert un["verdict"]["huge"]["verdict"] == "detected" and un["verdict"]["none"]["verdict"] == "not detected"


def _direct(setup, pv, size, g, stream, scenario):
    """One plant's group simulated with the per-plant Monte Carlo machinery (no batching over plants)."""
    from fdi_cli.simulate.assembly import assemble
    from fdi_cli.simulate.montecarlo import _exogenous, _run, _x0, scenario_runs

    asm = assemble(pv, setup.controller, setup.generator)
    exo = _exogenous(setup, asm, size, np.random.default_rng([setup.seed, stream, 1, g]))
    base = _run(asm.system, exo, _x0(setup, asm), asm, setup.t)
    return base.r, scenario_runs(replace(setup, plant=pv, runs=size), scenario, base, asm, exo).r


@pytest.mark.parametrize("name", ["vehicle_lateral", "dc_motor"])
def test_consistent_with_a_direct_simulation_of_one_plant(name):
    from fdi_cli.evaluation.functions import evaluate, prepare_options
    from fdi_cli.simulate.montecarlo import SimulationSetup, alarms, detection_statistics, window_samples
    from fdi_cli.simulate.uncertain import sampled_plant_runs

    spec = load_spec(name)
    d = design_one(spec, spec.designs[0])
    plant, ev = spec.plant, spec.evaluation
    setup = SimulationSetup(plant, spec.controller, d.result.generator.system, spec.simulation, 13, 4, plant.ts)
    scenarios = spec.simulation["scenarios"]
    kinds = {plant.fault(sc["fault"]).additive for sc in scenarios}
    assert kinds == ({True, False} if name == "dc_motor" else {True})
    out = sampled_plant_runs(setup, plant.meta["uncertainty"], 4, stream=9, scenarios=scenarios)
    nw = window_samples(ev.get("window"), plant.ts)
    opts = prepare_options(ev["function"], ev.get("options") or {}, d.form, plant)
    sizes = [4, 3, 3, 3]
    for g in (0, 3):
        rows = out.extra["group"] == g
        assert rows.sum() == sizes[g]
        pv = out.extra["plants"][g]
        for sc in scenarios:
            r0, rf = _direct(setup, pv, sizes[g], g, 9, sc)
            got = out.extra["scenario_r"][sc["name"]][rows]
            assert np.allclose(out.r[rows], r0, rtol=1e-9, atol=1e-12 * np.abs(r0).max())
            assert np.allclose(got, rf, rtol=1e-9, atol=1e-12 * np.abs(rf).max()), sc["name"]
            J, Jd = evaluate(got, ev["function"], nw, opts), evaluate(rf, ev["function"], nw, opts)
            th = np.percentile(J, 60)
            s1 = detection_statistics(alarms(J, th), setup.t, sc["start"])
            s2 = detection_statistics(alarms(Jd, th), setup.t, sc["start"])
            assert s1["fdr"] == s2["fdr"] and s1["delay_mean"] == pytest.approx(s2["delay_mean"]), sc["name"]


def test_report_and_result_json_carry_the_fdr_under_uncertainty(tmp_path):
    from fdi_cli.cli import main

    res = CliRunner().invoke(main, ["design", "vehicle_lateral", "--runs", "20", "--out", str(tmp_path / "r")])
    result = json.loads((tmp_path / "r" / "result.json").read_text())
    assert res.exit_code == (0 if result["requirements_met"] else 1), res.output
    a = result["assessment"]
    # the FAR requirement is checked on the nominal plant and on the sampled plants, as two items
    items = {i["what"]: i for i in result["requirements"]}
    assert items["far"]["achieved"] == a["far"] and items["far[sampled plants]"]["achieved"] == a["far_uncertain"]["far"]
    assert items["far[sampled plants]"]["met"] == (a["far_uncertain"]["far"] <= 0.04)
    un = a["uncertainty"]
    assert set(un["fdr"]) == set(a["fdr"]) and set(un["delay"]) == set(a["delay"])
    assert un["fdr"]["lat_acc_offset_2"] == 1.0 and a["far_uncertain"]["plants"] == 20
    md = (tmp_path / "r" / "report.md").read_text()
    assert "| scenario | fault | FDR nominal | FDR uncertain |" in md
    html = (tmp_path / "r" / "report.html").read_text()
    assert "<th>FDR uncertain</th>" in html

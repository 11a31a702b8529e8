"""The maximin choice of a parity vector (issue #19, item 2): among the exactly decoupled parity vectors, the one
whose smallest fault gain is largest; checked against a brute-force search over the parity space and the dual
bound, and through the ui-parity design (the exported generator composed with the plant)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import plant_spec_dict, random_plant

from fdi_cli.analysis.decoupling import fault_input_matrices
from fdi_cli.design.observer_parity.observer_forms import maximin_parity_vector, scaled_parity_problem


def _problem(seed: int, s: int = 2):
    rng = np.random.default_rng(seed)
    p = random_plant(rng, 3, 3, 1, kd=1, kf=3, domain="discrete", fault_kinds=["sensor", "process", "actuator"])
    fm = [fault_input_matrices(p, [f]) for f in p.faults]
    return scaled_parity_problem(p.A, p.B, p.C, s, p.Ed, p.Fd, fm)


@pytest.mark.parametrize("seed", range(6))
def test_maximin_beats_a_brute_force_search_and_meets_its_dual_bound(seed):
    prob = _problem(seed)
    assert prob.dim >= 2
    want = [True] * len(prob.Hf)
    res = maximin_parity_vector(prob, want)
    rng = np.random.default_rng(100 + seed)
    W = rng.standard_normal((20000, prob.dim))
    brute = max(min(prob.fault_gains(w @ prob.basis)) for w in W)
    got = min(prob.fault_gains(res["w"] @ prob.basis))
    assert got == pytest.approx(res["min_gain"], rel=1e-9)
    assert got >= brute * (1 - 1e-3), (got, brute)
    assert res["dual_bound"] >= got * (1 - 1e-9)
    assert prob.null_residuals(res["w"] @ prob.basis)["vs_Hds_relative"] < 1e-9  # still decoupled


def test_ui_parity_design_reports_its_smallest_fault_gain(tmp_path):
    from fdi_cli import pipeline
    from fdi_cli.spec import load_spec

    rng = np.random.default_rng(3)
    plant = random_plant(rng, 3, 3, 1, kd=1, kf=2, domain="continuous", ts=0.1, fault_kinds=["sensor", "process"])
    import yaml

    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(plant_spec_dict(plant, "mm", "ui-parity"), sort_keys=False))
    spec = load_spec(str(p))
    d = pipeline.design_one(spec, spec.designs[0])
    mm = d.result.checks.get("maximin")
    assert mm is not None and mm["min_gain"] > 0 and mm["dual_bound"] >= mm["min_gain"] * (1 - 1e-9)
    assert all(d.result.indices["sensitive_to"].values())

"""DOS and GOS on open-loop unstable plants (Ding 2008, Sec. 13.5, Remark 13.7): every observer's gain
stabilises A − L_i C_{S_i} of its own output subset, or the design refuses naming that subset (exit 3) —
never a numerics message from the indices of an unstable bank."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from aircraft import aircraft_plant
from click.testing import CliRunner
from conftest import dump_spec, plant_spec_dict, random_plant

from fdi_cli.cli import main
from fdi_cli.numerics.stability import is_stable


def _design(plant, method, tmp_path):
    path = dump_spec(plant_spec_dict(plant, "unstable", None), tmp_path / "p.yaml")
    return CliRunner().invoke(main, ["design", path, "--method", method, "--runs", "4", "--out",
                                     str(tmp_path / "rep"), "--json"])


def _result_json(plant, method, tmp_path) -> dict:
    """The result JSON of ``fdi design SPEC --method METHOD --runs 4`` built in-process as the command builds it
    (run_design, result_json, finite_json) but without the report's figures, which these checks do not read (they are
    ~85 % of the command's time here). The command itself, its exit codes and stderr, is run by the tests below."""
    from fdi_cli.pipeline import run_design
    from fdi_cli.report.jsonout import finite_json, result_json
    from fdi_cli.spec import load_spec

    spec = load_spec(dump_spec(plant_spec_dict(plant, "unstable", None), tmp_path / "p.yaml"))
    return json.loads(json.dumps(finite_json(result_json(run_design(spec, method=method, runs=4))), allow_nan=False))


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("kind", ["sensor", "actuator"])
@pytest.mark.parametrize("method", ["dos", "gos"])
def test_unstable_random_plants_get_stable_observers(seed, kind, method, tmp_path):
    plant = random_plant(np.random.default_rng(seed), n=4, m=3, ku=3, kd=1, kf=3, stable=False, fault_kinds=[kind])
    assert not is_stable(np.linalg.eigvals(plant.A), False)
    out = _result_json(plant, method, tmp_path)["design"]  # a design failure raises here and fails the test
    assert is_stable(np.array([complex(*p) for p in out["poles"]]), False)  # the bank
    if kind == "sensor":  # each observer's own error dynamics A − L_i C_{S_i}, recomputed from its eigenvalues
        for ev in out["checks"]["observer_eigenvalues"].values():
            assert is_stable(np.array([complex(*z) for z in ev]), False)
    idx = out["indices"]
    assert np.isfinite(float(idx["Rd_hinf"])) and all(np.isfinite(float(f["hinf"])) for f in idx["faults"].values())


def _undetectable_plant(kind):
    """λ = 1 is seen by y1 only: an observer on outputs without y1 cannot be stabilised."""
    p = random_plant(np.random.default_rng(0), n=3, m=3, ku=3, kd=1, kf=3, stable=False, fault_kinds=[kind])
    A = np.diag([1.0, -1.0, -2.0])
    A[1, 2] = 0.5
    p = replace(p, A=A, C=np.eye(3))
    return replace(p, Ef=p.B.copy()) if kind == "actuator" else p


@pytest.mark.parametrize("method,subset", [("dos", "['y2']"), ("gos", "['y2', 'y3']")])
def test_an_undetectable_output_subset_is_named(method, subset, tmp_path):
    res = _design(_undetectable_plant("sensor"), method, tmp_path)
    assert res.exit_code == 3
    assert f"observer on outputs {subset}" in res.stderr and "not detectable" in res.stderr
    assert "H-infinity" not in res.stderr


def test_the_aircraft_plant_designs_or_refuses_by_name(tmp_path):
    plant = aircraft_plant("series")  # open-loop unstable (+0.4) with a bias integrator at s = 0
    dos = _design(plant, "dos", tmp_path)
    assert dos.exit_code == 3 and "no residual decoupled from the selected inputs" in dos.stderr
    gos = _design(plant, "gos", tmp_path)
    assert gos.exit_code in (0, 1), gos.output
    assert np.isfinite(float(json.loads(gos.stdout)["design"]["indices"]["Rd_hinf"]))

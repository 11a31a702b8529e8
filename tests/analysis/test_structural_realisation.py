"""Structural verdicts are functions of the transfer matrices: the same plant in a minimal, a non-minimal
(series) and a randomly transformed realisation gets the same `fdi check` (fdi_cli.analysis.realisation)."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from aircraft import aircraft_plant
from click.testing import CliRunner
from conftest import dump_spec, plant_spec_dict, random_plant

from fdi_cli.analysis import check_plant
from fdi_cli.cli import main
from fdi_cli.model.plant import Fault

REALISATIONS = ["minimal", "series", "similar"]


def verdicts(res: dict) -> dict:
    """Every structural verdict of a check result (the numbers behind them may differ by realisation)."""
    iso = res["isolability"]
    return {"detectable": res["detectable"], "isolable": res["isolable"], "identifiable": res["identifiable"],
            "weak": sorted(res["signatures"]["weak"]), "strong": sorted(res["signatures"]["strong"]),
            "detectable_decoupled": res["detectable_decoupled"], "pairwise": iso["pairwise"],
            "non_isolable_pairs": iso["non_isolable_pairs"], "rank_all": iso["rank_all"],
            "puidp": res["decoupling"]["puidp"]["solvable"], "parity": res["decoupling"]["parity"]["solvable"],
            "identifiable_single": res["identifiability"]["single"],
            "normal_rank_Gf": res["identifiability"]["all"]["normal_rank"]}


def _transfer(p, s):
    M = s * np.eye(p.n) - p.A
    return p.C @ np.linalg.solve(M, np.hstack([p.B, p.Ed, p.Ef]))


def test_the_three_realisations_have_one_transfer_matrix():
    plants = {r: aircraft_plant(r) for r in REALISATIONS}
    assert [plants[r].n for r in REALISATIONS] == [17, 26, 26]
    for s in (0.3j, 2.0 + 1j, 15j):
        G = _transfer(plants["minimal"], s)
        for r in ("series", "similar"):
            assert np.abs(_transfer(plants[r], s) - G).max() <= 1e-8 * np.abs(G).max()


def test_fdi_check_gives_identical_verdicts_for_every_realisation(tmp_path):
    out = {}
    for r in REALISATIONS:
        plant = aircraft_plant(r)
        path = dump_spec(plant_spec_dict(plant, f"aircraft_{r}", None), tmp_path / f"{r}.yaml")
        res = CliRunner().invoke(main, ["check", path, "--json"])
        assert res.exit_code in (0, 1), res.output
        out[r] = json.loads(res.stdout)
    ref = verdicts(out["minimal"])
    assert len(ref["strong"]) > 0 and ref["strong"] == ref["weak"]  # actuator faults: nothing is lost at DC
    for r in ("series", "similar"):
        assert verdicts(out[r]) == ref, r
        red = out[r]["structural_realisation"]
        assert red["reduced"] and red["n"] == 26
        assert red["n_structural"] == out["minimal"]["structural_realisation"]["n_structural"]
        assert any(np.allclose(z, 0, atol=1e-9) for z in red["removed"]["not_excited"])  # the bias integrator
        assert red["removed"]["unobservable"]
        assert any(f"minimal realisation of the d and f channels ({red['n_structural']} of 26 states)" in w
                   for w in out[r]["warnings"])
    # the paired actuators move one airframe input: their faults are not isolable from each other
    assert out["minimal"]["isolability"]["non_isolable_pairs"]


@pytest.mark.parametrize("seed", range(8))
def test_hidden_modes_do_not_change_any_verdict(seed):
    """A random plant, and the same plant with a mode at s = 0 (or z = 1) that d and f do not excite
    and two modes that y does not see, in random coordinates: same verdicts."""
    rng = np.random.default_rng(seed)
    domain = "discrete" if seed % 2 else "continuous"
    p = random_plant(rng, n=3 + seed % 3, m=3, ku=1, kd=1, kf=3, domain=domain, fault_kinds=["actuator", "sensor", "process"])
    n, h = p.n, 3
    at_dc = 1.0 if p.discrete else 0.0
    Ah = np.diag([at_dc, 0.5 if p.discrete else -2.0, 0.3 if p.discrete else -5.0])
    A = np.block([[p.A, rng.standard_normal((n, 1)), np.zeros((n, 2))], [np.zeros((h, n)), Ah]])
    A[n + 1:, :n] = rng.standard_normal((2, n))  # unobservable modes driven by the plant
    T = rng.standard_normal((n + h, n + h)) + 3 * np.eye(n + h)
    Ti = np.linalg.inv(T)
    C = np.hstack([p.C, rng.standard_normal((p.m, 1)), np.zeros((p.m, 2))])
    big = replace(p, A=Ti @ A @ T, B=Ti @ np.vstack([p.B, rng.standard_normal((h, p.ku))]), C=C @ T,
                  Ed=Ti @ np.vstack([p.Ed, np.zeros((h, p.kd))]), Ef=Ti @ np.vstack([p.Ef, np.zeros((h, p.kf))]),
                  states=tuple(f"x{i}" for i in range(n + h)))
    a, b = check_plant(p), check_plant(big)
    assert verdicts(b) == verdicts(a)
    assert b["structural_realisation"]["n_structural"] == n


def test_a_fault_on_A_is_analysed_in_the_given_coordinates():
    rng = np.random.default_rng(3)
    p = random_plant(rng, n=3, m=2, kd=1, kf=1)
    dA = np.zeros((3, 3))
    dA[0, 1] = 1.0
    p = replace(p, faults=p.faults + (Fault("theta", "multiplicative", dA=dA),))
    res = check_plant(p)
    assert not res["structural_realisation"]["reduced"] and "note" not in res["structural_realisation"]
    # a hidden (unobservable) mode: still not reduced, and the check says so
    A = np.block([[p.A, np.zeros((3, 1))], [rng.standard_normal((1, 3)), -np.ones((1, 1))]])
    hidden = replace(p, A=A, B=np.vstack([p.B, [[0.0]]]), C=np.hstack([p.C, np.zeros((2, 1))]),
                     Ed=np.vstack([p.Ed, [[0.0]]]), Ef=np.vstack([p.Ef, [[0.0]]]),
                     faults=p.faults[:-1] + (Fault("theta", "multiplicative", dA=np.pad(dA, ((0, 1), (0, 1)))),),
                     states=p.states + ("h",))
    res = check_plant(hidden)
    assert not res["structural_realisation"]["reduced"]
    assert "only 3 of 4 states" in res["structural_realisation"]["note"]
    assert any("multiplicative fault on A or C" in w for w in res["warnings"])

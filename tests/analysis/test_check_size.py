"""`fdi check` and the default `fdi design` at n = 100 (the random plants of bench/realsize.py: 25 inputs,
6 outputs, 2 disturbances, 4 actuator faults). The parity-based observability indices used to end the
check with exit 3 ("rank increments not monotone") at this size."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import dump_spec, plant_spec_dict, random_plant

from fdi_cli.cli import main
from fdi_cli.errors import NumericsError
from fdi_cli.numerics.parity import observability_indices
from fdi_cli.numerics.staircase import observability_staircase


def realsize_plant(n: int):
    """bench/realsize.py's random plant of order n (actuator faults on u1 … u4)."""
    pl = random_plant(np.random.default_rng(2016 + n), n=n, m=6, ku=25, kd=2, kf=4, fault_kinds=["actuator"])
    return replace(pl, faults=tuple(replace(f, target=pl.inputs[i]) for i, f in enumerate(pl.faults)))


def test_check_runs_at_n_100(tmp_path):
    plant = realsize_plant(100)
    with pytest.raises(NumericsError, match="not monotone"):
        observability_indices(plant.A, plant.C)  # the old route of the plant summary
    path = dump_spec(plant_spec_dict(plant, "realsize_100", None), tmp_path / "p.yaml")
    res = CliRunner().invoke(main, ["check", path, "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    _, _, rho = observability_staircase(plant.A, plant.C)
    assert out["plant"]["observability_rank"] == sum(rho) == 100 and out["plant"]["observable"]
    # a random observable pair with 6 outputs: generic indices (ρ_j = 6 until the last block)
    assert rho == [6] * 16 + [4, 0]
    assert all(out["detectable"].values())
    par = out["decoupling"]["parity"]  # answered from the pencil: no error entry, the generic minimum order
    assert "error" not in par and par["solvable"] and par["min_order"] == _generic_min_order(100, 6, 2)


@pytest.mark.slow
def test_default_design_runs_at_n_100(tmp_path):
    plant = realsize_plant(100)
    path = dump_spec(plant_spec_dict(plant, "realsize_100", None), tmp_path / "p.yaml")
    res = CliRunner().invoke(main, ["design", path, "--runs", "4", "--out", str(tmp_path / "rep"), "--json"])
    assert res.exit_code in (0, 1), res.output  # 1: a requirement not met is a result, not a failure
    out = json.loads(res.stdout)
    assert out["design"]["method"] and out["design"]["order"] > 0


def _generic_min_order(n, m, kd):
    """Generic plant, F_d = 0: rank[H_o,s H_d,s] = n + s k_d, so the first decoupled parity vector appears at
    the smallest s with (s + 1) m > n + s k_d (a generic fault column is then seen)."""
    return next(s for s in range(n + 1) if (s + 1) * m > n + s * kd)


def _ab08nd_left_indices(A, B, C, D):
    from slycot import ab08nd

    out = ab08nd(A.shape[0], B.shape[1], C.shape[0], A.copy(), B.copy(), C.copy(), D.copy(), equil="S", tol=1e-10)
    return [int(k) for k in out[7][:out[4]]]


@pytest.mark.parametrize("n, m, kd", [(100, 8, 3), (200, 10, 3)])
def test_parity_existence_from_the_pencil_at_size(n, m, kd):
    """No parity matrix: the answer at n = 100, 200 equals the generic count and the left Kronecker indices of
    SLICOT AB08ND (computed independently of the nullspace core). The parity route gave σ_min = 11 and
    s = 14 on the n = 100 plant (rank increments of powers of A), both wrong."""
    from fdi_cli.analysis.decoupling import parity_existence

    pl = random_plant(np.random.default_rng(n), n=n, m=m, ku=4, kd=kd, kf=3)
    par = parity_existence(pl)
    assert "error" not in par and par["route"] == "pencil" and par["solvable"]
    assert par["min_order"] == _generic_min_order(n, m, kd)
    if n == 100:
        assert sorted(_ab08nd_left_indices(pl.A, pl.Ed, pl.C, pl.Fd)) == par["left_indices_d"]
    smin, smax, rho = observability_staircase(pl.A, pl.C)
    assert (par["sigma_min"], par["sigma_max"], par["rho"]) == (smin, smax, rho)


def test_parity_existence_matches_the_parity_test_on_small_plants():
    """Small plants (n ≤ 8, with and without F_d): the pencil's minimum order and the ranks of (6.12) at every
    listed s equal the parity rank test on the parity matrices (numerics.parity.parity_rank_test)."""
    from fdi_cli.analysis.decoupling import fault_input_matrices, parity_existence
    from fdi_cli.numerics.parity import parity_rank_test

    rng = np.random.default_rng(1662)
    for case in range(20):
        n, m = int(rng.integers(3, 9)), int(rng.integers(2, 5))
        pl = random_plant(rng, n=n, m=m, ku=1, kd=int(rng.integers(1, m)), kf=2, feedthrough=bool(case % 2))
        par = parity_existence(pl)
        E, F = fault_input_matrices(pl)
        ref = None
        for s in range(0, 2 * n + 2):
            t = parity_rank_test(pl.A, pl.C, pl.Ed, pl.Fd, E, F, s, None)
            listed = [o for o in par["orders"] if o["s"] == s]
            if listed:
                assert (listed[0]["rank_od"], listed[0]["rank_fod"]) == (t["rank_od"], t["rank_fod"]), (case, s)
            if t["solvable"]:
                ref = s
                break
        assert par["min_order"] == ref, (case, par["min_order"], ref)
        if ref is not None:
            assert par["verification"]["ok"], case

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


@pytest.mark.slow
def test_default_design_runs_at_n_100(tmp_path):
    plant = realsize_plant(100)
    path = dump_spec(plant_spec_dict(plant, "realsize_100", None), tmp_path / "p.yaml")
    res = CliRunner().invoke(main, ["design", path, "--runs", "4", "--out", str(tmp_path / "rep"), "--json"])
    assert res.exit_code in (0, 1), res.output  # 1: a requirement not met is a result, not a failure
    out = json.loads(res.stdout)
    assert out["design"]["method"] and out["design"]["order"] > 0

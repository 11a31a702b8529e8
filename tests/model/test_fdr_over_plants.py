"""FDR and FAR per sampled plant under model uncertainty (fdi_cli.simulate.uncertain.per_plant_rates, rate_spread;
fdi_cli.pipeline._under_uncertainty): min / median FDR over the sampled plants, and the weighted FAR over a model
set (multimodel uncertainty with declared probabilities)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fdi_cli.model.uncertainty import Multimodel
from fdi_cli.pipeline import assess, design_one
from fdi_cli.simulate.montecarlo import detection_statistics, far_statistics
from fdi_cli.simulate.uncertain import per_plant_rates, rate_spread


def test_per_plant_rates_equal_the_statistics_of_each_group():
    """Recomputed group by group with the Monte Carlo statistics (runs in alarm at the onset left out)."""
    rng = np.random.default_rng(3)
    t = np.arange(40) * 0.1
    alarm = rng.random((300, 40)) < 0.03
    group = rng.integers(0, 7, 300)
    group[group == 6] = 5  # plant 6 has no run: NaN
    fdr = per_plant_rates(alarm, group, 7, t, 1.5)
    far = per_plant_rates(alarm, group, 7)
    for g in range(6):
        assert fdr[g] == pytest.approx(detection_statistics(alarm[group == g], t, 1.5)["fdr"], rel=1e-12)
        assert far[g] == pytest.approx(far_statistics(alarm[group == g])["far"], rel=1e-12)
    assert np.isnan(fdr[6]) and np.isnan(far[6])
    s = rate_spread(fdr)
    assert s["min"] == pytest.approx(np.nanmin(fdr)) and s["median"] == pytest.approx(np.nanmedian(fdr))
    assert s["per_plant"][6] is None and fdr[s["worst_plant"]] == s["min"]
    assert rate_spread(np.full(3, np.nan))["min"] is None


@pytest.fixture(scope="module")
def vehicle():
    from fdi_cli.spec import load_spec

    spec = load_spec("vehicle_lateral")
    return spec, design_one(spec, spec.designs[0])


def test_min_and_median_fdr_over_the_sampled_plants(vehicle):
    spec, d = vehicle
    _, a, _ = assess(spec, d, runs=100)
    un = a["uncertainty"]
    for name, sc in un["scenarios"].items():
        per = [x for x in sc["fdr_per_plant"] if x is not None]
        assert len(sc["fdr_per_plant"]) == un["plants"]
        assert un["fdr_min"][name] == min(per) <= un["fdr_median"][name] <= max(per)
        assert min(per) <= sc["fdr"] <= max(per)  # the pooled FDR is a weighted mean of the plants'
    assert a["far_uncertain"]["far_per_plant"]["max"] == un["far_max_plant"] >= un["far"]


def test_weighted_far_over_a_model_set(vehicle):
    """Five models of the plant, two in other state coordinates (a similarity), one with another state dimension:
    every model simulated, the FAR over the set Σ w_i FAR_i with the declared probabilities, the nominal model
    named."""
    spec, d = vehicle
    p = spec.plant
    rng = np.random.default_rng(0)
    models = []
    for i in range(4):
        T = np.eye(p.n) if i < 2 else np.eye(p.n) + 0.3 * rng.standard_normal((p.n, p.n))
        Ti = np.linalg.inv(T)
        A = p.A * (1 + 0.05 * i)
        models.append({"A": Ti @ A @ T, "B": Ti @ p.B, "C": p.C @ T, "D": p.D, "Ed": Ti @ p.Ed, "Fd": p.Fd,
                       "Ef": Ti @ p.Ef, "Ff": p.Ff})
    a = 0.5 if p.discrete else -1.0  # a fifth model with one more (decoupled, stable) state
    z = np.zeros
    models.append({"A": np.block([[p.A, z((p.n, 1))], [z((1, p.n)), a * np.ones((1, 1))]]),
                   "B": np.vstack([p.B, z((1, p.ku))]), "C": np.hstack([p.C, z((p.m, 1))]), "D": p.D,
                   "Ed": np.vstack([p.Ed, z((1, p.kd))]), "Fd": p.Fd, "Ef": np.vstack([p.Ef, z((1, p.kf))]),
                   "Ff": p.Ff})
    w = (0.1, 0.2, 0.3, 0.2, 0.2)
    s2 = replace(spec, plant=replace(p, meta={**p.meta, "uncertainty": Multimodel(tuple(models), w, 0)}))
    _, a, _ = assess(s2, d, runs=80)
    un = a["uncertainty"]
    per = a["far_uncertain"]["far_per_plant"]["per_plant"]
    assert un["plants"] == un["models_simulated"] == 5 and un["nominal_model"] == 0
    assert un["far_weighted"] == pytest.approx(float(np.dot(w, per)), rel=1e-12)
    assert "probabilities" in un["far_weighted_rule"]

"""The γ1 search of ``stochastic-refmodel`` (Ding 2008, Sec. 8.5, Alg. 8.3, LMIs (8.90)–(8.95)) is monotone in γ1.

Feasibility of (8.90)–(8.95) can only grow with γ1 (γ1² multiplies P̄ in (8.94)), so a design that found a
verified γ1_min must not fail at γ1_min·(1 + slack): on a seeded family of discrete plants with two white parameters
(seed 3 fails on the minimisation at every γ1 ≥ 6 with Clarabel, SCS and IPM alike) every seed ends with a verified
design, and its certified variance bound holds in a Monte Carlo of the stochastic plant (8.52)–(8.54).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from budget import scaled
from conftest import random_plant

from fdi_cli.design.registry import get_method
from fdi_cli.design.robust import stochastic as alg83
from fdi_cli.errors import NumericsError
from fdi_cli.model.uncertainty import Stochastic


def white_plant(seed: int, n: int = 3):
    """Discrete 3-state, 2-output plant (u, d, f channels) with two white parameters on A, B, C and E_d."""
    rng = np.random.default_rng(seed)
    p = random_plant(rng, n=n, m=2, ku=1, kd=2, kf=2, feedthrough=True, domain="discrete")
    terms = tuple({"A": 0.1 * rng.standard_normal((n, n)), "B": 0.1 * rng.standard_normal((n, 1)),
                   "C": 0.05 * rng.standard_normal((2, n)), "D": np.zeros((2, 1)),
                   "Ed": 0.05 * rng.standard_normal((n, 2)), "Fd": np.zeros((2, 2))} for _ in range(2))
    U = Stochastic(terms, (0.5, 0.3))
    return replace(p, meta={"uncertainty": U}), U


#: seed 3 first (the regression: the minimisation fails at every γ1 ≥ 6), then the family; FDI_SLOW_BUDGET < 1 runs
#: the first two (the other seeds take the same code path: minimisation, target verified, Monte Carlo)
SEEDS = [3, 1, 2, 4][:scaled(4, minimum=2)]


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS)
def test_every_seed_ends_verified_and_bound_holds(seed):
    from fdi_cli.analysis.robust_generators import stochastic_monte_carlo

    plant, U = white_plant(seed)
    res = get_method("stochastic-refmodel").design(plant, {})
    c, g = res.checks, res.generator.matrices
    assert c["gamma1_min"] is not None and c["gamma1"] >= c["gamma1_min"]
    assert c["gamma1"] == pytest.approx(c["gamma1_target"])  # the target itself was verified
    assert c["lmi_margins"] and all(np.isfinite(v) for v in c["lmi_margins"].values())
    # independent re-verification of the returned point at the reported γ1
    x = {"P1": c["P1"], "P2": c["P2"], "P3": c["P3"], "Y": c["Y"], "V": g["V"], "a1": c["alpha1"] ** 2,
         "a2": c["alpha2"] ** 2, "g2": c["gamma2"] ** 2}
    data = alg83.Alg83Data(plant, U, c["L_opt"], c["V_opt"])
    alg83._verify_point(data, c["gamma1"] ** 2 * (1 + 1e-9), x)
    assert res.generator.system.is_stable()
    rng = np.random.default_rng(seed)
    N, runs = 40, 2000
    u, d = rng.standard_normal((N, 1)), rng.standard_normal((N, 2))
    f = np.zeros((N, 2))
    f[N // 2:, 0] = 0.5
    mc = stochastic_monte_carlo(plant, U, g["L"], g["V"], u, d, f, runs=runs, seed=seed)
    w = np.sum(u ** 2, 1) + np.sum(d ** 2, 1) + np.sum(f ** 2, 1)
    cum = np.concatenate([[0.0], np.cumsum(w)[:-1]])
    vbound = c["variance_bound_factor"] * (c["gamma1"] ** 2 * cum + c["gamma2"] ** 2 * w)
    assert np.all(mc["r_var"] <= 1.1 * vbound)  # 10 % for the Monte Carlo error of the sample variance


def test_failure_above_a_verified_gamma1_bisects_down(monkeypatch):
    """A numerical failure at every γ1 above 4 (simulated): the design keeps the verified γ1 and reports why."""
    plant, _ = white_plant(2)
    real = alg83._solve83

    def flaky(data, g1sq, opts, Vfix, objective=True, solvers=None):
        if g1sq > 16.0:
            exc = NumericsError("simulated solver failure")
            exc.candidates = []
            raise exc
        return real(data, g1sq, opts, Vfix, objective=objective, solvers=solvers)

    monkeypatch.setattr(alg83, "_solve83", flaky)
    res = get_method("stochastic-refmodel").design(plant, {"gamma1": 10.0})
    c = res.checks
    assert c["gamma1_requested"] == 10.0 and c["gamma1_min"] < c["gamma1"] <= 4.0
    assert c["gamma1"] * alg83.GAMMA1_RATIO > 4.0 * 0.999 or c["gamma1"] == c["gamma1_min"]
    assert "largest verified" in c["gamma1_reason"] and "simulated solver failure" in c["gamma1_reason"]
    assert any("instead of the target 10" in w for w in res.warnings)


@pytest.mark.parametrize("name", ["stochastic-refmodel", "stochastic-refmodel-alt"])
def test_declared_controller_refused_by_name_with_the_reason(name):
    """With a controller the loop is not of the form (8.52) (products p_i p_j through the controller feedthrough):
    both stochastic designs refuse by name, before any LMI, and say why."""
    from conftest import static_feedback

    from fdi_cli.errors import MethodNotApplicable

    plant, U = white_plant(1)
    looped = replace(plant, meta={**plant.meta, "controller": static_feedback(0.01 * np.ones((1, 2)))})
    why = get_method(name).applies(looped)
    assert "(8.52)" in why and "feedthrough" in why
    with pytest.raises(MethodNotApplicable, match="controller is declared"):
        get_method(name).design(looped, {})

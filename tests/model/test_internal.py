"""The internal form of an observer-form generator: R_f in error coordinates (fdi_cli.model.internal).

The reduced fault channel is checked against the generator composed with the plant by hand (R_y(p) G_f(p) from
the raw matrices), its H∞ norm against the norm of the full composition, and a state map that does not satisfy
the Luenberger conditions must be rejected (the full composition is kept).
"""

from __future__ import annotations

import numpy as np
import pytest

from fdi_cli.design.decoupling.uio import design_uido_nullspace
from fdi_cli.model.internal import internal_form
from fdi_cli.numerics.norms import hinf_norm, stable_part
from tests.conftest import random_plant


def _by_hand(plant, gen, pts):
    """R_f(p) = R_y(p) G_f(p) from the raw matrices (no SS helpers)."""
    ku = plant.ku
    out = []
    for p in pts:
        Gf = plant.C @ np.linalg.solve(p * np.eye(plant.n) - plant.A, plant.Ef) + plant.Ff
        Ry = gen.C @ np.linalg.solve(p * np.eye(gen.n) - gen.A, gen.B[:, ku:]) + gen.D[:, ku:]
        out.append(Ry @ Gf)
    return out


@pytest.mark.parametrize("seed,stable", [(1, True), (2, False), (3, True)])
def test_error_coordinates_match_the_composition(seed, stable):
    rng = np.random.default_rng(seed)
    plant = random_plant(rng, n=12, m=4, ku=2, kd=1, kf=2, stable=stable, fault_kinds=["actuator", "sensor"])
    gen = design_uido_nullspace(plant, {}).generator
    assert gen.state_map is not None
    form = internal_form(plant, gen.system, gen.state_map)
    full = internal_form(plant, gen.system)
    assert form.faults is not None and form.block("f").n == gen.order < full.block("f").n
    pts = np.array([0.3 + 1.1j, -0.2 + 2.5j, 4.0 + 0.5j, 0.05j + 0.01])
    want = _by_hand(plant, gen.system, pts)
    got = form.block("f").freqresp(pts)
    for w, g in zip(want, got):
        assert np.linalg.norm(g - w) <= 1e-9 * max(np.linalg.norm(w), 1e-300)
    for f in plant.additive_faults:  # same norm as the full composition (unstable plant modes cancel there)
        h_red = hinf_norm(form.fault(plant, f.name), zero_test=False)
        h_full = hinf_norm(stable_part(full.fault(plant, f.name)), zero_test=False)
        assert h_red == pytest.approx(h_full, rel=1e-7)


def test_wrong_state_map_is_rejected():
    rng = np.random.default_rng(4)
    plant = random_plant(rng, n=10, m=4, ku=2, kd=1, kf=2, fault_kinds=["actuator", "sensor"])
    gen = design_uido_nullspace(plant, {}).generator
    bad = gen.state_map + 1e-3 * rng.standard_normal(gen.state_map.shape)
    form = internal_form(plant, gen.system, bad)
    assert form.faults is None
    assert form.block("f").n == plant.n + gen.order  # the full composition
    assert internal_form(plant, gen.system, gen.state_map[:, :-1]).faults is None  # wrong shape

"""The internal form of an observer-form generator: R_f in error coordinates (fdi_cli.model.internal).

The reduced fault channel is checked against the generator composed with the plant by hand (R_y(p) G_f(p) from
the raw matrices), its H∞ norm against the norm of the full composition, and a state map that does not satisfy
the Luenberger conditions must be rejected (the full composition is kept). The relative transfer at size (the
product of the plant's and the generator's responses) is checked against the reading on the full composition.
"""

from __future__ import annotations

import numpy as np
import pytest

from fdi_cli.design.decoupling.uio import design_uido_nullspace
from fdi_cli.model import internal
from fdi_cli.model.internal import PRODUCT_FORM_ORDER, internal_form, relative_transfer
from fdi_cli.numerics.norms import hinf_norm, stable_part
from fdi_cli.numerics.statespace import SS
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


def _channels(plant):
    return [("u", None), ("d", None)] + [("f", [f.column]) for f in plant.additive_faults]


@pytest.mark.parametrize("seed,stable,domain", [(5, True, "continuous"), (6, False, "continuous"),
                                                (7, True, "discrete")])
def test_relative_transfer_at_size_reads_what_the_composition_reads(seed, stable, domain, monkeypatch):
    """From PRODUCT_FORM_ORDER composed states on, relative_transfer reads R_y(p) G(p) (+ R_u) from the two
    responses: on a decoupling generator R_u and R_d stay at rounding level (≤ 1e-12) as on the composition, the
    fault channels agree with the composition's reading to 1e-9 relative; on a generator whose B is perturbed
    (nothing decoupled any more) every channel agrees to 1e-9 relative."""
    rng = np.random.default_rng(seed)
    plant = random_plant(rng, n=40, m=6, ku=3, kd=2, kf=3, stable=stable, domain=domain,
                         fault_kinds=["actuator", "sensor"])
    gen = design_uido_nullspace(plant, {}).generator.system
    assert plant.n + gen.n >= PRODUCT_FORM_ORDER
    bad = SS(gen.A, gen.B + 1e-3 * np.abs(gen.B).max() * rng.standard_normal(gen.B.shape), gen.C, gen.D, gen.ts)
    for g, decoupled in ((gen, ("u", "d")), (bad, ())):
        product = {(b, str(c)): relative_transfer(plant, g, b, c) for b, c in _channels(plant)}
        monkeypatch.setattr(internal, "PRODUCT_FORM_ORDER", 10 ** 9)  # the composition's reading
        full = {(b, str(c)): relative_transfer(plant, g, b, c) for b, c in _channels(plant)}
        monkeypatch.undo()
        for key, want in full.items():
            if key[0] in decoupled:
                assert want <= 1e-12 and product[key] <= 1e-12
            else:
                assert want > 1e-6 and product[key] == pytest.approx(want, rel=1e-9)

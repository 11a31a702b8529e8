"""The nullspace core (fdi_cli.numerics.nullspace): decoupling to rounding level at high order.

Accuracy rule (used throughout): a decoupled channel is measured by composing the exported generator
with the plant — independently of the identities that built it — at random test points p:
‖Q(p)[G_·(p); δ]‖_F / (‖Q(p)‖_F ‖[G_·(p); δ]‖_F) (δ = I for the known input u), i.e. relative to the
product of the generator's and the plant's size at p; and with the model layer's
:func:`fdi_cli.model.internal.relative_transfer` (entrywise |R_y||G| scale).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_plant

from fdi_cli.model.internal import relative_transfer
from fdi_cli.numerics import nullspace as nsm
from fdi_cli.numerics import nullspace_rows as nsr

LIMIT = 1e-9


@pytest.mark.parametrize("n, m, kd", [(50, 6, 2), (100, 8, 3), (200, 10, 3)])
def test_core_decouples_high_order_plants(n, m, kd):
    rng = np.random.default_rng(1600 + n)
    p = random_plant(rng, n=n, m=m, ku=4, kd=kd, kf=3)
    ns = nsm.nullspace_basis(p.A, p.B, p.C, p.D, p.Ed, p.Fd)
    assert ns.q == m - kd and sum(ns.degrees) == ns.order
    gen, _, _ = nsm.stable_basis(ns)
    assert gen.is_stable()
    pts = nsm.check_points(p.A, gen)
    assert nsm.decoupling_error(gen, p.A, p.B, p.C, p.D, p.B, p.D, True, p.ku, pts) <= LIMIT
    assert nsm.decoupling_error(gen, p.A, p.B, p.C, p.D, p.Ed, p.Fd, False, p.ku, pts) <= LIMIT
    assert relative_transfer(p, gen, "u") <= LIMIT and relative_transfer(p, gen, "d") <= LIMIT
    for f in p.additive_faults:  # generic faults stay visible
        assert relative_transfer(p, gen, "f", [f.column]) > nsm.SENSITIVITY_FLOOR
    # the least-order row (degree ≈ n / (m − k_d), 17–29 here) to the same accuracy
    row = nsr.least_order_row(ns, p.Ef, p.Ff, strong_points=[0.0])
    assert row.order == min(ns.degrees) and row.system.is_stable()
    assert relative_transfer(p, row.system, "u") <= LIMIT and relative_transfer(p, row.system, "d") <= LIMIT
    for f in p.additive_faults:
        assert relative_transfer(p, row.system, "f", [f.column]) > nsm.SENSITIVITY_FLOOR


def test_core_with_feedthrough_and_discrete():
    rng = np.random.default_rng(1601)
    for domain in ("continuous", "discrete"):
        p = random_plant(rng, n=12, m=5, ku=2, kd=2, kf=2, domain=domain, feedthrough=True)
        ns = nsm.nullspace_basis(p.A, p.B, p.C, p.D, p.Ed, p.Fd, ts=p.ts if p.discrete else None)
        gen, _, _ = nsm.stable_basis(ns)
        assert gen.is_stable() and ns.q == 3
        assert relative_transfer(p, gen, "u") <= LIMIT and relative_transfer(p, gen, "d") <= LIMIT
        row = nsr.least_order_row(ns, p.Ef, p.Ff, strong_points=[1.0 if p.discrete else 0.0])
        assert row.system.is_stable() and row.order == min(ns.degrees)
        assert relative_transfer(p, row.system, "u") <= LIMIT and relative_transfer(p, row.system, "d") <= LIMIT


def test_discrete_least_order_rows_of_high_degree():
    """Discrete plants, rows of degree 13 and 19: poles mirrored inside the unit circle keep 1e-9."""
    for n, m, kd in [(28, 4, 2), (40, 3, 1)]:
        p = random_plant(np.random.default_rng(n), n=n, m=m, ku=2, kd=kd, kf=3, domain="discrete")
        ns = nsm.nullspace_basis(p.A, p.B, p.C, p.D, p.Ed, p.Fd, ts=p.ts)
        row = nsr.least_order_row(ns, p.Ef, p.Ff, strong_points=[1.0])
        assert row.order == min(ns.degrees) >= 13 and row.system.is_stable()
        assert relative_transfer(p, row.system, "u") <= LIMIT and relative_transfer(p, row.system, "d") <= LIMIT
        for f in p.additive_faults:
            assert relative_transfer(p, row.system, "f", [f.column]) > nsm.SENSITIVITY_FLOOR


def test_least_order_row_is_stable_and_decoupled():
    rng = np.random.default_rng(1602)
    p = random_plant(rng, n=20, m=5, ku=2, kd=2, kf=3)
    ns = nsm.nullspace_basis(p.A, p.B, p.C, p.D, p.Ed, p.Fd)
    row = nsr.least_order_row(ns, p.Ef, p.Ff, strong_points=[0.0])
    assert row.order == min(ns.degrees) and row.system.n == row.order and row.system.is_stable()
    assert relative_transfer(p, row.system, "u") <= LIMIT and relative_transfer(p, row.system, "d") <= LIMIT
    with pytest.raises(ValueError, match="poles"):
        nsr.least_order_row(ns, p.Ef, p.Ff, poles=[-1.0])

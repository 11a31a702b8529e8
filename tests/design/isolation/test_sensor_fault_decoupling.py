"""Pure sensor faults in the Ch. 13 isolation banks of :mod:`fdi_cli.design.isolation.parity_frequency`
(Ding 2008, Sec. 13.2 Alg. 13.1 and Sec. 13.4 Alg. 13.4): a residual decoupled from a sensor fault f_j
(F_f e = e_j) does not read y_j, exactly.

Before: the decoupling was rounding noise of ≈1e-14 relative to ‖R_y‖, which the composed relative-transfer
check (floor 1e-6 ‖R_y‖‖G‖) read as 1e-8 … 7e-8, so small random plants were refused with NumericsError.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_plant

from fdi_cli.design.isolation.parity_frequency import (
    FREQ_OPTIONS,
    PARITY_OPTIONS,
    design_isolation_freq,
    design_isolation_parity,
    freq_postfilter,
)
from fdi_cli.model.internal import relative_transfer
from fdi_cli.model.options import validate_options as vo
from fdi_cli.numerics.statespace import SS, series


def _tall(seed, domain):
    return random_plant(np.random.default_rng(seed), n=3, m=3, ku=1, kd=0, kf=2, domain=domain)


def _points(discrete):
    th = np.array([0.3, 1.1, 2.4])
    return np.exp(1j * th) * 1.05 if discrete else np.array([0.2j, 1.3j, 0.5 + 4j])


def _ry(gen, ku, m, p):
    return gen.columns(slice(ku, ku + m)).freqresp(p)


def test_parity_bank_decouples_a_sensor_fault_exactly():
    """Discrete basic plant (seed 11; before: best relative transfer 1.1e-8 > 1e-8, NumericsError): r_f2 has exact
    zero weight on y1 (f1's sensor) and the decoupling of d and f2 from r_f1 verifies at rounding level."""
    pl = random_plant(np.random.default_rng(11), n=3, m=2, ku=1, kd=1, kf=2, domain="discrete")
    res = design_isolation_parity(pl, vo(PARITY_OPTIONS, {}, "d", None))
    assert res.checks["decoupling_relative_max"] <= 1e-12
    assert res.generator.signatures == {"f1": (1, 0), "f2": (0, 1)}
    gen = res.generator.system
    # independent: f1 → r_f2 vanishes exactly at any point (y1 is not read); r_f1 still sees f1
    Rf = _ry(gen, pl.ku, pl.m, _points(True)) @ pl.Ff[:, 0]
    assert np.max(np.abs(Rf[:, 1])) == 0.0
    assert np.min(np.abs(Rf[:, 0])) > 1e-3


@pytest.mark.parametrize("seed,domain", [(11, "discrete"), (42, "continuous"), (11, "continuous")])
def test_freq_bank_cancels_sensor_faults_to_rounding_and_disconnects_them(seed, domain):
    """Alg. 13.1 on m = 3, a sensor and an actuator fault (before: relative transfer 2.7e-8 (discrete, seed 11) and
    1.26e-8 (continuous, seed 42) > 1e-8, NumericsError). The transfer R_i M̂_u e_j that the design disconnects is
    recomputed here from the post-filter and the FDF without the disconnection: ≤ 1e-12 ‖R_y‖ at every point."""
    from fdi_cli.design.observer_parity.fdf import default_filter_weights, placed_or_riccati_gain

    pl = _tall(seed, domain)
    res = design_isolation_freq(pl, vo(FREQ_OPTIONS, {}, "d", None))
    assert res.checks["decoupling_relative_max"] <= 1e-12
    assert res.checks["sensor_fault_cancellation_relative"]["r_f2"]["f1"] <= 1e-12
    assert res.generator.signatures == {"f1": (1, 0), "f2": (0, 1)}
    gen = res.generator.system
    assert np.max(np.abs(_ry(gen, pl.ku, pl.m, _points(pl.discrete))[:, 1, 0])) == 0.0  # r_f2 does not read y1
    assert relative_transfer(pl, gen, "u") <= 1e-12
    # the undisconnected composition: the same rows rebuilt from the package's pieces
    L, _ = placed_or_riccati_gain(pl.A, pl.C, None, pl.discrete, "t", default_filter_weights(pl))
    ts = pl.ts if pl.discrete else None
    Ao = pl.A - L @ pl.C
    fdf = SS(Ao, np.hstack([pl.B - L @ pl.D, L]), -pl.C, np.hstack([-pl.D, np.eye(pl.m)]), ts)
    rows, _, _, _ = freq_postfilter(Ao, pl.Ef - L @ pl.Ff, pl.C, pl.Ff, pl.discrete, ts)
    full = series(fdf, rows[1])
    Ry = _ry(full, pl.ku, pl.m, _points(pl.discrete))
    rel = np.abs(Ry[:, 0, 0]) / np.linalg.norm(Ry[:, 0, :], axis=1)
    assert np.max(rel) <= 1e-12, rel

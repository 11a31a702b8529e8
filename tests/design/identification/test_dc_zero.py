"""Issue #19 item 7: identifying constant faults through a transmission zero of Ḡ_f at DC is a warning naming the
zero and the fault, for every fault identification method (or a refusal naming the zero). The warning's claim is
checked independently: the exported filter's gain from that fault at DC is ~0 (or its pole cancelling the zero
sits at rounding level), and a fault without the zero gets no warning."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import block_diag
from scipy.signal import tf2ss
from test_identification import _plant
from test_identification_dt import _dt_siso
from test_identification_optimal import Z, example_14_2_channel

from fdi_cli.design.identification.dc_zero import dc_zero_warnings
from fdi_cli.design.registry import get_method
from fdi_cli.errors import MethodNotApplicable
from fdi_cli.model.internal import internal_form
from fdi_cli.model.options import validate_options as vo

LOWPASS = {"weighting": {"num": [1], "den": [1, 1]}}  # w(0) = 1: asks for constant faults
WEIGHTED = ("fid-optimal", "fid-optimal-h2", "fid-weighted")
METHODS = ("fid-pfi", "fid-lcf", "fid-two-step", "fid-derivative", "fid-uio", *WEIGHTED, "fid-size")


def _design(name, plant, opts=None):
    m = get_method(name)
    return m.design(plant, vo(m.options, opts if opts is not None else (LOWPASS if name in WEIGHTED else {}),
                              "d", None))


def _dc_gain(plant, gen, fault_col, row):
    form = internal_form(plant, gen)
    Rf = form.system.columns([form.slices["f"].start + fault_col])
    return float(np.abs(Rf.at_frequencies(np.array([0.0]))[0])[row, 0])


def _dc_warnings(res):
    return [w for w in res.warnings if "transmission zero at DC" in w]


@pytest.mark.parametrize("name", METHODS)
def test_every_identification_method_warns_or_refuses_on_a_dc_zero(name):
    """g = s(s − 4.3163)/((s+1)(s+3)): a zero at s = 0 in f1's channel. Each method either refuses (exit 3) naming
    the zero or designs and warns naming the zero (s = 0) and f1."""
    pl = example_14_2_channel()
    try:
        res = _design(name, pl)
    except MethodNotApplicable as exc:
        assert "0.0" in exc.condition or "e-16" in exc.condition, exc.condition  # names the zero at s = 0
        return
    dc = _dc_warnings(res)
    assert len(dc) == 1 and "s = 0" in dc[0] and "f1" in dc[0], res.warnings
    gen = res.generator.system
    # independently: the filter cannot follow a constant f1; either its DC gain is ~0, or a filter pole sits at
    # rounding level on the zero (fid-lcf: the Riccati filter of Thm 14.2 cancels it, time constant ~1e8 s)
    slowest = float(np.min(np.abs(gen.poles()))) if gen.n else np.inf
    assert _dc_gain(pl, gen, 0, 0) < 1e-3 or slowest < 1e-6 * (1 + Z), (name, slowest)


@pytest.mark.parametrize("name", ("fid-lcf", "fid-size", "fid-optimal"))
def test_no_warning_without_a_dc_zero(name):
    """g = (s + 2)(s − 4.3163)/((s+1)(s+3)): no zero at DC, no warning."""
    from test_identification_optimal import _siso_plant

    pl = _siso_plant(np.polymul([1, 2], [1, -Z]), np.polymul([1, 1], [1, 3]))
    try:
        res = _design(name, pl)
    except MethodNotApplicable:
        pytest.skip(f"{name} does not apply to this channel")
    assert not _dc_warnings(res), res.warnings


def test_a_weighting_that_excludes_dc_raises_no_warning():
    """fid-weighted with w̄ = s/(s+1)² (w̄(0) = 0) on the DC-zero channel: the target asks for no constant fault."""
    res = _design("fid-weighted", example_14_2_channel(), {"weighting": {"num": [1, 0], "den": [1, 2, 1]}})
    assert not _dc_warnings(res), res.warnings


def test_the_warning_names_only_the_fault_along_the_zero_direction():
    """Two decoupled channels, y1 = (s+3)/(s+1) f1 and y2 = s/(s+2) f2: the zero at s = 0 is f2's; fid-size
    warns and names f2, not f1; the exported filter passes f1 at DC and not f2."""
    A1, B1, C1, D1 = tf2ss([1, 3], [1, 1])
    A2, B2, C2, D2 = tf2ss([1, 0], [1, 2])
    A, Ef, C, Ff = block_diag(A1, A2), block_diag(B1, B2), block_diag(C1, C2), block_diag(D1, D2)
    pl = _plant(A, np.ones((2, 1)), C, np.zeros((2, 1)), Ef, Ff)
    res = _design("fid-size", pl)
    dc = _dc_warnings(res)
    assert len(dc) == 1 and "fault(s) f2 " in dc[0], res.warnings
    assert dc_zero_warnings(pl, [pl.faults[0]], "fid-size") == []
    gen = res.generator.system
    assert _dc_gain(pl, gen, 0, 0) > 0.5 and _dc_gain(pl, gen, 1, 1) < 1e-9


def test_discrete_plants_are_warned_at_z_1():
    """g(z) = (z − 1)/((z − 0.5)(z − 0.2)) has a zero at z = 1: fid-size warns with "z = 1"; with a zero at
    z = 0.3 it does not."""
    res = _design("fid-size", _dt_siso([1, -1], np.polymul([1, -0.5], [1, -0.2])))
    dc = _dc_warnings(res)
    assert len(dc) == 1 and "z = 1" in dc[0] and "f1" in dc[0], res.warnings
    ok = _design("fid-size", _dt_siso([1, -0.3], np.polymul([1, -0.5], [1, -0.2])))
    assert not _dc_warnings(ok), ok.warnings

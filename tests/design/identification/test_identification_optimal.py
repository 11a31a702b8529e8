"""Optimal / weighted fault identification and fault size (Ding 2008, Secs. 14.3–14.5, Alg. 14.4–14.7,
Lemma 7.7; Example 14.2, Ch. 12–14 digest §2.11)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import tf2ss
from test_identification import _plant

from fdi_cli.design.identification import optimal as io
from fdi_cli.design.identification.perfect import identity_error
from fdi_cli.design.registry import get_method
from fdi_cli.errors import MethodNotApplicable
from fdi_cli.model.internal import relative_transfer
from fdi_cli.model.options import validate_options as vo

Z = 4.3163


def _siso_plant(num, den, Ed=None, Fd=None):
    A, B, C, D = tf2ss(num, den)
    return _plant(A, np.ones((A.shape[0], 1)), C, np.zeros((1, 1)), B, D, Ed=Ed, Fd=Fd)


def example_14_2_channel():
    """g_1 = s(s − 4.3163)/((s+1)(s+3)) (Example 13.4 post-filtered residual, channel 1)."""
    return _siso_plant(np.polymul([1, 0], [1, -Z]), np.polymul([1, 1], [1, 3]))


def _close(p, q, tol=1e-6):
    p, q = np.asarray(p, float), np.asarray(q, float)
    return p.shape == q.shape and np.allclose(p / p[0], q / q[0], atol=tol)


def test_registered():
    for name in ("fid-optimal", "fid-weighted", "fid-size"):
        assert get_method(name).priority <= 1


def test_example_14_2_alg_14_5_and_14_7():
    """g̃_1 = s(s−4.3163)/((s+1)(s+4.3163)), g_1,0 = (s+4.3163)/(s+3), q_1 = (s+3)/(s+4.3163) (book's
    4.3463 is a typo, digest §2.11); f̂ = g̃_1 f exactly."""
    pl = example_14_2_channel()
    res = io.design_size(pl, vo(io.SIZE_OPTIONS, {}, "d", None))
    c = res.checks["f1"]
    assert _close(c["g_o"][0], [1, Z]) and _close(c["g_o"][1], [1, 3])
    assert _close(c["q"][0], [1, 3]) and _close(c["q"][1], [1, Z])
    assert _close(c["target"][0], np.polymul([1, 0], [1, -Z]))
    assert _close(c["target"][1], np.polymul([1, 1], [1, Z]))
    assert c["achieved_index"] < 1e-8 and c["claimed_index"] == 0.0
    assert relative_transfer(pl, res.generator.system, "u") <= 1e-9
    assert any("g̃ f" in n and "band" in n for n in res.notes)


def test_example_14_2_alg_14_6_nehari():
    """w̄ = 10(s+1)/(s+10): λ = |w̄(4.3163)| = 3.7135 (Lemma 7.7), λ² = 13.790 (Alg. 14.4), q̄ =
    6.2865(s+4.3163)/(s+10), w̄ − q̄ḡ all-pass (digest §2.11; the printed q̄ is not reproducible)."""
    pl = example_14_2_channel()
    res = io.design_weighted(pl, vo(io.WEIGHTED_OPTIONS, {"weighting": {"num": [10, 10], "den": [1, 10]}}, "d", None))
    c = res.checks["f1"]
    assert c["nehari_lambda"] == pytest.approx(3.71346, rel=1e-4)
    assert c["lemma_7_7"] == pytest.approx(c["nehari_lambda"], rel=1e-9)
    assert c["lambda_sq"] == pytest.approx(13.790, rel=1e-4)
    qb = np.asarray(c["qbar"][0]) / c["qbar"][1][0]
    assert qb[0] == pytest.approx(6.2865, rel=1e-4) and qb[1] / qb[0] == pytest.approx(Z, rel=1e-6)
    assert _close(c["qbar"][1], [1, 10])
    assert c["allpass_deviation"] < 1e-8
    # claimed optimum = index of the exported generator composed with the plant (independent)
    assert c["achieved_index"] == pytest.approx(c["claimed_index"], rel=1e-4)
    assert relative_transfer(pl, res.generator.system, "u") <= 1e-9
    assert any("w̄ g_jω f" in n and "band" in n for n in res.notes)
    W = res.generator.matrices["weighting_data_f1"]
    assert W.shape[0] == 5 and np.all(np.abs(W[1] + 1j * W[2]) <= 10 + 1e-9)


def test_weighted_state_space_option_and_state_space_weighting_equal():
    pl = example_14_2_channel()
    r1 = io.design_weighted(pl, vo(io.WEIGHTED_OPTIONS, {"weighting": {"A": [[-10]], "B": [[1]], "C": [[-90]],
                                                                           "D": [[10]]}}, "d", None))
    assert r1.checks["f1"]["nehari_lambda"] == pytest.approx(3.71346, rel=1e-4)


def test_two_rhp_zeros_lemma_7_7():
    """Two RHP zeros: Alg. 14.4 value = Lemma 7.7 Pick value; error all-pass; index checked via the plant."""
    num = np.polymul([1, -1], [1, -3])
    pl = _siso_plant(num, np.polymul([1, 2], [1, 5]))
    res = io.design_weighted(pl, vo(io.WEIGHTED_OPTIONS, {"weighting": {"num": [1], "den": [0.5, 1]}}, "d", None))
    c = res.checks["f1"]
    assert c["nehari_lambda"] == pytest.approx(c["lemma_7_7"], rel=1e-6)
    assert c["allpass_deviation"] < 1e-6
    assert c["achieved_index"] == pytest.approx(c["claimed_index"], rel=1e-4)


def test_perfect_identification_recovered_by_weighted():
    """Minimum-phase biproper channel and w̄ = 1: λ = 0 and f̂ = f (Thm 14.1)."""
    pl = _siso_plant([1, 2], [1, 1])
    res = io.design_weighted(pl, vo(io.WEIGHTED_OPTIONS, {"weighting": {"num": [1]}}, "d", None))
    assert res.checks["f1"]["nehari_lambda"] == 0.0
    assert identity_error(pl, res.generator.system, pl.additive_faults) < 1e-8
    assert any("perfect identification" in n for n in res.notes)


def test_not_isolated_is_refused():
    A = -np.eye(2)
    pl = _plant(A, np.ones((2, 1)), np.eye(2), np.zeros((2, 1)), np.array([[1.0, 1], [0, 1]]), np.zeros((2, 2)))
    with pytest.raises(MethodNotApplicable):
        io.design_size(pl, vo(io.SIZE_OPTIONS, {}, "d", None))


def test_optimal_lmi_perfect_identification():
    """Sensor faults (F_f = I), stable A, no disturbance: the optimum of ‖W − RḠ_f‖∞ is 0 and the design
    recovers f̂ = f."""
    A = np.array([[-1.0, 0.5], [0, -2]])
    pl = _plant(A, np.ones((2, 1)), np.eye(2), np.zeros((2, 1)), np.zeros((2, 2)), np.eye(2), kinds=["sensor"] * 2)
    res = io.design_optimal(pl, vo(io.OPTIMAL_OPTIONS, {}, "d", None))
    assert res.checks["lmi_optimum"] < 1e-4
    assert identity_error(pl, res.generator.system, pl.additive_faults) < 1e-3
    assert relative_transfer(pl, res.generator.system, "u") <= 1e-9


def test_optimal_lmi_weighted_with_disturbance_index_independent():
    """Example 14.2 channel with a disturbance and w̄ = 10(s+1)/(s+10): the exported generator composed with
    the plant reproduces the claimed index; LMI optimum ≤ index ≤ (1 + relax)·optimum; with ρ → small the
    index lies between the Nehari value λ = 3.7135 (a lower bound for every R) and the LMI bound."""
    num, den = np.polymul([1, 0], [1, -Z]), np.polymul([1, 1], [1, 3])
    A = tf2ss(num, den)[0]
    pl = _siso_plant(num, den, Ed=np.array([[0.0], [1.0]][:A.shape[0]]), Fd=np.array([[0.2]]))
    opts = vo(io.OPTIMAL_OPTIONS, {"weighting": {"num": [10, 10], "den": [1, 10]}, "rho": 1e-3}, "d", None)
    res = io.design_optimal(pl, opts)
    c = res.checks
    idx = io.optimal_index(pl, res.generator.system, pl.additive_faults, (np.array([10.0, 10]), np.array([1.0, 10])),
                           1e-3)
    assert idx == pytest.approx(c["claimed_index"], rel=1e-4)
    assert idx <= c["lmi_bound"] * (1 + 1e-5) + 1e-7
    # Nehari / Lemma 7.7 lower bound (any R: |w̄(4.3163)|), reached up to the LMI margins
    assert 3.71346 * (1 - 1e-6) <= idx <= 3.71346 * 1.02
    assert relative_transfer(pl, res.generator.system, "u") <= 1e-9


def test_optimal_constant_weight_nmp_warns():
    """Thm 14.5: unweighted OFIP on a non-minimum-phase channel: optimum ≈ 1 and a warning."""
    pl = example_14_2_channel()
    res = io.design_optimal(pl, vo(io.OPTIMAL_OPTIONS, {}, "d", None))
    assert res.checks["lmi_optimum"] == pytest.approx(1.0, abs=1e-3)
    assert any("Thm 14.5" in w for w in res.warnings)


def test_constant_faults_through_a_zero_at_dc_are_warned_about():
    """Issue #19: g = s(s − 4.3163)/((s+1)(s+3)) has a zero at s = 0; identifying constant faults (w = 1/(s+1),
    w(0) = 1) cannot work, the warning names the zero and the fault; a weighting with w(0) = 0 raises none, and
    the estimate of a constant fault through the exported filter indeed fades (its DC gain is ~0)."""
    pl = example_14_2_channel()
    res = io.design_optimal(pl, vo(io.OPTIMAL_OPTIONS, {"weighting": {"num": [1], "den": [1, 1]}}, "d", None))
    dc = [w for w in res.warnings if "transmission zero at DC" in w]
    assert len(dc) == 1 and "s = 0" in dc[0] and "f1" in dc[0], res.warnings
    from fdi_cli.model.internal import internal_form

    form = internal_form(pl, res.generator.system)
    Rf = form.system.columns([form.slices["f"].start])
    assert abs(Rf.at_frequencies(np.array([1e-6]))[0, 0, 0]) < 1e-3  # f̂ of a constant f is ~0
    band = io.design_optimal(pl, vo(io.OPTIMAL_OPTIONS, {"weighting": {"num": [1, 0], "den": [1, 2, 1]}}, "d", None))
    assert not [w for w in band.warnings if "transmission zero at DC" in w]

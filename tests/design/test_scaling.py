"""Residual scaling (fdi_cli/design/scaling.py, issue #16 item 4): scaling r by the recorded power of two changes no
alarm, FAR, FDR, delay or verdict (same seed), multiplies the exported C, D, every evaluation J and the threshold by
exactly that factor, and leaves the smallest sensitive fault gain in [2^-1/2, 2^1/2) — checked from the exported
generator composed with the plant by numpy here, not by the pipeline's own composition."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import plant_spec_dict, random_plant

from fdi_cli.api import export, load_spec
from fdi_cli.errors import SpecError
from fdi_cli.pipeline import assess, design_one

RTOL = 1e-9  # relative agreement of a recomputed gain or threshold (norm computations are exact only to rounding)
LMI_RTOL = 1e-6  # the same for a gain certified by an SDP solver (its accuracy, ~1e-7)
LOW, HIGH = 2 ** -0.5, 2 ** 0.5


def _pair(spec, method=None, runs=20, seed=5):
    """(design, threshold, assessment, signals) with the default scaling and with ``-o scaling=none``."""
    out = []
    for ov in (None, {"scaling": "none"}):
        d = design_one(spec, spec.designs[0], method, ov)
        with np.errstate(all="ignore"):
            th, a, sig = assess(spec, d, runs, seed)
        out.append((d, th, a, sig))
    return out


def _check_invariance(spec, method=None, degree=1, runs=20):
    (on, th1, a1, s1), (off, th0, a0, s0) = _pair(spec, method, runs)
    sc = on.scaling
    s = sc["factor"]
    assert off.scaling["factor"] == 1.0 and off.scaling["reason"]
    assert s == math.ldexp(1.0, sc["exponent"]) and sc["factors"] == [s]
    g1, g0 = on.result.generator.system, off.result.generator.system
    # (b) exported matrices: A, B unchanged, C, D times the factor, exactly
    assert np.array_equal(g1.A, g0.A) and np.array_equal(g1.B, g0.B)
    assert np.array_equal(g1.C, s * g0.C) and np.array_equal(g1.D, s * g0.D)
    # every J scales exactly (power of two), so the per-run alarms against the threshold are the same
    k = s ** degree
    assert np.array_equal(s1["J_fault_free_max"], k * s0["J_fault_free_max"])
    for name, sc1 in s1["scenarios"].items():
        assert np.array_equal(sc1["J_band"][1], k * s0["scenarios"][name]["J_band"][1])
    t1, t0 = np.asarray(s1["threshold"], float), np.asarray(s0["threshold"], float)
    # gains from an SDP (the threshold generator's robust gains, Thms 9.x) are accurate to the solver's 1e-7, not
    # to rounding: the scaled problem is a different SDP instance
    th_rtol = LMI_RTOL if th1.get("method") in ("generator", "norm-lmi") else RTOL
    np.testing.assert_allclose(t1, k * t0, rtol=th_rtol)
    assert th1["value"] == pytest.approx(k * th0["value"], rel=th_rtol)
    assert th1["rounding_level"] == pytest.approx(k * th0["rounding_level"], rel=RTOL)
    if t1.ndim == 0:  # a constant threshold: the runs above it are the same (a threshold generator's per-sample
        assert np.array_equal(s1["J_fault_free_max"] > t1, s0["J_fault_free_max"] > t0)  # alarms: in a1 == a0 below
    # (a) FAR, FDR, delays, verdicts, isolation: identical; a bank's group thresholds scale with r
    if "isolation" in a1:
        iso1, iso0 = a1["isolation"].pop("thresholds"), a0["isolation"].pop("thresholds")
        np.testing.assert_allclose(iso1, k * np.asarray(iso0), rtol=RTOL)
        np.testing.assert_allclose(s1["isolation_thresholds"], k * np.asarray(s0["isolation_thresholds"]), rtol=RTOL)
    assert a1 == a0
    assert th1.get("at_rounding_level") == th0.get("at_rounding_level")
    # the reference gain is O(1) after scaling
    ref = sc["reference"]
    if sc["reason"] is None:
        assert LOW <= ref["gain_after"] < HIGH and ref["gain_after"] == s * ref["gain_before"]
    return on, off


def _freq(sys_A, sys_B, sys_C, sys_D, s):
    n = sys_A.shape[0]
    return sys_C @ np.linalg.solve(s * np.eye(n) - sys_A, sys_B) + sys_D


def _fault_response(plant, exported, col, s):
    """R_f(s) of one fault column: the exported generator's [u; y] → r driven by G_yf(s), composed here."""
    Ag, Bg, Cg, Dg = (np.asarray(exported[k], float) for k in "ABCD")
    ku = plant.ku
    Gyf = _freq(plant.A, plant.Ef[:, [col]], plant.C, plant.Ff[:, [col]], s)
    return _freq(Ag, Bg[:, ku:] @ Gyf, Cg, Dg[:, ku:] @ Gyf, s)


def _independent_gain(plant, exported, col, rtol):
    """The rule's gain of one fault from the exported generator: DC where > rtol × peak, else the peak (dense grid
    with a bounded refinement)."""
    from scipy.optimize import minimize_scalar

    mags = np.abs(np.concatenate([np.linalg.eigvals(plant.A), np.linalg.eigvals(np.asarray(exported["A"], float))]))
    w = np.logspace(math.log10(mags.min() / 1e3), math.log10(mags.max() * 1e3), 4000)

    def g(x):
        return float(np.linalg.norm(_fault_response(plant, exported, col, 1j * x), 2))

    vals = np.array([g(x) for x in w])
    i = int(vals.argmax())
    r = minimize_scalar(lambda x: -g(x), bounds=(w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]), method="bounded",
                        options={"xatol": 1e-12 * w[i]})
    peak = max(vals.max(), -r.fun, g(0.0))
    dc = g(0.0)
    return (dc, "dc_gain") if dc > rtol * peak else (peak, "hinf")


def _check_smallest_gain(spec, method=None):
    """(c): from ``fdi export`` and the plant alone, the reference fault's gain is the recorded one and the smallest
    over the sensitive faults (continuous generators of stable plants)."""
    from fdi_cli.numerics.defaults import defaults

    exp = export(spec, method)
    sc = exp["scaling"]
    assert sc["mode"] == "fault-gain" and sc["reason"] is None
    plant = spec.plant
    d = design_one(spec, spec.designs[0], method)
    gains = {f.name: _independent_gain(plant, exp, f.column, defaults["sensitivity_rtol"])
             for f in plant.additive_faults if d.result.indices["sensitive_to"][f.name]}
    ref = sc["reference"]
    gain, kind = gains[ref["fault"]]
    assert kind == ref["kind"]
    assert gain == pytest.approx(ref["gain_after"], rel=1e-6 if kind == "hinf" else RTOL)
    assert LOW * (1 - RTOL) <= gain < HIGH * (1 + RTOL)
    assert min(v for v, _ in gains.values()) >= gain * (1 - 1e-6)


BENCHMARKS = [("dc_motor", None), ("ehsa", None), ("inverted_pendulum", None), ("three_tank", None),
              ("vehicle_lateral", None), ("vehicle_lateral", "dos")]


@pytest.mark.slow
@pytest.mark.parametrize("name,method", BENCHMARKS)
def test_benchmark_verdicts_do_not_depend_on_the_scaling(name, method):
    spec = load_spec(name)
    on, _ = _check_invariance(spec, method)
    for f, v in on.result.indices["faults"].items():  # report consistency: no H∞ norm below the DC gain
        assert v["hinf"] >= v["dc_gain"] * (1 - 1e-6), (f, v)


def test_ehsa_uido_gains_become_order_one():
    spec = load_spec("ehsa")
    d = design_one(spec, spec.designs[0])
    sc = d.scaling
    assert sc["reference"]["gain_before"] < 1e-12 and LOW <= sc["reference"]["gain_after"] < HIGH
    for v in d.result.indices["faults"].values():
        assert v["hinf"] >= v["dc_gain"] * (1 - 1e-6)  # ‖R_f1‖∞ was 0 beside a DC gain of 2e-13


def _random_spec(seed, method, function="rms", threshold=None, **kw):
    rng = np.random.default_rng(seed)
    plant = random_plant(rng, **kw)
    sim = {"duration": 20.0, "runs": 20, "seed": 3,
           "scenarios": [{"name": f"s_{f.name}", "fault": f.name, "shape": "step", "start": 10.0, "magnitude": 1.0}
                         for f in plant.faults]}
    spec = plant_spec_dict(plant, f"scaling{seed}", method,
                           evaluation={"function": function, "window": 1.0,
                                       "threshold": threshold or {"method": "norm"}}, simulation=sim)
    return load_spec(spec)


RANDOM = [(1, "fdf", "rms", None, {}), (2, "uido", "rms", None, {"n": 4, "m": 3, "kd": 1}),
          (3, "fdf", "peak", {"method": "simulation", "far": 0.05}, {"n": 3, "m": 2}),
          (4, "uido", "average", None, {"n": 5, "m": 3, "kd": 2, "kf": 3}),
          (6, "parity", "rms", None, {"n": 3, "m": 2})]  # a discrete generator on a continuous plant


@pytest.mark.parametrize("seed,method,function,threshold,kw", RANDOM)
def test_random_plants_verdicts_do_not_depend_on_the_scaling(seed, method, function, threshold, kw):
    _check_invariance(_random_spec(seed, method, function, threshold, **kw), degree=1)


def test_chi2_with_the_whitening_weight_is_scale_free():
    """chi2 with W = Σ_r⁻¹ (weight auto) is homogeneous of degree 0: J itself is unchanged by the scaling."""
    plant = random_plant(np.random.default_rng(5), n=3, m=2, kd=1)
    raw = plant_spec_dict(plant, "chi2", "fdf", noise={"measurement": {"covariance": (0.01 * np.eye(2)).tolist()}},
                          evaluation={"function": "chi2", "window": 1.0, "threshold": {"method": "chi2", "far": 0.05}},
                          simulation={"duration": 20.0, "runs": 20, "seed": 3, "scenarios": [
                              {"name": "s1", "fault": "f1", "shape": "step", "start": 10.0, "magnitude": 1.0}]})
    _check_invariance(load_spec(raw), degree=0)


@pytest.mark.parametrize("seed,method,kw", [(11, "fdf", {}), (12, "uido", {"n": 4, "m": 3, "kd": 1}),
                                            (13, "fdf", {"n": 5, "m": 3, "kf": 3})])
def test_smallest_sensitive_fault_gain_is_order_one_from_the_export(seed, method, kw):
    _check_smallest_gain(_random_spec(seed, method, **kw))


def test_scaling_off_by_spec_and_by_option():
    spec = _random_spec(1, "fdf")
    raw = plant_spec_dict(spec.plant, "off", None)
    raw["design"] = {"method": "fdf", "scaling": "none"}
    d = design_one(load_spec(raw), load_spec(raw).designs[0])
    assert d.scaling["mode"] == "none" and d.scaling["factor"] == 1.0
    with pytest.raises(SpecError, match="-o scaling"):
        design_one(spec, spec.designs[0], None, {"scaling": "bogus"})
    assert export(spec, None, {"scaling": "none"})["scaling"]["mode"] == "none"


def test_fault_estimators_are_not_scaled():
    spec = _random_spec(7, "fid-pfi", n=3, m=3, kf=2, kd=0, fault_kinds=["sensor"])
    d = design_one(spec, spec.designs[0])
    assert d.scaling["factor"] == 1.0 and "estimate" in d.scaling["reason"]


@pytest.mark.parametrize("name,method,key", [("vehicle_lateral", "integrated", "threshold"),
                                             pytest.param("vehicle_lateral", "refmodel-polytopic", "d → r gain",
                                                          marks=pytest.mark.slow)])
def test_designs_that_certify_their_own_gains_are_not_scaled(name, method, key):
    """A design whose checks certify its own residual's gain keeps the factor 1 and says why. The reference-model
    design runs with the common Lyapunov matrix and no refinement rounds (the book's block-diagonal LMI, about a third
    of the default's CPU): the decision reads only whether the d → r certificate exists, not how tight it is."""
    spec = load_spec(name)
    opts = {"L_bound": 200, "lyapunov": "common", "refine": 0} if method.startswith("refmodel") else None
    d = design_one(spec, spec.designs[0], method, opts)
    assert d.scaling["factor"] == 1.0 and key in d.scaling["reason"]


def test_fault_norms_at_size_are_the_scalings_times_its_factor():
    """From HINF_MINIMAL_ORDER states of the composed system on, the design indices reuse the scaling's verified
    ‖R_f‖∞ times its power-of-two factor: each equals a fresh hinf_norm of the scaled residual's fault column and
    the peak of a dense frequency sweep of the exported generator composed with the plant here (1e-9 / 1e-6)."""
    from fdi_cli.model.internal import internal_form
    from fdi_cli.numerics.norms import HINF_MINIMAL_ORDER, hinf_norm, stable_part

    spec = _random_spec(16, "fdf", n=40, m=3, kd=1, kf=3)
    d = design_one(spec, spec.designs[0])
    plant, gen = spec.plant, d.result.generator.system
    form = internal_form(plant, gen)
    assert form.system.n >= HINF_MINIMAL_ORDER and d.scaling["reason"] is None and d.scaling["factor"] != 1.0
    exp = export(spec)
    for f in plant.additive_faults:
        got = d.result.indices["faults"][f.name]["hinf"]
        assert got == pytest.approx(hinf_norm(stable_part(form.fault(plant, f.name)), zero_test=False), rel=RTOL)
        peak, _ = _independent_gain(plant, exp, f.column, math.inf)  # the dense sweep's peak, refined
        assert got == pytest.approx(peak, rel=1e-6)

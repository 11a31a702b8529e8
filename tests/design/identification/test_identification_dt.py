"""Discrete-time fault identification filters, the H2 OFIP and the disturbance-constrained problems
(Ding 2008, Secs. 14.2–14.5, (14.19), (14.26), (14.40)–(14.47); Ch. 12–14 digest C14.4–C14.13)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_plant
from fault_simulation import simulate_faults
from scipy.signal import tf2ss
from test_identification_optimal import Z, _siso_plant

from fdi_cli.design.identification import derivative as im
from fdi_cli.design.identification import h2 as ih
from fdi_cli.design.identification import optimal as io
from fdi_cli.design.identification.perfect import identity_error
from fdi_cli.design.optimal.unified import fdf_generator
from fdi_cli.design.registry import get_method
from fdi_cli.errors import MethodNotApplicable
from fdi_cli.model.internal import internal_form, relative_transfer
from fdi_cli.model.options import validate_options as vo
from fdi_cli.model.plant import DisturbanceGroup, Fault, Plant
from fdi_cli.numerics.norms import hinf_norm
from fdi_cli.numerics.statespace import SS, series

W_DT = {"num": [0.1], "den": [1, -0.9]}  # w(z) = 0.1/(z − 0.9), unit DC gain


def _dt_siso(num, den, Ed=None, Fd=None, ts=0.1):
    """Discrete SISO fault channel g(z) = num/den (a process fault), optional disturbance."""
    A, B, C, D = tf2ss(num, den)
    n = A.shape[0]
    Ed = np.zeros((n, 0)) if Ed is None else Ed
    Fd = np.zeros((1, Ed.shape[1])) if Fd is None else Fd
    return Plant(A=A, B=np.ones((n, 1)), C=C, D=np.zeros((1, 1)), Ed=Ed, Fd=Fd, Ef=B, Ff=D, domain="discrete",
                 ts=ts, inputs=("u",), outputs=("y0",),
                 disturbances=tuple(DisturbanceGroup(f"d{i}", (i,)) for i in range(Ed.shape[1])),
                 faults=(Fault("f1", "process", 0),))


def _nmp_dt_channel():
    """g(z) = (z − 1.5)(z + 0.2)/((z − 0.5)(z + 0.3)): one zero outside the unit disc, a disturbance."""
    return _dt_siso(np.polymul([1, -1.5], [1, 0.2]), np.polymul([1, -0.5], [1, 0.3]),
                    Ed=np.array([[1.0], [0.0]]), Fd=np.array([[0.1]]))


# ---- task 1: discrete-time fid-derivative / fid-uio -------------------------------------------------------

@pytest.mark.parametrize("method", ["derivative", "uio"])
def test_dt_derivative_filters_track_step_and_ramp_with_one_sample_lag(method):
    """Sensor + process fault (rank F_f = 1 < k_f): y(k+1) in place of ẏ; f̂(k) = f(k − 1) exactly after the
    transient (the UIO's sensor channel, seen through F_f, even without the lag), ≤ 1e-6 relative."""
    pl = random_plant(np.random.default_rng(0), n=3, m=2, ku=1, kd=0, kf=2, domain="discrete", ts=0.1,
                      fault_kinds=("sensor", "process"))
    fn, sch = (im.design_derivative, im.DERIV_OPTIONS) if method == "derivative" else (im.design_uio_fif,
                                                                                         im.UIO_OPTIONS)
    res = fn(pl, vo(sch, {}, "d", None))
    gen = res.generator
    assert gen.system.discrete and res.checks["target_error"] < 1e-9 and res.checks["delay_samples"] == 1
    k = np.arange(300)
    step, ramp = 1.5 * (k >= 50), 0.03 * np.clip(k - 50, 0, None)
    exact = {f.name for f in pl.faults if any(n.startswith(f"f̂_{f.name} = f_{f.name} (seen") for n in res.notes)}
    assert exact == (set() if method == "derivative" else {"f1"})
    for f in pl.faults:
        for sig in (step, ramp):
            r = simulate_faults(pl, gen.system, [f.column], sig[None], u=np.sin(0.1 * k)[:, None])[0]
            target = sig if f.name in exact else np.concatenate([[0.0], sig[:-1]])
            err = np.abs(r[:, gen.estimates[f.name]] - target)[k > 250].max()
            assert err <= 1e-6 * np.abs(sig).max(), (f.name, err)
            others = [gen.estimates[g.name] for g in pl.faults if g.name != f.name]
            assert np.abs(r[k > 250][:, others]).max() <= 1e-6 * np.abs(sig).max()
    assert relative_transfer(pl, gen.system, "u") <= 1e-9


def test_dt_derivative_refuses_zeros_outside_unit_disc():
    pl = random_plant(np.random.default_rng(7), n=3, m=2, ku=1, kd=0, kf=2, domain="discrete", ts=0.1,
                      fault_kinds=("sensor", "process"))
    with pytest.raises(MethodNotApplicable, match=r"C2 fails.*\|z\| ≥ 1"):
        im.design_derivative(pl, vo(im.DERIV_OPTIONS, {}, "d", None))


# ---- task 1: discrete-time fid-weighted / fid-size / fid-optimal ----------------------------------------

def test_dt_weighted_nehari_equals_lemma_7_7_and_exported_index():
    """One zero z_0 = 1.5 outside the unit disc: min ‖w − q g‖∞ = |w(z_0)| = 1/6 (Lemma 7.7 on the bilinear
    image); the claimed index equals the index of the exported DT generator composed with the plant."""
    pl = _nmp_dt_channel()
    res = io.design_weighted(pl, vo(io.WEIGHTED_OPTIONS, {"weighting": W_DT}, "d", None))
    c = res.checks["f1"]
    assert res.generator.system.discrete
    assert c["nehari_lambda"] == pytest.approx(0.1 / 0.6, rel=1e-9)
    assert c["lemma_7_7"] == pytest.approx(c["nehari_lambda"], rel=1e-9)
    assert c["allpass_deviation"] < 1e-8
    assert c["achieved_index"] == pytest.approx(c["claimed_index"], rel=1e-4)
    assert relative_transfer(pl, res.generator.system, "u") <= 1e-9


def test_dt_size_of_a_delay_channel_is_the_delayed_fault():
    """g(z) = (0.5z + 0.2)/((z − 0.5)(z + 0.3)) has one zero at z = ∞ (a delay): ḡ = z⁻¹ (inner, ḡ(1) = 1),
    so Alg. 14.5/14.7 estimate f(k − 1) exactly."""
    pl = _dt_siso([0.5, 0.2], np.polymul([1, -0.5], [1, 0.3]))
    res = io.design_size(pl, vo(io.SIZE_OPTIONS, {}, "d", None))
    num, den = (np.asarray(x, float) for x in res.checks["f1"]["target"])
    z = np.exp(1j * np.array([0.1, 1.0, 2.5]))
    np.testing.assert_allclose(np.polyval(num, z) / np.polyval(den, z), 1 / z, atol=1e-9)
    assert res.checks["f1"]["achieved_index"] < 1e-9


def test_dt_optimal_lmi_reaches_the_nehari_bound_and_matches_exported_index():
    """fid-optimal on the same DT channel (ρ small): |w(z_0)| = 1/6 is a lower bound for every R; the LMI
    (on the bilinear image) reaches it up to its margins; claimed = recomputed to 1e-4."""
    pl = _nmp_dt_channel()
    res = io.design_optimal(pl, vo(io.OPTIMAL_OPTIONS, {"weighting": W_DT, "rho": 1e-3}, "d", None))
    w = (np.array([0.1]), np.array([1.0, -0.9]))
    idx = io.optimal_index(pl, res.generator.system, pl.additive_faults, w, 1e-3)
    assert idx == pytest.approx(res.checks["claimed_index"], rel=1e-4)
    assert 1 / 6 * (1 - 1e-6) <= idx <= 1 / 6 * 1.02
    assert res.generator.system.discrete and relative_transfer(pl, res.generator.system, "u") <= 1e-9


def test_dt_optimal_perfect_identification_of_sensor_faults():
    pl = random_plant(np.random.default_rng(5), n=3, m=2, ku=1, kd=1, kf=2, domain="discrete", ts=0.1,
                      fault_kinds=("sensor",))
    res = io.design_optimal(pl, vo(io.OPTIMAL_OPTIONS, {"rho": 1e-4}, "d", None))
    assert res.checks["lmi_optimum"] < 1e-3
    assert identity_error(pl, res.generator.system, pl.additive_faults) < 1e-3


# ---- task 2: H2 OFIP --------------------------------------------------------------------------------------

def test_registered_and_discrete_allowed():
    pl = _nmp_dt_channel()
    for name in ("fid-optimal-h2", "fid-optimal", "fid-weighted", "fid-size"):
        assert get_method(name).applies(pl) is None
    assert get_method("fid-optimal-h2").design is ih.design_optimal_h2


@pytest.mark.parametrize("domain,opts", [
    ("discrete", {}), ("discrete", {"weighting": W_DT, "rho": 0.5}),
    ("continuous", {"weighting": {"num": [1], "den": [1, 1]}, "rho": 0.5}),
])
@pytest.mark.parametrize("seed", [0, 1])
def test_h2_optimum_equals_exported_norm_and_is_optimal(domain, opts, seed):
    """Riccati optimum = H2 norm of the exported generator composed with the plant (1e-6 relative), and
    perturbing the filter can only increase it (optimality)."""
    pl = random_plant(np.random.default_rng(seed), n=3, m=2, ku=1, kd=1, kf=2, domain=domain, ts=0.1,
                      feedthrough=True, fault_kinds=("sensor", "process"))
    res = ih.design_optimal_h2(pl, vo(ih.H2_OPTIONS, opts, "d", None))
    c = res.checks
    assert c["achieved_index"] == pytest.approx(c["riccati_optimum"], rel=1e-6)
    M = res.generator.matrices
    R = SS(M["R_A"], M["R_B"], M["R_C"], M["R_D"], res.generator.system.ts)
    _, L0, _, rho, w, _, _ = io.optimal_setup(pl, vo(ih.H2_OPTIONS, opts, "d", None), "fid-optimal-h2")
    fdf = fdf_generator(pl, L0, np.eye(pl.m))
    assert ih.composed_h2(pl, series(fdf, R), pl.additive_faults, w, rho)[0] == pytest.approx(c["achieved_index"],
                                                                                            rel=1e-9)
    rng = np.random.default_rng(99)
    for _ in range(3):  # perturb the observer gain of R (its D_R is forced in continuous time)
        Rp = SS(R.A, R.B + 1e-2 * rng.standard_normal(R.B.shape), R.C, R.D, R.ts)
        assert ih.composed_h2(pl, series(fdf, Rp), pl.additive_faults, w, rho)[0] >= c["achieved_index"] * (1 - 1e-9)


def test_h2_ct_refusals_name_the_condition():
    pl = random_plant(np.random.default_rng(1), n=3, m=2, kd=1, kf=2, fault_kinds=("process",))
    with pytest.raises(MethodNotApplicable, match="singular H2 problem"):
        ih.design_optimal_h2(pl, vo(ih.H2_OPTIONS, {}, "d", None))
    pl = random_plant(np.random.default_rng(0), n=3, m=2, kd=1, kf=2, feedthrough=True,
                      fault_kinds=("sensor", "process"))
    with pytest.raises(MethodNotApplicable, match="H2 norm is infinite"):
        ih.design_optimal_h2(pl, vo(ih.H2_OPTIONS, {}, "d", None))


def test_h2_not_worse_than_hinf_design_in_h2():
    """The H∞ design (fid-optimal) evaluated in H2 is never better than the H2 optimum (DT channel)."""
    pl = _nmp_dt_channel()
    w = (np.array([0.1]), np.array([1.0, -0.9]))
    h2 = ih.design_optimal_h2(pl, vo(ih.H2_OPTIONS, {"weighting": W_DT, "rho": 1e-3}, "d", None))
    hi = io.design_optimal(pl, vo(io.OPTIMAL_OPTIONS, {"weighting": W_DT, "rho": 1e-3}, "d", None))
    assert ih.composed_h2(pl, hi.generator.system, pl.additive_faults, w, 1e-3)[0] >= \
        h2.checks["achieved_index"] * (1 - 1e-9)


# ---- task 3: constrained problems (14.40)–(14.47) ---------------------------------------------------------

def _ex_14_2_with_disturbance():
    num, den = np.polymul([1, 0], [1, -Z]), np.polymul([1, 1], [1, 3])
    return _siso_plant(num, den, Ed=np.array([[0.0], [1.0]]), Fd=np.array([[0.2]]))


def _exported_disturbance_gain(pl, gen):
    return hinf_norm(internal_form(pl, gen).block("d"))


@pytest.mark.parametrize("gamma", [1.0, 0.3])
def test_constrained_weighted_14_45(gamma):
    """(14.45) on the Example 14.2 channel with a disturbance (unconstrained ‖q g_d‖∞ ≈ 8.5): the exported
    filter satisfies ‖q g_d‖∞ < γ (recomputed through the plant), the index lies between the Nehari value
    λ = 3.7135 and ‖w̄‖∞ = 10, and the claimed index equals the exported one."""
    pl = _ex_14_2_with_disturbance()
    res = io.design_weighted(pl, vo(io.WEIGHTED_OPTIONS, {"weighting": {"num": [10, 10], "den": [1, 10]},
                                                          "gamma": gamma}, "d", None))
    c = res.checks["f1"]
    dg = _exported_disturbance_gain(pl, res.generator.system)
    assert dg < gamma and dg == pytest.approx(c["disturbance_gain"], rel=1e-9)
    assert 3.71346 < c["constrained"]["index"] < 10.0
    assert c["achieved_index"] == pytest.approx(c["claimed_index"], rel=1e-4)


def test_constrained_inactive_constraint_approaches_nehari():
    pl = _ex_14_2_with_disturbance()
    res = io.design_weighted(pl, vo(io.WEIGHTED_OPTIONS, {"weighting": {"num": [10, 10], "den": [1, 10]},
                                                          "gamma": 100.0}, "d", None))
    c = res.checks["f1"]["constrained"]
    assert 3.71346 * (1 - 1e-6) <= c["index"] <= 3.71346 * 1.01


def test_constrained_size_14_43_and_14_46():
    """(14.43) = convex restriction of (14.46)–(14.47): α = (1 − ‖q̄‖∞)² ≤ ‖1 − q̄‖∞²; the exported
    disturbance gain is < γ; an unreachable γ is refused naming the condition (exit 3)."""
    pl = _ex_14_2_with_disturbance()
    res = io.design_size(pl, vo(io.SIZE_OPTIONS, {"gamma": 1.0}, "d", None))
    c = res.checks["f1"]
    assert c["constrained"]["alpha"] <= c["constrained"]["alpha_bound"] * (1 + 1e-9)
    assert 0 < c["constrained"]["index"] < 1
    assert _exported_disturbance_gain(pl, res.generator.system) < 1.0
    assert c["achieved_index"] == pytest.approx(c["claimed_index"], rel=1e-4)
    with pytest.raises(MethodNotApplicable, match="leaves only q̄ ≈ 0"):
        io.design_size(pl, vo(io.SIZE_OPTIONS, {"gamma": 1e-5}, "d", None))


def test_constrained_discrete_time():
    pl = _nmp_dt_channel()
    for fn, sch, extra in ((io.design_weighted, io.WEIGHTED_OPTIONS, {"weighting": W_DT}),
                           (io.design_size, io.SIZE_OPTIONS, {})):
        res = fn(pl, vo(sch, {**extra, "gamma": 0.2}, "d", None))
        c = res.checks["f1"]
        assert _exported_disturbance_gain(pl, res.generator.system) < 0.2
        assert c["achieved_index"] == pytest.approx(c["claimed_index"], rel=1e-4)


def test_dt_optimal_constant_weight_uses_the_thm_14_5_optimum():
    """m = 3, a sensor and an actuator fault (F_f rank 1 < k_f = 2: a delay, a zero at ∞), w = 1: the optimum is
    γ* = |w| = 1 (Ding 2008, Thm 14.5; R = 0 attains it). Minimising γ to that boundary made the solvers fail on
    seed 42 (CLARABEL error, SCS inaccurate); now γ* is taken in closed form, the most interior filter with
    γ ≤ 1.001 is found (conditioned coordinates when the plant's fail) and its index, recomputed from the
    exported generator composed with the plant, lies in [γ*, 1.001 γ*]."""
    for seed in (42, 11, 73):
        pl = random_plant(np.random.default_rng(seed), n=3, m=3, ku=1, kd=0, kf=2, domain="discrete")
        res = io.design_optimal(pl, vo(io.OPTIMAL_OPTIONS, {}, "d", None))
        c = res.checks
        assert c["optimum_closed_form"] and c["lmi_optimum"] == 1.0 and c["zeros_at_infinity"]
        idx = io.optimal_index(pl, res.generator.system, pl.additive_faults, (np.array([1.0]), np.array([1.0])))
        assert idx == pytest.approx(c["claimed_index"], rel=1e-6)
        assert 1.0 - 1e-9 <= idx <= 1.001 * (1 + 1e-5) + 1e-7, (seed, idx)
        assert res.generator.system.is_stable() and relative_transfer(pl, res.generator.system, "u") <= 1e-9
        assert any("Thm 14.5" in w for w in res.warnings)

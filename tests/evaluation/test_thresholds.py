"""Threshold promises (Ding 2008, Ch. 9; DESIGN §3 Threshold):

(a) the norm-based threshold (Sec. 9.4–9.6) bounds the fault-free evaluation for EVERY disturbance
    within its bound, so a fault-free Monte Carlo never exceeds it, including worst-case-direction
    disturbances: a sinusoid at the peak frequency of R_d, in its maximal input direction, with its
    whole L2 energy inside one evaluation window (rms, l2 bound); a constant in the DC maximal
    direction and a sinusoid at the peak frequency (peak, peak bound);
(b) the simulation threshold's empirical FAR on fresh fault-free runs lies in (or below) the 99 %
    binomial interval around the target;
(c) peak_gain_bound is the L1 norm of the impulse response: k/(s + a) ⇒ k/a; and ≥ ‖·‖∞.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_plant

from fdi_cli.design.observer_parity.fdf import design_fdf
from fdi_cli.evaluation.functions import evaluate
from fdi_cli.evaluation.norm.nominal import norm_threshold, peak_gain_bound, quantile_threshold
from fdi_cli.model.internal import internal_form
from fdi_cli.numerics.statespace import SS
from fdi_cli.simulate.assembly import assemble
from fdi_cli.simulate.lti import simulate
from fdi_cli.simulate.signals import disturbance_signals, time_grid


def _peak_direction(Rd: SS, omega_scale: float):
    """(ω*, complex unit input direction) maximising σ_max(R_d(jω)) on a dense grid, incl. ω = 0."""
    if Rd.discrete:
        w = np.concatenate([[0.0], np.linspace(1e-4, np.pi / Rd.ts, 4000)])
    else:
        w = np.concatenate([[0.0], omega_scale * np.logspace(-3, 2, 4000)])
    G = Rd.at_frequencies(w)
    s = np.array([np.linalg.svd(g, compute_uv=False)[0] for g in G])
    k = int(np.argmax(s))
    _, _, Vh = np.linalg.svd(G[k])
    return w[k], Vh[0].conj()


def _worst_case_signals(Rd, t, ts, bound_kind, bound, nw, energy_dt):
    """Deterministic worst-case-direction disturbances, each within the bound (shape (runs, N, kd))."""
    N = t.size
    scale = np.median(np.abs(Rd.poles())) if Rd.n else 1.0
    w_star, v = _peak_direction(Rd, scale)
    out = []
    # sinusoid at the peak frequency, maximal direction; real part of v e^{jωt} (‖·‖ ≤ 1)
    phases = [0.0, np.pi / 2]
    for ph in phases:
        sig = np.real(v[None, :] * np.exp(1j * (w_star * t[:, None] + ph)))
        if bound_kind == "l2":
            # all energy in the last window of the run, where J is evaluated over exactly that window
            sig[: N - nw] = 0.0
            sig *= bound / np.sqrt((sig ** 2).sum() * energy_dt)
        else:
            sig *= bound / np.linalg.norm(sig, axis=1).max()
        out.append(sig)
    # constant in the maximal DC direction
    G0 = Rd.at_frequencies(np.array([0.0]))[0].real
    _, _, Vh = np.linalg.svd(G0)
    const = np.tile(Vh[0], (N, 1))
    if bound_kind == "l2":
        const[: N - nw] = 0.0
        const *= bound / np.sqrt((const ** 2).sum() * energy_dt)
    else:
        const *= bound
    out.append(const)
    return np.stack(out)


CASES = [("rms", "l2", "continuous"), ("rms", "l2", "discrete"), ("peak", "peak", "continuous"),
         ("peak", "peak", "discrete"), ("average", "peak", "continuous")]


@pytest.mark.parametrize("function,bound_kind,domain", CASES)
def test_norm_threshold_never_exceeded(function, bound_kind, domain):
    ts, duration, window = 0.05, 30.0, 3.0
    violations = []
    for seed in range(5):
        rng = np.random.default_rng(900 + seed)
        n, m, kd = 2 + seed % 4, 1 + seed % 3, 1 + seed % 2
        plant = random_plant(rng, n, m, 1, kd=kd, kf=1, domain=domain, ts=ts, feedthrough=(seed % 2 == 1),
                             bound_kind=bound_kind, bound=0.5 + seed)
        gen = design_fdf(plant, {}).generator.system
        form = internal_form(plant, gen)
        nw = int(round(window / ts))
        window_measure = nw if plant.discrete else nw * ts  # as pipeline.assess
        th = norm_threshold(form, plant, function, window_measure)["value"]
        asm = assemble(plant, None, gen)
        t = time_grid(duration, ts)
        energy_dt = 1.0 if plant.discrete else ts
        d_rand = disturbance_signals(plant.disturbances, t, 60, rng, energy_dt)
        Rd = form.block("d")
        # worst case for the whole d vector: every group at its own bound in the joint maximal direction
        wc = []
        for g in plant.disturbances:
            sub = Rd.columns(list(g.cols))
            wc.append(_worst_case_signals(sub, t, ts, bound_kind, g.bound, nw, energy_dt))
        # groups driven together (same pattern count): stack channel blocks
        d_worst = np.concatenate(wc, axis=2) if len(wc) > 1 else wc[0]
        D = np.concatenate([d_rand, d_worst])
        E = np.zeros((D.shape[0], t.size, asm.system.n_inputs))
        E[:, :, asm.inputs["d"]] = D
        r = simulate(asm.system, E)[:, :, asm.outputs["r"]]
        J = evaluate(r, function, nw)
        jmax = J.max()
        if jmax > th * (1 + 1e-9):
            violations.append(f"seed {seed}: max J = {jmax:.6g} > threshold {th:.6g} "
                              f"(worst-case runs max {J[60:].max():.6g}, random {J[:60].max():.6g})")
    assert not violations, "\n".join(violations)


def test_norm_threshold_worst_case_is_tight_for_rms():
    """For a long window the rms/L2 bound ‖R_d‖∞ δ / √W is approached by the sinusoid at the peak
    frequency (Ding 2008, Sec. 9.4: the bound is the worst case), so it is not loose by > 2×."""
    ts, window = 0.05, 40.0
    rng = np.random.default_rng(77)
    plant = random_plant(rng, 3, 1, 1, kd=1, kf=1, domain="continuous", ts=ts, bound_kind="l2", bound=1.0)
    gen = design_fdf(plant, {}).generator.system
    form = internal_form(plant, gen)
    nw = int(round(window / ts))
    th = norm_threshold(form, plant, "rms", nw * ts)["value"]
    asm = assemble(plant, None, gen)
    t = time_grid(2 * window, ts)
    d = _worst_case_signals(form.block("d"), t, ts, "l2", 1.0, nw, ts)
    E = np.zeros((d.shape[0], t.size, asm.system.n_inputs))
    E[:, :, asm.inputs["d"]] = d
    J = evaluate(simulate(asm.system, E)[:, :, asm.outputs["r"]], "rms", nw)
    assert J.max() <= th * (1 + 1e-9)
    assert J.max() >= 0.5 * th


def test_quantile_threshold_far_on_fresh_runs():
    """Conformal order statistic (threshold.py docstring): P(run max > J_th) ≤ α. Fresh runs: empirical
    FAR ≤ upper end of the 99 % binomial interval around α (Clopper–Pearson via scipy)."""
    from scipy.stats import binom

    rng = np.random.default_rng(2024)
    sys = SS(np.array([[0.9]]), np.array([[1.0]]), np.array([[1.0]]), np.array([[0.5]]), 1.0)
    N = 100

    def run_max(runs):
        w = rng.standard_normal((runs, N, 1))
        return evaluate(simulate(sys, w), "rms", 10).max(axis=1)

    for far in (0.05, 0.01):
        q = quantile_threshold(run_max(10000), far)
        fresh = run_max(5000)
        emp = float((fresh > q["value"]).mean())
        hi = binom.ppf(0.995, fresh.size, far) / fresh.size
        assert emp <= hi, f"FAR target {far}: empirical {emp} > {hi}"
        # and not absurdly conservative: above the lower end of the interval
        lo = binom.ppf(0.005, fresh.size, far) / fresh.size
        assert emp >= lo * 0.5, f"FAR target {far}: empirical {emp} far below {lo}"
        a, b = q["far_interval_99"]
        assert a <= far <= b


def test_quantile_threshold_too_few_runs():
    from fdi_cli.errors import NumericsError

    with pytest.raises(NumericsError):
        quantile_threshold(np.arange(20.0), 0.01)


@pytest.mark.parametrize("k,a", [(3.0, 2.0), (1.0, 0.1), (-5.0, 40.0)])
def test_peak_gain_first_order_continuous(k, a):
    sys = SS(np.array([[-a]]), np.array([[1.0]]), np.array([[k]]), np.array([[0.0]]))
    assert peak_gain_bound(sys) == pytest.approx(abs(k) / a, rel=1e-3)  # ∫ |k e^{-a t}| dt = |k|/a


@pytest.mark.parametrize("a", [0.5, -0.8, 0.95])
def test_peak_gain_first_order_discrete(a):
    # h(0) = d, h(k) = c a^{k-1} b: Σ|h| = |d| + |c b| / (1 − |a|)
    sys = SS(np.array([[a]]), np.array([[2.0]]), np.array([[1.5]]), np.array([[0.25]]), 0.1)
    assert peak_gain_bound(sys) == pytest.approx(0.25 + 3.0 / (1 - abs(a)), rel=1e-3)


def test_peak_gain_bound_at_least_hinf():
    from fdi_cli.numerics.norms import hinf_norm

    rng = np.random.default_rng(5)
    for i in range(10):
        n, nu, ny = 1 + i % 4, 1 + i % 2, 1 + (i + 1) % 3
        A = rng.standard_normal((n, n))
        if i % 2:
            A *= 0.9 / np.abs(np.linalg.eigvals(A)).max()
            ts = 0.1
        else:
            A -= (np.linalg.eigvals(A).real.max() + 0.5) * np.eye(n)
            ts = None
        sys = SS(A, rng.standard_normal((n, nu)), rng.standard_normal((ny, n)), rng.standard_normal((ny, nu)), ts)
        pg = peak_gain_bound(sys)
        w = np.concatenate([[0.0], np.logspace(-3, 3, 2000)]) if ts is None else np.linspace(0, np.pi / ts, 2000)
        grid = max(np.linalg.svd(g, compute_uv=False)[0] for g in sys.at_frequencies(w))
        assert pg >= grid * (1 - 1e-6)
        assert pg >= hinf_norm(sys) * (1 - 1e-6)


def test_norm_threshold_holds_for_the_worst_sampled_disturbance():
    """The nominal RMS threshold bounds the *sampled* evaluation: a held sinusoid at the peak frequency
    of the ZOH-discretised d → r transfer, with all its L2 energy inside one window, stays below J_th
    and comes within 5 % of it (the threshold is tight). DC motor, measurement-noise channel d_meas
    (l2 bound 1.8, Example 9.1), fdf design of the spec; the continuous H∞ norm alone is 3 % too low here."""
    from fdi_cli.evaluation.functions import evaluate
    from fdi_cli.evaluation.norm.nominal import norm_threshold
    from fdi_cli.model.plant import zoh
    from fdi_cli.numerics.norms import sigma_over_frequency, stable_part
    from fdi_cli.numerics.statespace import SS
    from fdi_cli.pipeline import design_one
    from fdi_cli.simulate.lti import simulate
    from fdi_cli.spec import load_spec

    spec = load_spec("dc_motor")
    plant = spec.plant
    d = design_one(spec, spec.designs[0])
    ts, window = plant.ts, spec.evaluation["window"]
    nw = int(round(window / ts))
    nt = norm_threshold(d.form, plant, "rms", nw * ts)
    g = next(g for g in plant.disturbances if g.name == "d_meas")
    # this input drives d_meas only (M_L = 0 is within its bound): compare with that channel's share γ·δ
    th = next(p["contribution"] for p in nt["parts"] if p["disturbance"] == "d_meas")
    assert th <= nt["value"]
    col = d.form.slices["d"].start + g.cols[0]
    st = stable_part(d.form.system.columns([col]))
    Ad, Bd = zoh(st.A, st.B, ts)
    sd = SS(Ad, Bd, st.C, st.D, ts)
    w = np.linspace(1e-3, np.pi / ts, 20000)
    w_peak = w[np.argmax(sigma_over_frequency(sd, w)[:, 0])]
    N = 3 * nw
    k = np.arange(N)
    dk = np.where((k >= nw) & (k < 2 * nw), np.sin(w_peak * k * ts), 0.0)
    dk *= g.bound / np.sqrt(ts * np.sum(dk ** 2))  # ∫ d² dt = bound² for the held signal
    r = simulate(sd, dk[:, None])
    J = evaluate(r, "rms", nw)
    ratio = float(J.max() / th)
    assert 0.95 < ratio <= 1.0 + 1e-9, ratio
